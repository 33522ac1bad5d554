"""ROS graphs of their own for the tests and benchmarks: a domain no other run holds and no
node answers on, localhost discovery, temp logs, and the installed nodes as child processes (as
a robot or `ros2 launch` runs them, on machines without `ros2 launch`)."""

from __future__ import annotations

import fcntl
import os
import secrets
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from cospeech_ros.launch_description import default_params_file

# 1..101 are the domains whose DDS ports do not overlap the Linux ephemeral range
DOMAINS = range(1, 102)
PROBE_S = 1.5        # a new participant hears every existing one within its first announcements
_held_domain: tuple | None = None


def run_domain_id() -> int:
    """This process's ROS domain: one that no other test or benchmark run holds and no ROS node
    answers on, held until the process exits.

    The lock file per domain keeps two runs on this machine apart (as a random pick from 1-100
    sometimes did not); the probe keeps apart runs whose lock files this one cannot see, such as
    containers sharing the host's network and shared memory. The search starts at a random
    domain, so two such runs starting together rarely probe the same one.
    """
    global _held_domain
    if _held_domain is None:
        start = secrets.randbelow(len(DOMAINS))
        for domain in [*DOMAINS[start:], *DOMAINS[:start]]:
            lock = domain_lock(domain)
            if lock is None:
                continue
            if nodes_answering(domain):
                lock.close()
                continue
            _held_domain = (lock, domain)
            break
        else:
            raise RuntimeError(f'every ROS domain in {DOMAINS.start}-{DOMAINS.stop - 1} is held by '
                               f'another test or benchmark run, or has ROS nodes on it: wait for them')
    return _held_domain[1]


def domain_lock(domain: int):
    """The lock file of `domain`, locked for this process, or None when another run holds it."""
    lock = open(Path(tempfile.gettempdir()) / f'cospeech_ros-domain-{domain}.lock', 'w')
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        return None
    return lock


def nodes_answering(domain: int) -> list[str]:
    """The ROS nodes a probe node on `domain` (localhost discovery) sees within PROBE_S."""
    probe = 'cospeech_ros_domain_probe'
    code = (f'import time, rclpy\nrclpy.init()\nnode = rclpy.create_node({probe!r})\n'
            f'time.sleep({PROBE_S})\n'
            f'print(*(n for n, _ in node.get_node_names_and_namespaces() if n != {probe!r}))\n')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                            timeout=60)
    if result.returncode:
        raise RuntimeError(f'the probe of ROS domain {domain} failed: {result.stderr[-2000:]}')
    return result.stdout.split()


def isolated_ros_env(log_dir) -> dict:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(run_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_LOG_DIR=str(log_dir), PYTHONUNBUFFERED='1')
    return env


TRAINING_ONLY = ('torch', 'sklearn', 'matplotlib')   # not in requirements/runtime.txt


def without_packages(env: dict, folder, names=TRAINING_ONLY) -> dict:
    """`env` in which importing any of `names` fails, as on a robot with the runtime profile.

    Each name becomes a package that raises ImportError, first on PYTHONPATH (which the ROS
    wheels' re-exec keeps).
    """
    for name in names:
        package = Path(folder) / name
        package.mkdir(parents=True, exist_ok=True)
        (package / '__init__.py').write_text(
            f'raise ImportError("{name} is not installed: runtime profile (test block)")\n')
    return dict(env, PYTHONPATH=os.pathsep.join(filter(None, [str(folder), env.get('PYTHONPATH')])))


# Run in the child before the command: the kernel sends it SIGTERM (a node's clean shutdown)
# when the process that started it dies, a killed pytest or a CI timeout included, so no node
# outlives its test in the session of its own that keeps SIGINT apart. subprocess has no such
# option and its preexec_fn is unsafe beside the tests' executor threads, so this wrapper sets
# it (prctl PR_SET_PDEATHSIG, kept across exec) and becomes the command; it skips the site
# packages (-S), so a node's start-up stays what the benchmarks measure within a Python start.
_DIE_WITH_PARENT = """
import ctypes, os, signal, sys
ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)    # 1 = PR_SET_PDEATHSIG
if os.getppid() != int(sys.argv[1]):
    sys.exit('the process that started this one has gone')
os.execvp(sys.argv[2], sys.argv[2:])
"""


def dying_with_this_process(command: list[str]) -> list[str]:
    """`command`, ended by SIGTERM when this process dies (Linux; elsewhere as it is)."""
    if not sys.platform.startswith('linux'):
        return command
    return [sys.executable, '-S', '-E', '-c', _DIE_WITH_PARENT, str(os.getpid()), *command]


def start_python(code: str, env: dict) -> subprocess.Popen:
    """A child Python in its own process group (so SIGINT reaches it and only it).

    It ends with this process."""
    return subprocess.Popen(dying_with_this_process([sys.executable, '-c', code]), env=env,
                            start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> tuple[str, str]:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            return proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.communicate()


EXECUTABLE_PACKAGES = ('cospeech_ros', 'cospeech_ros_sim', 'cospeech_ros_training')


def executable(name: str) -> Path:
    """lib/<package>/<name> of the package that installs it, where `ros2 run` and launch find it."""
    for package in EXECUTABLE_PACKAGES:
        try:
            path = Path(get_package_prefix(package)) / 'lib' / package / name
        except PackageNotFoundError:
            continue
        if path.is_file():
            return path
    raise FileNotFoundError(f'no package of {EXECUTABLE_PACKAGES} installs {name}: make setup')


def tear_down(executor, node, processes) -> None:
    """End a test's own rclpy node and its executor, then stop the node processes: none crashed."""
    import rclpy

    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    for process in processes:
        process.stop()
    for process in processes:
        assert 'Traceback' not in process.output(), process.output()[-3000:]


class NodeProcess:
    """One node run as a robot runs it: the executable with the shipped parameters YAML.

    A lifecycle node activates itself (`autostart`) unless `managed` (a lifecycle_manager or the
    test drives it). stdout and stderr go to `<log_dir>/<name>.log`, so a test can read what the
    node logged. It ends with the test process.
    """

    def __init__(self, name: str, env: dict, log_dir: Path, args: tuple[str, ...] = (),
                 managed: bool = False) -> None:
        from cospeech_ros.launch_description import MANAGED

        if name in MANAGED and not managed:
            args = ('-p', 'autostart:=true', *args)
        self.name, self.env, self.args = name, env, args
        self.log_path = Path(log_dir) / f'{name}.log'
        self.proc: subprocess.Popen | None = None
        self.start()

    def start(self) -> None:
        command = [str(executable(self.name)), '--ros-args', '--params-file',
                   str(default_params_file()), *self.args]
        with self.log_path.open('a') as out:
            self.proc = subprocess.Popen(dying_with_this_process(command), env=self.env, stdout=out,
                                         stderr=subprocess.STDOUT, start_new_session=True)

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def output(self) -> str:
        return self.log_path.read_text(errors='replace') if self.log_path.exists() else ''

    def stop(self, timeout: float = 10.0) -> int | None:
        if self.alive:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.proc.returncode if self.proc else None

    def restart(self) -> None:
        self.stop()
        self.start()

    def rss_mb(self) -> float:
        """Resident memory (MiB) from /proc (Linux; what `ps` shows as RSS)."""
        for line in Path(f'/proc/{self.proc.pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
        raise RuntimeError(f'no VmRSS for {self.name}')
