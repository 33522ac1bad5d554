"""The tests' own ROS graphs: a domain with another run's nodes on it is never taken, and the
node processes a test starts do not outlive it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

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


def gone(pid: int) -> bool:
    """No such process, or a zombie (where no init reaps the orphans, as in some containers)."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] == 'Z'
    except FileNotFoundError:
        return True


# A test process that starts a node and a child Python as the tests do, says their PIDs once the
# node is up, and waits to be killed.
TEST_PROCESS = r'''
import json, sys, time
sys.path.insert(0, sys.argv[1])
from ros_env import NodeProcess, isolated_ros_env, start_python
env = isolated_ros_env(sys.argv[2])
node = NodeProcess('prosody_node', env, sys.argv[2])
child = start_python('import time\ntime.sleep(600)\n', env)
deadline = time.monotonic() + 60
while 'Prosody on' not in node.output():       # activated
    assert time.monotonic() < deadline, node.output()
    time.sleep(0.2)
print(json.dumps([node.proc.pid, child.pid]), flush=True)
time.sleep(600)
'''


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='PR_SET_PDEATHSIG is Linux')
def test_the_nodes_of_a_killed_test_process_end_with_it(tmp_path):
    parent = subprocess.Popen([sys.executable, '-c', TEST_PROCESS, str(Path(__file__).parent),
                               str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        pids = json.loads(parent.stdout.readline())
        assert not any(gone(pid) for pid in pids)
    finally:
        parent.send_signal(signal.SIGKILL)       # as a CI timeout or a kill -9 of pytest does
        parent.wait()
    try:
        wait_until(lambda: all(gone(pid) for pid in pids), 20, 'the orphans ending')
    finally:
        for pid in pids:
            if not gone(pid):
                os.kill(pid, signal.SIGKILL)
    log = (tmp_path / 'prosody_node.log').read_text()
    assert 'Traceback' not in log, log[-3000:]
