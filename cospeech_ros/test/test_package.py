"""Packaging: package.xml declares what the code imports; setup is idempotent and fails helpfully."""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest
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
    'threadpoolctl': 'python3-threadpoolctl', 'rosdep2': 'python3-rosdep',
}
# ROS packages are imported under their own names.
ROS_PACKAGES = {'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'trajectory_msgs',
                'visualization_msgs', 'builtin_interfaces', 'cospeech_ros_msgs',
                'ament_index_python', 'launch', 'launch_ros', 'launch_testing',
                'launch_testing_ros', 'rcl_interfaces', 'diagnostic_msgs'}
# this package and the test folder's own modules (helpers the tests share)
LOCAL = {'cospeech_ros'} | {p.stem for p in (PACKAGE / 'test').glob('*.py')}
# Used when present, never required: prosody_node listens to audio_common only if installed;
# naoqi_bridge_node (output:=naoqi) needs naoqi_bridge_msgs, and utterance_output:=action (and
# sim_arm_node's action server) control_msgs: each says how to install it when it is missing.
OPTIONAL = {'audio_common_msgs', 'naoqi_bridge_msgs', 'control_msgs'}


# the command-line tools setup.py installs (the three nodes aside)
TOOLS = re.findall(r"'(cospeech-[a-z-]+) = ", (PACKAGE / 'setup.py').read_text())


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
    mode_file = REPO / 'build' / '.cospeech-install-mode'
    env.pop('COSPEECH_SYMLINK_INSTALL', None)
    if mode_file.is_file() and mode_file.read_text().strip() == 'symlink':
        env['COSPEECH_SYMLINK_INSTALL'] = '1'
    env.update(env_changes)
    return subprocess.run(['bash', str(REPO / 'scripts' / 'setup.sh')], env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_setup_is_idempotent_on_a_ready_machine():
    if not (REPO / '.venv' / '.cospeech-setup-stamp').is_file():
        # e.g. `colcon test` in a ROS workspace: rerunning setup.sh would build inside src/
        pytest.skip('this checkout was not set up with scripts/setup.sh (make setup)')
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


def sourced_ros_environment(tmp_path: Path) -> dict:
    """What `source /opt/ros/<distro>/setup.bash` gives a shell, with this machine's ROS.

    On a ROS install that is the environment the tests run in. On the PyPI wheels the wheels'
    prefix plays /opt/ros/kilted: ROS_DISTRO, AMENT_PREFIX_PATH, PYTHONPATH and LD_LIBRARY_PATH
    point at it as a ROS setup.bash sets them, `python3` is the plain interpreter (not the
    .venv), and the prefix's bin/ (colcon, which a ROS install brings too) is on PATH.
    """
    venv_bin = str(Path(sys.prefix) / 'bin')
    path = [p for p in os.environ['PATH'].split(os.pathsep) if p != venv_bin]
    env = {k: v for k, v in os.environ.items() if k not in ('VIRTUAL_ENV', 'COSPEECH_SYMLINK_INSTALL')}
    if os.environ.get('ROS_DISTRO'):
        return {**env, 'PATH': os.pathsep.join(path)}
    prefix = Path(sys.prefix)
    site_packages = Path(sysconfig.get_paths()['purelib'])
    interpreter = tmp_path / 'interpreter'
    interpreter.mkdir()
    (interpreter / 'python3').symlink_to(sys._base_executable)
    libraries = [prefix / 'lib', *sorted(site_packages.glob('ros_*.libs'))]
    return {**env, 'PATH': os.pathsep.join([str(interpreter), *path, venv_bin]),
            'ROS_DISTRO': 'kilted', 'ROS_VERSION': '2', 'ROS_PYTHON_VERSION': '3',
            'AMENT_PREFIX_PATH': str(prefix), 'PYTHONPATH': str(site_packages),
            'LD_LIBRARY_PATH': os.pathsep.join(map(str, libraries)),
            # the wheels re-exec Python to set LD_LIBRARY_PATH themselves; it is set already
            '_ROS_WHEELS_BOOTSTRAP_COMPLETE': '1'}


def test_setup_uses_a_sourced_ros_install(tmp_path):
    """setup.sh's ROS branch on a copy of the repository: it uses the sourced ROS, installs no
    second copy of it, builds against it, and a second run has nothing to do."""
    checkout = tmp_path / 'cospeech_ros'
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard', '-z'], cwd=REPO,
                           capture_output=True, check=True).stdout.decode().split('\0')
    for name in filter(None, files):
        if (REPO / name).is_file():
            (checkout / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, checkout / name)
    env = sourced_ros_environment(tmp_path)
    distro = env['ROS_DISTRO']
    setup = ['bash', str(checkout / 'scripts' / 'setup.sh')]
    first = subprocess.run(setup, env=env, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stdout + first.stderr
    assert f'using the sourced ROS 2 {distro} install' in first.stdout
    assert 'include-system-site-packages = true' in (checkout / '.venv' / 'pyvenv.cfg').read_text()
    venv_site = next((checkout / '.venv' / 'lib').glob('python*/site-packages'))
    reinstalled = [p.name for p in venv_site.iterdir()
                   if p.name.startswith(('rclpy', 'ros_', 'numpy', 'yaml', 'colcon'))]
    assert not reinstalled, f'setup installed a second copy of what the ROS install has: {reinstalled}'
    second = subprocess.run(setup, env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stdout + second.stderr
    assert f'Python dependencies up to date (ros-{distro})' in second.stdout
    where = subprocess.run(
        [str(checkout / 'scripts' / 'env.sh'), 'python', '-c',
         'import cospeech_ros, cospeech_ros_msgs.msg as m; print(cospeech_ros.__file__, m.__file__)'],
        env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)   # not a source tree
    assert where.returncode == 0, where.stderr
    assert all(p.startswith(str(checkout / 'install')) for p in where.stdout.split()), where.stdout


def test_setup_says_why_it_ignores_a_ros_distro_without_rclpy(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != 'VIRTUAL_ENV'}
    env.update(ROS_DISTRO='jazzy', PATH=os.pathsep.join(
        p for p in env['PATH'].split(os.pathsep) if p != str(Path(sys.prefix) / 'bin')),
        PYTHONPATH='', COSPEECH_PYTHON=str(tmp_path / 'python3.11'))
    result = subprocess.run(['bash', str(REPO / 'scripts' / 'setup.sh')], env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert 'ROS_DISTRO=jazzy is set but python3 cannot import rclpy' in result.stdout
    assert 'not found' in result.stderr


def test_there_are_twelve_tools():
    assert len(TOOLS) == 12, TOOLS


@pytest.mark.parametrize('tool', TOOLS)
def test_every_tool_help_has_examples(tool):
    """`<tool> --help` of the installed console script ends with examples of that tool."""
    from ros_env import executable

    result = subprocess.run([str(executable(tool)), '--help'], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert 'examples:' in result.stdout, result.stdout
    examples = result.stdout.split('examples:', 1)[1].splitlines()
    assert sum(line.strip().startswith(tool + ' ') or line.strip() == tool for line in examples) >= 2, \
        f'{tool} --help shows fewer than two examples:\n{result.stdout}'
