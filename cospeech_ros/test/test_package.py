"""Packaging: package.xml declares what the code imports; setup is idempotent and fails helpfully."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package
from inputs import copy_of_repository

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / 'cospeech_ros'
# the workspace's Python packages: the robot's runtime, the simulated arm and views, the lab
PYTHON_PACKAGES = ('cospeech_ros', 'cospeech_ros_sim', 'cospeech_ros_training')
WORKSPACE = ('cospeech_ros_msgs', *PYTHON_PACKAGES)

# Python import name -> the package.xml key that provides it.
IMPORT_KEYS = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'sklearn': 'python3-sklearn',
    'matplotlib': 'python3-matplotlib', 'yaml': 'python3-yaml', 'tqdm': 'python3-tqdm',
    'torch': 'python3-torch', 'parselmouth': 'python3-praat-parselmouth-pip',
    'safetensors': 'python3-safetensors-pip', 'rosbags': 'python3-rosbags-pip',
    'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis', 'catkin_pkg': 'python3-catkin-pkg',
    'threadpoolctl': 'python3-threadpoolctl', 'rosdep2': 'python3-rosdep',
    'packaging': 'python3-packaging', 'yourdfpy': 'python3-yourdfpy-pip',
    'foxglove': 'python3-foxglove-sdk-pip', 'websockets': 'python3-websockets',
    'google': 'python3-protobuf',
    'mcap': 'python3-mcap-ros2-support-pip', 'mcap_ros2': 'python3-mcap-ros2-support-pip',
}
# ROS packages are imported under their own names.
ROS_PACKAGES = {'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'trajectory_msgs',
                'visualization_msgs', 'builtin_interfaces', 'ament_index_python', 'launch',
                'launch_ros', 'launch_testing', 'launch_testing_ros', 'rcl_interfaces',
                'diagnostic_msgs', 'control_msgs', 'naoqi_bridge_msgs', 'lifecycle_msgs', 'ros2launch',
                *WORKSPACE}
# the test folders' own modules (helpers the tests share: pytest.ini puts them on sys.path)
TEST_HELPERS = {p.stem for name in PYTHON_PACKAGES for p in (REPO / name / 'test').glob('*.py')}
# Used when present, never required: prosody_node listens to audio_common only if installed.
OPTIONAL = {'audio_common_msgs'}
# What a robot's install must never bring (the lab's and the desktop's), as rosdep keys and as
# pip distribution names.
NOT_ON_A_ROBOT_KEYS = {'python3-torch', 'python3-sklearn', 'python3-matplotlib', 'rviz2',
                       'robot_state_publisher', 'cospeech_ros_sim', 'cospeech_ros_training'}
NOT_ON_A_ROBOT_DISTRIBUTIONS = {'torch', 'scikit-learn', 'matplotlib'}


def imported_modules(folder: Path) -> set[str]:
    found = set()
    for path in folder.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module.split('.')[0])
    return found - set(sys.stdlib_module_names) - TEST_HELPERS - OPTIONAL - {'__future__', 'setuptools'}


def key_of(module: str) -> str:
    if module in ROS_PACKAGES:
        return module
    assert module in IMPORT_KEYS, f'{module} is imported but has no package.xml key in this test'
    return IMPORT_KEYS[module]


def declared(kind: str, package: str = 'cospeech_ros') -> set[str]:
    return {d.name for d in getattr(parse_package(str(REPO / package)), kind)}


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_package_xml_declares_every_runtime_import(package):
    code = {key_of(m) for folder in (package, 'launch') if (REPO / package / folder).is_dir()
            for m in imported_modules(REPO / package / folder)} - {package}
    missing = code - declared('exec_depends', package)
    assert not missing, f'{package} imports but does not <exec_depend> on {sorted(missing)}'


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_package_xml_declares_every_test_import(package):
    tests = {key_of(m) for m in imported_modules(REPO / package / 'test')} - {package}
    missing = tests - declared('exec_depends', package) - declared('test_depends', package)
    assert not missing, f'{package}\'s tests import but it does not declare {sorted(missing)}'


def workspace_keys(package: str, seen: set[str] | None = None) -> set[str]:
    """Every rosdep key `rosdep install --from-paths <package>` resolves (all dependency kinds,
    test included, as rosdep's default), following the workspace packages it depends on."""
    seen = set() if seen is None else seen
    seen.add(package)
    manifest = parse_package(str(REPO / package))
    keys = {d.name for kind in ('build_depends', 'buildtool_depends', 'build_export_depends',
                                'buildtool_export_depends', 'exec_depends', 'test_depends')
            for d in getattr(manifest, kind) if d.evaluated_condition is not False}
    for key in keys & set(WORKSPACE) - seen:
        keys |= workspace_keys(key, seen)
    return keys


def test_the_robots_rosdep_install_brings_no_training_and_no_views():
    keys = workspace_keys('cospeech_ros')
    assert 'cospeech_ros_msgs' in keys and 'python3-praat-parselmouth-pip' in keys   # it reads them
    assert not keys & NOT_ON_A_ROBOT_KEYS, sorted(keys & NOT_ON_A_ROBOT_KEYS)
    sim = workspace_keys('cospeech_ros_sim')
    assert {'rviz2', 'robot_state_publisher', 'python3-matplotlib'} <= sim
    assert 'python3-torch' not in sim and 'python3-sklearn' not in sim
    assert {'python3-torch', 'python3-sklearn'} <= workspace_keys('cospeech_ros_training')


def requirement_names(path: Path) -> set[str]:
    """The distributions a requirements file names, its -r includes followed."""
    names = set()
    for line in path.read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line.startswith('-r '):
            names |= requirement_names(path.parent / line[3:].strip())
        elif line:
            names.add(re.split(r'[<>=!~ ;\[]', line, maxsplit=1)[0])
    return names


def distribution_closure(names: set[str]) -> set[str]:
    """`names` and everything pip installs for them (read from the installed metadata; extras
    and requirements whose markers do not hold here left out)."""
    from importlib.metadata import PackageNotFoundError, distribution

    from packaging.requirements import Requirement

    canonical = lambda n: re.sub(r'[-_.]+', '-', n).lower()  # noqa: E731
    todo, done = [canonical(n) for n in names], set()
    while todo:
        name = todo.pop()
        if name in done:
            continue
        done.add(name)
        try:
            requires = distribution(name).requires or []
        except PackageNotFoundError:
            pytest.fail(f'{name} (from requirements/runtime.txt) is not installed here: run make setup')
        for text in requires:
            req = Requirement(text)
            if req.marker is None or req.marker.evaluate({'extra': ''}):
                todo.append(canonical(req.name))
    return done


def test_the_robots_pip_requirements_bring_no_training_and_no_views():
    runtime = requirement_names(REPO / 'requirements' / 'runtime.txt')
    assert {'numpy', 'praat-parselmouth', 'safetensors'} <= runtime
    reached = distribution_closure(runtime)
    assert not reached & NOT_ON_A_ROBOT_DISTRIBUTIONS, sorted(reached & NOT_ON_A_ROBOT_DISTRIBUTIONS)
    assert 'matplotlib' in requirement_names(REPO / 'requirements' / 'sim.txt')
    assert {'torch', 'scikit-learn'} <= requirement_names(REPO / 'requirements' / 'training.txt')


def test_the_runtime_code_imports_neither_the_lab_nor_the_views():
    """cospeech_ros's modules and launch files import nothing of cospeech_ros_sim or
    cospeech_ros_training (cli/common.desktop_module loads a view by name, and says what to
    install where it is missing)."""
    reached = {m for folder in ('cospeech_ros', 'launch') for m in imported_modules(PACKAGE / folder)}
    assert not reached & {'cospeech_ros_sim', 'cospeech_ros_training', 'torch', 'sklearn',
                          'matplotlib'}, sorted(reached)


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
    if not (REPO / '.venv' / '.cospeech-setup-test').is_file():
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
    checkout = copy_of_repository(tmp_path / 'cospeech_ros')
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
    assert f'Python dependencies up to date (test, ros-{distro})' in second.stdout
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
