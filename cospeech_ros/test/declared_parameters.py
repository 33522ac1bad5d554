"""A node's declared parameters against nodes/parameters.py, as `ros2 param describe` sees them."""

from __future__ import annotations

import contextlib
import os

from cospeech_ros.nodes import parameters

ROS_OWN = {'use_sim_time', 'start_type_description_service'}     # rclpy's, on every node


@contextlib.contextmanager
def rclpy_in(tmp_path):
    """rclpy initialised in an isolated ROS graph."""
    import rclpy
    from ros_env import isolated_ros_env

    saved = dict(os.environ)
    os.environ.update(isolated_ros_env(tmp_path))
    rclpy.init()
    try:
        yield
    finally:
        rclpy.try_shutdown()
        os.environ.clear()
        os.environ.update(saved)


def assert_declares_its_table(node) -> None:
    """`node` declares exactly its table's parameters, with their read-only flags and ranges."""
    declared = {p.name: p for p in parameters.NODES[node.get_name()]}
    own = {name for name in node._parameters if name not in ROS_OWN and not name.startswith('qos_overrides')}
    assert own == set(declared), (node.get_name(), own ^ set(declared))
    for name, p in declared.items():
        descriptor = node.describe_parameter(name)
        assert descriptor.read_only == p.read_only and p.description in descriptor.description
        if p.low is not None:
            limits = descriptor.floating_point_range or descriptor.integer_range
            assert (limits[0].from_value, limits[0].to_value) == (p.low, p.high), (name, limits)
