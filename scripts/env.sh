#!/usr/bin/env bash
# Run a command in the built workspace: the .venv, plus install/setup.bash (ROS packages, the
# generated messages and the libraries colcon installed). Usage: scripts/env.sh COMMAND [ARGS...]
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [[ ! -f "$ROOT/install/setup.bash" || ! -x "$ROOT/.venv/bin/python" ]]; then
  echo "[env] the workspace is not built: run 'make setup' first" >&2
  exit 1
fi
# colcon's setup scripts are not `set -u` safe.
set +u
# shellcheck disable=SC1091
source "$ROOT/.venv/bin/activate"
# shellcheck disable=SC1091
source "$ROOT/install/setup.bash"
if [[ -z "${ROS_DISTRO:-}" ]]; then
  # Wheels: ament looks for packages in the venv too.
  export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV"
fi
# The packages' console scripts (ros2 run <package> <tool> on a ROS install).
for package in cospeech_ros_training cospeech_ros_sim cospeech_ros; do
  [[ -d $ROOT/install/$package/lib/$package ]] && PATH="$ROOT/install/$package/lib/$package:$PATH"
done
export PATH
exec "$@"
