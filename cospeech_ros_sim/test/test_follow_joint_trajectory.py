"""GenerateGesture utterances through control_msgs/FollowJointTrajectory (utterance_output:=action):
gesture_node's client against sim_arm_node's server, both with control_msgs built at test time
from its definitions, so the caller gets the controller's own completion and error codes."""

from __future__ import annotations

import os
import time

import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable')

from inputs import espeak
from interface_packages import build_interfaces
from node_processes import spinning_test_node
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_env import NodeProcess, isolated_ros_env
from waiting import wait_until

from cospeech_ros.features.audio import encode_pcm, read_wav
from cospeech_ros.ros.stamps import to_seconds
from cospeech_ros_msgs.msg import AudioChunk
from cospeech_ros_msgs.srv import GenerateGesture

DEPENDENCIES = ('action_msgs', 'builtin_interfaces', 'geometry_msgs', 'std_msgs', 'trajectory_msgs')


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('fjt')
    control_msgs = build_interfaces(tmp_path_factory.mktemp('control_msgs_ws'), 'control_msgs', DEPENDENCIES)
    saved = dict(os.environ)
    os.environ.update(isolated_ros_env(tmp))
    env = dict(os.environ, **control_msgs)
    nodes = [NodeProcess('sim_arm_node', env, tmp),
             NodeProcess('gesture_node', env, tmp, ('-p', 'utterance_output:=action'))]
    audio = read_wav(espeak(tmp / 'hello.wav', 'Hello there, nice to meet you.'))
    try:
        with spinning_test_node('fjt_test') as node:
            client = node.create_client(GenerateGesture, '/gesture_node/generate_gesture')
            assert client.wait_for_service(timeout_sec=60), nodes[1].output()[-3000:]
            yield node, client, audio, nodes
    finally:
        for process in nodes:
            process.stop()
        os.environ.clear()
        os.environ.update(saved)


def request_for(audio) -> GenerateGesture.Request:
    request = GenerateGesture.Request(seed=3, chunk_frames=40, publish=True)
    request.audio = AudioChunk(sample_rate=audio.sample_rate, channels=1, encoding='S16LE',
                               data=encode_pcm(audio.samples, 'S16LE'))
    return request


def test_the_service_answers_with_the_controllers_result_once_played(rig):
    node, client, audio, nodes = rig
    # the action server appears once sim_arm_node is up; the first call may precede it
    wait_until(lambda: node.count_publishers('/upper_body_controller/follow_joint_trajectory/_action/status'),
               30, 'the FollowJointTrajectory server of sim_arm_node')
    started = time.monotonic()
    response = client.call(request_for(audio), timeout_sec=60)
    took = time.monotonic() - started
    assert response.success, response.message
    assert 'error_code 0 (SUCCESSFUL)' in response.message
    played = to_seconds(response.trajectory.points[-1].time_from_start)
    assert took >= played - 0.1, f'answered after {took:.2f} s for {played:.2f} s of motion'
    for process in nodes:
        assert process.alive and 'Traceback' not in process.output()


def test_a_goal_the_controller_rejects_is_a_failure_with_the_reason(rig):
    node, client, audio, _ = rig
    set_active = node.create_client(SetParameters, '/sim_arm_node/set_parameters')
    assert set_active.wait_for_service(timeout_sec=10)

    def active(value: bool) -> None:
        request = SetParameters.Request(parameters=[Parameter('active', value=value).to_parameter_msg()])
        assert set_active.call(request, timeout_sec=10).results[0].successful

    active(False)
    try:
        response = client.call(request_for(audio), timeout_sec=60)
    finally:
        active(True)
    assert not response.success and 'rejected the goal' in response.message, response.message
