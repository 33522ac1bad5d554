"""Packaging: package.xml declares what the code imports; setup is idempotent and fails helpfully."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import time
from pathlib import Path

from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / 'cospeech_ros'

# Python import name -> the package.xml key that provides it.
IMPORT_KEYS = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'sklearn': 'python3-sklearn',
    'matplotlib': 'python3-matplotlib', 'yaml': 'python3-yaml', 'tqdm': 'python3-tqdm',
    'torch': 'python3-torch', 'parselmouth': 'python3-praat-parselmouth-pip',
    'safetensors': 'python3-safetensors-pip', 'rosbags': 'python3-rosbags-pip',
    'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis', 'catkin_pkg': 'python3-catkin-pkg',
    'threadpoolctl': 'python3-threadpoolctl',
}
# ROS packages are imported under their own names.
ROS_PACKAGES = {'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'trajectory_msgs',
                'visualization_msgs', 'builtin_interfaces', 'cospeech_ros_msgs',
                'ament_index_python', 'launch', 'launch_ros', 'launch_testing',
                'launch_testing_ros', 'rcl_interfaces', 'diagnostic_msgs'}
# this package and the test folder's own modules (helpers the tests share)
LOCAL = {'cospeech_ros'} | {p.stem for p in (PACKAGE / 'test').glob('*.py')}
# Used when present, never required (prosody_node listens to audio_common only if installed).
OPTIONAL = {'audio_common_msgs'}


def imported_modules(folder: Path) -> set[str]:
    found = set()
    for path in folder.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module.split('.')[0])
    return found - set(sys.stdlib_module_names) - LOCAL - OPTIONAL - {'__future__', 'setuptools'}


def key_of(module: str) -> str:
    if module in ROS_PACKAGES:
        return module
    assert module in IMPORT_KEYS, f'{module} is imported but has no package.xml key in this test'
    return IMPORT_KEYS[module]


def declared(kind: str) -> set[str]:
    package = parse_package(str(PACKAGE))
    return {d.name for d in getattr(package, kind)}


def test_package_xml_declares_every_runtime_import():
    runtime = {key_of(m) for folder in ('cospeech_ros', 'launch') if (PACKAGE / folder).is_dir()
               for m in imported_modules(PACKAGE / folder)}
    missing = runtime - declared('exec_depends')
    assert not missing, f'imported but not <exec_depend>ed in package.xml: {sorted(missing)}'


def test_package_xml_declares_every_test_import():
    tests = {key_of(m) for m in imported_modules(PACKAGE / 'test')}
    missing = tests - declared('exec_depends') - declared('test_depends')
    assert not missing, f'imported by tests but not declared in package.xml: {sorted(missing)}'


def test_interface_package_is_an_interface_package():
    package = parse_package(str(REPO / 'cospeech_ros_msgs'))
    assert 'rosidl_interface_packages' in {g.name for g in package.member_of_groups}
    assert package.get_build_type() == 'ament_cmake'
    assert 'cospeech_ros_msgs' in declared('exec_depends')


def _setup(env_changes: dict, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ('VIRTUAL_ENV',)}
    mode = (REPO / 'build' / '.cospeech-install-mode').read_text().strip()
    env.pop('COSPEECH_SYMLINK_INSTALL', None)
    if mode == 'symlink':
        env['COSPEECH_SYMLINK_INSTALL'] = '1'
    env.update(env_changes)
    return subprocess.run(['bash', str(REPO / 'scripts' / 'setup.sh')], env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_setup_is_idempotent_on_a_ready_machine():
    start = time.monotonic()
    result = _setup({})
    elapsed = time.monotonic() - start
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'Python dependencies up to date' in result.stdout
    assert 'installing' not in result.stdout
    print(f'warm setup took {elapsed:.1f} s')


def test_setup_names_a_missing_python(tmp_path):
    result = _setup({'COSPEECH_PYTHON': str(tmp_path / 'python3.11')}, timeout=60)
    assert result.returncode == 1
    assert 'not found' in result.stderr and 'COSPEECH_PYTHON' in result.stderr


def test_setup_names_missing_debian_packages(tmp_path):
    # A PATH with everything this machine has except espeak-ng.
    shadow = tmp_path / 'bin'
    shadow.mkdir()
    for folder in os.environ['PATH'].split(os.pathsep):
        if not os.path.isdir(folder):
            continue
        for entry in os.scandir(folder):
            target = shadow / entry.name
            if entry.name != 'espeak-ng' and not target.exists():
                target.symlink_to(entry.path)
    result = _setup({'PATH': str(shadow), 'COSPEECH_NO_APT': '1'}, timeout=60)
    assert result.returncode == 1, result.stdout + result.stderr
    assert 'missing Debian packages: espeak-ng' in result.stderr
    assert 'sudo apt-get install espeak-ng' in result.stderr
