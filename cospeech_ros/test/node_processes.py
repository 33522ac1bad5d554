"""The installed node executables as child processes, and a test node spinning in a thread."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import rclpy
from ament_index_python.packages import get_package_prefix
from rclpy.executors import SingleThreadedExecutor

from cospeech_ros.launch_description import default_params_file


def executable(name: str) -> Path:
    """lib/cospeech_ros/<name>, where `ros2 run` and launch find it."""
    return Path(get_package_prefix('cospeech_ros')) / 'lib' / 'cospeech_ros' / name


class NodeProcess:
    """One node run as a robot runs it: the executable with the shipped parameters YAML.

    stdout and stderr go to `<log_dir>/<name>.log`, so a test can read what the node logged."""

    def __init__(self, name: str, env: dict, log_dir: Path, args: tuple[str, ...] = ()) -> None:
        self.name, self.env, self.args = name, env, args
        self.log_path = Path(log_dir) / f'{name}.log'
        self.proc: subprocess.Popen | None = None
        self.start()

    def start(self) -> None:
        command = [str(executable(self.name)), '--ros-args', '--params-file',
                   str(default_params_file()), *self.args]
        with self.log_path.open('a') as out:
            self.proc = subprocess.Popen(command, env=self.env, stdout=out, stderr=subprocess.STDOUT,
                                         start_new_session=True)

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def output(self) -> str:
        return self.log_path.read_text(errors='replace') if self.log_path.exists() else ''

    def wait_for_output(self, text: str, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if not self.alive:
                return False
            time.sleep(0.05)
        return False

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


@contextlib.contextmanager
def spinning_test_node(name: str):
    """rclpy initialised, a node spinning on a single-threaded executor in a daemon thread."""
    rclpy.init()
    node = rclpy.create_node(name)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        yield node
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


NODES = ('prosody_node', 'gesture_node', 'sim_arm_node')


@contextlib.contextmanager
def running_pipeline(tmp: Path, test_node_name: str):
    """The three nodes as processes in an isolated ROS graph, and a spinning test node with a
    TopicLog on their outputs, once they all publish: yields (node, log, {name: NodeProcess})."""
    from pipeline_checks import TopicLog
    from ros_env import isolated_ros_env

    saved = dict(os.environ)
    env = isolated_ros_env(tmp)
    os.environ.update(env)
    nodes = {name: NodeProcess(name, env, tmp) for name in NODES}
    try:
        with spinning_test_node(test_node_name) as node:
            log = TopicLog(node)
            log.wait_for_publishers()
            yield node, log, nodes
    finally:
        for process in nodes.values():
            process.stop()
        os.environ.clear()
        os.environ.update(saved)
