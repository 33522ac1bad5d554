"""rosdep: every key of every package.xml resolves, so `rosdep install --from-paths src` works.

Keys are resolved against the project's own rosdep source (rosdep/cospeech.yaml) and the
committed extract of ros/rosdistro (rosdep/rosdistro-keys.yaml, written by
scripts/rosdistro_keys.py); a dependency added without a key anywhere fails here.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
import yaml
from catkin_pkg.package import parse_package
from rosdep2.lookup import RosdepDefinition

REPO = Path(__file__).resolve().parents[2]
# every package of the workspace (a folder of the repository with a package.xml)
WORKSPACE_PACKAGES = tuple(sorted(p.parent.name for p in REPO.glob('*/package.xml')))
OWN = yaml.safe_load((REPO / 'rosdep' / 'cospeech.yaml').read_text())
ROSDISTRO = yaml.safe_load((REPO / 'rosdep' / 'rosdistro-keys.yaml').read_text())
DISTROS = ('jazzy', 'kilted')
# Where the package's users run it: ROS 2 Jazzy/Kilted's Tier 1 and Tier 3 Debian-family platforms.
PLATFORMS = [('ubuntu', 'noble', ['apt', 'pip'], 'apt'),
             ('debian', 'bookworm', ['apt', 'pip'], 'apt'),
             ('debian', 'trixie', ['apt', 'pip'], 'apt')]
KINDS = ('build_depends', 'buildtool_depends', 'build_export_depends', 'buildtool_export_depends',
         'exec_depends', 'test_depends', 'doc_depends')


def package_keys() -> dict[str, set[str]]:
    keys = {}
    for name in WORKSPACE_PACKAGES:
        package = parse_package(str(REPO / name))
        keys[name] = {d.name for kind in KINDS for d in getattr(package, kind)} - set(WORKSPACE_PACKAGES)
    return keys


def test_every_package_xml_key_resolves():
    assert {'cospeech_ros', 'cospeech_ros_msgs', 'cospeech_ros_sim', 'cospeech_ros_training'} <= \
        set(WORKSPACE_PACKAGES)
    ros_everywhere = set.intersection(*(set(ROSDISTRO['ros_packages'][d]) for d in DISTROS))
    known = ros_everywhere | set(ROSDISTRO['system_keys']) | set(OWN)
    for package, keys in package_keys().items():
        missing = sorted(keys - known)
        assert not missing, (
            f'{package}/package.xml: no rosdep key for {missing} in ros/rosdistro (jazzy and kilted) '
            f'or rosdep/cospeech.yaml. If rosdistro has it, rerun scripts/rosdistro_keys.py; '
            f'otherwise add a rule to rosdep/cospeech.yaml (docs/rosdep.md).')


def test_own_rosdep_file_only_holds_keys_rosdistro_lacks_and_we_use():
    used = set.union(*package_keys().values())
    assert not set(OWN) & set(ROSDISTRO['system_keys']), 'rosdistro defines these now: drop ours'
    assert not set(OWN) - used, f'rosdep/cospeech.yaml defines unused keys: {sorted(set(OWN) - used)}'


def test_rosdistro_system_keys_cover_ubuntu_and_debian():
    for key, platforms in ROSDISTRO['system_keys'].items():
        # '*' is rosdep's rule for every platform (python3-yourdfpy-pip has only that)
        assert '*' in platforms or {'ubuntu', 'debian'} <= set(platforms), \
            f'{key}: rosdistro has no Ubuntu/Debian rule'


@pytest.mark.parametrize('os_name,os_version,installers,default', PLATFORMS)
def test_own_rules_resolve_with_rosdeps_own_lookup(os_name, os_version, installers, default):
    for key, data in OWN.items():
        installer, rule = RosdepDefinition(key, data, 'rosdep/cospeech.yaml').get_rule_for_platform(
            os_name, os_version, installers, default)
        packages = rule['packages'] if isinstance(rule, dict) else rule
        assert installer in installers and packages, (key, os_name, installer, rule)
        if key.endswith('-pip'):   # rosdistro's naming rule: a -pip key installs from PyPI
            assert installer == 'pip', key


def test_rosdep_cli_resolves_our_keys_from_the_documented_source_line(tmp_path):
    """`rosdep update` + `rosdep resolve`, offline: our file as the sources.list.d line says."""
    sources = tmp_path / 'sources.list.d'
    sources.mkdir()
    (sources / '50-cospeech.list').write_text(f'yaml file://{REPO}/rosdep/cospeech.yaml\n')
    index = tmp_path / 'index.yaml'   # no ROS distributions: only our keys are asked for
    index.write_text('type: index\nversion: 4\ndistributions: {}\n')
    env = {**os.environ, 'ROSDEP_SOURCE_PATH': str(sources), 'ROS_HOME': str(tmp_path / 'home'),
           'ROSDISTRO_INDEX_URL': index.as_uri(), 'ROS_PYTHON_VERSION': '3'}
    subprocess.run(['rosdep', 'update'], env=env, check=True, capture_output=True, timeout=120)
    result = subprocess.run(['rosdep', 'resolve', *OWN, '--os=ubuntu:noble'], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    resolved = {}
    for line in result.stdout.splitlines():
        if line.startswith('#ROSDEP['):
            key = line[len('#ROSDEP['):-1]
        elif not line.startswith('#'):
            resolved[key] = line.split()
    assert resolved == {'espeak-ng': ['espeak-ng'], 'python3-threadpoolctl': ['python3-threadpoolctl'],
                        'python3-praat-parselmouth-pip': ['praat-parselmouth'],
                        'python3-safetensors-pip': ['safetensors'],
                        'python3-mcap-ros2-support-pip': ['mcap-ros2-support'],
                        'python3-foxglove-sdk-pip': ['foxglove-sdk']}
