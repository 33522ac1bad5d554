"""`ros2 launch` with the managed nodes, for full ROS 2 installs: all three active, or status 1.

gesture.launch.py (speech:=true, the simulated arm) is started as a user starts it; `ros2
lifecycle get` must find prosody_node, gesture_node and speech_node active, and `ros2 lifecycle
set /gesture_node deactivate` must work as on any managed node. With a broken model the launch
must end by itself with status 1 and gesture_node's reason. Where ros2launch is missing (the
PyPI wheels) the module is skipped; test_lifecycle.py drives the same nodes and lifecycle_manager
as processes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

pytest.importorskip('ros2launch', reason='ros2launch is not installed (it comes with a ROS 2 install, '
                    'not with the PyPI wheels); test_lifecycle.py covers the nodes without it')

from ros_env import dying_with_this_process, isolated_ros_env
from waiting import wait_until

NODES = ('prosody_node', 'gesture_node', 'speech_node')


def ros2(*args: str, env: dict, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run(['ros2', *args], env=env, capture_output=True, text=True, timeout=timeout)


def test_the_launch_brings_the_three_nodes_to_active(tmp_path):
    env = isolated_ros_env(tmp_path)
    log = (tmp_path / 'launch.log').open('w')
    command = ['ros2', 'launch', 'cospeech_ros', 'gesture.launch.py', 'speech:=true', 'use_sim_arm:=true']
    launch = subprocess.Popen(dying_with_this_process(command), env=env, stdout=log,
                              stderr=subprocess.STDOUT, start_new_session=True)
    try:
        def states():
            return [ros2('lifecycle', 'get', f'/{n}', env=env).stdout.split(' ')[0] for n in NODES]
        wait_until(lambda: states() == ['active'] * 3, 90, 'the three nodes active')
        assert 'every managed node is active' in (tmp_path / 'launch.log').read_text()
        result = ros2('lifecycle', 'set', '/gesture_node', 'deactivate', env=env)
        assert 'Transitioning successful' in result.stdout, result.stdout + result.stderr
        assert ros2('lifecycle', 'get', '/gesture_node', env=env).stdout.startswith('inactive')
        assert launch.poll() is None
    finally:
        os.killpg(launch.pid, signal.SIGINT)
        launch.wait(30)
    assert launch.returncode == 0, (tmp_path / 'launch.log').read_text()[-3000:]


def test_a_failed_configure_ends_the_launch_with_status_1_and_the_reason(tmp_path):
    env = isolated_ros_env(tmp_path)
    broken = tmp_path / 'broken.safetensors'
    broken.write_bytes(b'not a bundle')
    started = time.monotonic()
    result = subprocess.run(['ros2', 'launch', 'cospeech_ros', 'gesture.launch.py', f'model:={broken}'],
                            env=env, capture_output=True, text=True, timeout=120)
    out = result.stdout + result.stderr
    assert result.returncode == 1, out[-3000:]
    assert 'gesture_node: configure failed: ' in out and 'not a readable safetensors' in out, out[-3000:]
    assert time.monotonic() - started < 60
