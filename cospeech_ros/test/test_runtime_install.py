"""The robot's install: `scripts/setup.sh runtime` on a copy of the repository, in an environment
that has nothing of this one, brings the nodes and none of the lab or the desktop views (no torch,
scikit-learn or matplotlib, no cospeech_ros_sim or cospeech_ros_training), and there
prosody_node and gesture_node turn a bag of speech into joint trajectories."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from inputs import copy_of_repository
from ros_env import dying_with_this_process

REPO = Path(__file__).resolve().parents[2]
TRAJECTORIES = '/upper_body_controller/joint_trajectory'
# what a plain shell on a robot has; nothing of this workspace, its .venv or a sourced ROS
KEPT = ('HOME', 'USER', 'LANG', 'LC_ALL', 'TERM', 'TMPDIR', 'CI', 'SSL_CERT_FILE', 'REQUESTS_CA_BUNDLE',
        'http_proxy', 'https_proxy', 'HTTP_PROXY', 'HTTPS_PROXY', 'no_proxy', 'NO_PROXY')

PROBE = textwrap.dedent(f'''
    import json, sys, time
    import rclpy
    from trajectory_msgs.msg import JointTrajectory
    rclpy.init()
    node = rclpy.create_node('runtime_install_probe')
    got = []
    node.create_subscription(JointTrajectory, '{TRAJECTORIES}', got.append, 10)
    deadline = time.monotonic() + 60
    while node.count_publishers('{TRAJECTORIES}') == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    print('subscribed', flush=True)
    deadline = time.monotonic() + 120
    while sum(bool(m.points) for m in got) < 3 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    moving = [m for m in got if m.points]
    print(json.dumps({{'trajectories': len(moving),
                      'joints': list(moving[0].joint_names) if moving else [],
                      'points': sum(len(m.points) for m in moving)}}), flush=True)
''')


def robot_shell(tmp_path: Path) -> dict:
    env = {k: os.environ[k] for k in KEPT if k in os.environ}
    env.update({k: v for k, v in os.environ.items() if k.startswith('PIP_')})
    ours = (str(REPO / '.venv'), str(REPO / 'install'), sys.prefix)
    env['PATH'] = os.pathsep.join(p for p in os.environ['PATH'].split(os.pathsep)
                                  if p and not p.startswith(ours))
    # the interpreter the .venv was made from: a robot's own Python 3.11
    env['COSPEECH_PYTHON'] = sys._base_executable
    from ros_env import run_domain_id

    env.update(ROS_DOMAIN_ID=str(run_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_LOG_DIR=str(tmp_path / 'ros_log'), PYTHONUNBUFFERED='1')
    return env


def in_checkout(checkout: Path, env: dict, *command: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([str(checkout / 'scripts' / 'env.sh'), *command], env=env, cwd=checkout,
                          capture_output=True, text=True, **kwargs)


def start(checkout: Path, env: dict, log: Path, *command: str) -> subprocess.Popen:
    with log.open('w') as out:
        command = dying_with_this_process([str(checkout / 'scripts' / 'env.sh'), *command])
        return subprocess.Popen(command, env=env, cwd=checkout, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)


def stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.fixture(scope='module')
def runtime_checkout(tmp_path_factory) -> tuple[Path, dict]:
    if os.environ.get('ROS_DISTRO'):
        pytest.skip('a ROS install: its .venv sees the system Python packages, so what the runtime '
                    'brings is rosdep\'s to decide (test_package checks the manifests)')
    tmp = tmp_path_factory.mktemp('robot')
    checkout = copy_of_repository(tmp / 'cospeech_ros')
    env = robot_shell(tmp)
    setup = subprocess.run(['bash', str(checkout / 'scripts' / 'setup.sh'), 'runtime'], env=env,
                           cwd=checkout, capture_output=True, text=True, timeout=1500)
    assert setup.returncode == 0, setup.stdout[-4000:] + setup.stderr[-4000:]
    assert 'runtime ready' in setup.stdout, setup.stdout[-2000:]
    return checkout, env


def test_the_runtime_install_has_nothing_of_the_lab_or_the_views(runtime_checkout, speech_wav):
    checkout, env = runtime_checkout
    listed = in_checkout(checkout, env, 'python', '-m', 'pip', 'list', '--format', 'json', timeout=120)
    assert listed.returncode == 0, listed.stderr
    installed = {p['name'].lower() for p in json.loads(listed.stdout)}
    assert {'numpy', 'praat-parselmouth', 'safetensors', 'ros-rclpy'} <= installed
    assert not installed & {'torch', 'scikit-learn', 'matplotlib'}, sorted(installed)
    built = {p.name for p in (checkout / 'install').iterdir() if p.is_dir()}
    assert {'cospeech_ros', 'cospeech_ros_msgs'} <= built
    assert not built & {'cospeech_ros_sim', 'cospeech_ros_training'}, built
    # a tool's option that needs the views says what to install, before any work and without a trace
    preview = in_checkout(checkout, env, 'cospeech-generate', str(speech_wav), '-o', 'x.npy',
                          '--preview', 'x.mp4', timeout=120)
    assert preview.returncode == 2, preview.stdout + preview.stderr
    assert 'cospeech_ros_sim' in preview.stderr and 'make demo' in preview.stderr, preview.stderr
    assert 'Traceback' not in preview.stderr
    sim_arm = in_checkout(checkout, env, 'cospeech-bringup', '--sim-arm', timeout=120)
    assert sim_arm.returncode == 2 and 'cospeech_ros_sim' in sim_arm.stderr, sim_arm.stderr


def test_prosody_and_gesture_node_turn_a_bag_into_trajectories_there(runtime_checkout, speech_wav, tmp_path):
    checkout, env = runtime_checkout
    bag = tmp_path / 'speech_bag'
    recorded = in_checkout(checkout, env, 'cospeech-bag', 'record', str(speech_wav), '-o', str(bag),
                           timeout=120)
    assert recorded.returncode == 0, recorded.stdout + recorded.stderr
    params = checkout / 'install' / 'cospeech_ros' / 'share' / 'cospeech_ros' / 'config' / 'gesture.yaml'
    # the two lifecycle nodes and lifecycle_manager, which brings them to active, as the launch does
    nodes = [start(checkout, env, tmp_path / f'{name}.log', name, '--ros-args', '--params-file', str(params))
             for name in ('prosody_node', 'gesture_node', 'lifecycle_manager')]
    probe_command = [str(checkout / 'scripts' / 'env.sh'), 'python', '-c', PROBE]
    probe = subprocess.Popen(dying_with_this_process(probe_command), env=env, cwd=checkout,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
    player = None
    try:
        assert probe.stdout.readline().strip() == 'subscribed'
        player = start(checkout, env, tmp_path / 'play.log', 'cospeech-bag', 'play', str(bag))
        out, err = probe.communicate(timeout=180)
    finally:
        for process in [probe, *nodes, *([player] if player else [])]:
            stop(process)
    logs = {p.name: p.read_text() for p in tmp_path.glob('*.log')}
    result = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
    assert result.get('trajectories', 0) >= 3, (result, err[-2000:], {k: v[-2000:] for k, v in logs.items()})
    assert 'left_shoulder_pitch' in result['joints'] and result['points'] > 0, result
    for name, text in logs.items():
        assert 'Traceback' not in text, f'{name}:\n{text[-3000:]}'
