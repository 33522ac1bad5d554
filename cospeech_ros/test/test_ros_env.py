"""The tests' own ROS graphs: a domain with another run's nodes on it is never taken."""

from __future__ import annotations

import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from ros_env import DOMAINS, domain_lock, isolated_ros_env, nodes_answering, start_python, stop
from waiting import wait_until


def test_the_probe_sees_a_node_that_another_run_left_on_a_domain(tmp_path):
    ours = int(isolated_ros_env(tmp_path)['ROS_DOMAIN_ID'])
    # the stranger's domain is held too, so no other run on this machine meets the stranger
    other, lock = next((d, lock) for d in DOMAINS if d != ours and (lock := domain_lock(d)))
    env = dict(isolated_ros_env(tmp_path), ROS_DOMAIN_ID=str(other))
    stranger = start_python('import rclpy\nrclpy.init()\nnode = rclpy.create_node("stranger")\n'
                            'print("up", flush=True)\nrclpy.spin(node)\n', env)
    try:
        assert stranger.stdout.readline().strip() == 'up'
        wait_until(lambda: 'stranger' in nodes_answering(other), 30, 'the probe seeing "stranger"')
    finally:
        stop(stranger)
        lock.close()
    assert 'stranger' not in nodes_answering(ours)
