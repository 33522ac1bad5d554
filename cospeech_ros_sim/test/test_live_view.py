"""live_view_node as Foxglove sees it: a WebSocket client of the Foxglove protocol connects,
subscribes, and decodes the robot's transforms and visuals with the schemas the server sends."""

from __future__ import annotations

import base64
import io
import json
import socket
import struct
import time

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from node_processes import spinning_test_node
from ros_env import NodeProcess, isolated_ros_env, without_packages
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from waiting import wait_until
from websockets.sync.client import connect
from yourdfpy import URDF

from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.retarget.urdf import urdf_for

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
MESSAGE_DATA = 0x01       # binary opcode of a message on a subscription


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def message_class(channel: dict):
    """The protobuf class of an advertised channel, built from its FileDescriptorSet."""
    assert channel['encoding'] == 'protobuf' and channel['schemaEncoding'] == 'protobuf', channel
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel['schema'])).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel['schemaName']))


class FoxgloveClient:
    def __init__(self, port: int) -> None:
        self.ws = connect(f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS, open_timeout=20).__enter__()
        self.channels: dict[str, dict] = {}
        self.subscriptions: dict[int, dict] = {}

    def advertised(self, topics: set[str], timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not topics <= set(self.channels):
            frame = self.ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            if isinstance(frame, str) and json.loads(frame)['op'] == 'advertise':
                self.channels |= {c['topic']: c for c in json.loads(frame)['channels']}

    def subscribe(self, *topics: str) -> None:
        subs = [{'id': k, 'channelId': self.channels[t]['id']} for k, t in enumerate(topics, 1)]
        self.subscriptions |= {s['id']: self.channels[t] for s, t in zip(subs, topics)}
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def messages(self, topic: str, count: int, timeout: float) -> list:
        """The next `count` decoded messages on `topic`."""
        deadline, got = time.monotonic() + timeout, []
        while len(got) < count:
            frame = self.ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                subscription, _ = struct.unpack_from('<IQ', frame, 1)
                channel = self.subscriptions[subscription]
                if channel['topic'] == topic:
                    got.append(message_class(channel).FromString(frame[13:]))
        return got

    def close(self) -> None:
        self.ws.close()


@pytest.fixture
def live_view(tmp_path, monkeypatch):
    port = free_port()
    env = isolated_ros_env(tmp_path)
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE'):    # the probe's graph too
        monkeypatch.setenv(key, env[key])
    node = NodeProcess('live_view_node', env, tmp_path, ('-p', f'port:={port}'))
    try:
        client = wait_until(lambda: _try_connect(port), 30, f'live_view_node listening on {port}')
        yield node, client
        client.close()
    finally:
        node.stop()


def _try_connect(port: int):
    try:
        return FoxgloveClient(port)
    except OSError:
        return None


def test_a_viewer_gets_the_robot_moving_as_its_joint_states_say(live_view):
    node, client = live_view
    robot = RobotConfig.load('sim')
    urdf = URDF.load(io.StringIO(urdf_for(robot)), load_meshes=False, build_scene_graph=True)
    pose = dict(zip(robot.joint_names, robot.rest))
    pose |= {'right_shoulder_pitch': 0.4, 'right_shoulder_roll': -0.7, 'right_elbow_bend': 1.1,
             'left_elbow_yaw': -0.5}
    client.advertised({'/tf', '/robot', '/skeleton'}, 20)
    client.subscribe('/tf', '/robot')
    with spinning_test_node('live_view_probe') as probe:
        states = probe.create_publisher(JointState, 'joint_states', 10)

        def publish() -> None:
            states.publish(JointState(header=Header(stamp=probe.get_clock().now().to_msg()),
                                      name=list(pose), position=[float(v) for v in pose.values()]))

        probe.create_timer(0.05, publish)
        [scene] = client.messages('/robot', 1, 20)
        transforms = client.messages('/tf', 3, 20)[-1].transforms
    assert node.alive, node.output()
    # the visuals: one cylinder per link of the simulated body, each in its own link's frame
    links = {e.frame_id for e in scene.entities if e.cylinders}
    assert links == {link for link in urdf.link_map if urdf.link_map[link].visuals}
    # the transforms: composed from the root, each hand where the URDF's kinematics puts it
    edges = {t.child_frame_id: t for t in transforms}
    urdf.update_cfg(pose)
    for hand in ('left_elbow_bend_link', 'right_elbow_bend_link'):
        link, position = hand, np.zeros(3)
        while link != urdf.base_link:
            t = edges[link]
            r = Rotation.from_quat([t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w])
            position = r.apply(position) + np.array([t.translation.x, t.translation.y, t.translation.z])
            link = t.parent_frame_id
        np.testing.assert_allclose(position, urdf.get_transform(hand, urdf.base_link)[:3, 3], atol=1e-6)


def test_without_the_foxglove_sdk_it_says_what_to_install(tmp_path):
    env = without_packages(isolated_ros_env(tmp_path), tmp_path, ('foxglove',))
    node = NodeProcess('live_view_node', env, tmp_path)
    wait_until(lambda: not node.alive, 30, 'live_view_node to exit')
    assert node.proc.returncode == 1
    assert 'needs the Foxglove SDK' in node.output() and 'pip install foxglove-sdk' in node.output()
    assert 'Traceback' not in node.output()
