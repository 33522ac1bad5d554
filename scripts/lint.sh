#!/usr/bin/env bash
# Lint: ruff for Python (config in ruff.toml), xmllint for every XML file, catkin_pkg for package.xml.
set -euo pipefail
cd "$(dirname "$0")/.."
ruff check .
mapfile -t xml < <(git ls-files '*.xml' '*.urdf' '*.xacro' 2>/dev/null || true)
((${#xml[@]})) && xmllint --noout "${xml[@]}"
python - <<'PY'
from catkin_pkg.package import parse_package
for path in ('cospeech_ros_msgs', 'cospeech_ros', 'cospeech_ros_sim', 'cospeech_ros_training'):
    parse_package(path)  # raises with the reason on an invalid package.xml
PY
echo "lint: ruff, xmllint and package.xml checks passed"
