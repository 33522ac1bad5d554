"""A test node spinning in a thread, and the three nodes as processes around it."""

from __future__ import annotations

import contextlib
import os
import threading
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from ros_env import NodeProcess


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
    TopicLog on their outputs, once they all publish: yields (node, log, {name: NodeProcess}).

    The nodes run where torch, scikit-learn and matplotlib cannot be imported (the runtime
    profile, requirements/runtime.txt), so every test on them proves the runtime needs none.
    """
    from pipeline_checks import TopicLog
    from ros_env import isolated_ros_env, without_packages

    saved = dict(os.environ)
    env = isolated_ros_env(tmp)
    os.environ.update(env)
    node_env = without_packages(env, tmp / 'blocked')
    nodes = {name: NodeProcess(name, node_env, tmp) for name in NODES}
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
