"""The generated interfaces round-trip through rclpy between two processes."""

from __future__ import annotations

import os
import time

import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402
from ros_env import isolated_ros_env, start_python, stop  # noqa: E402

from cospeech_ros_msgs.msg import AudioChunk, Prosody, SkeletonFrame  # noqa: E402
from cospeech_ros_msgs.srv import GenerateGesture  # noqa: E402

PEER = r'''
import rclpy, sys
from rclpy.node import Node
from cospeech_ros_msgs.msg import AudioChunk, Prosody, SkeletonFrame
from cospeech_ros_msgs.srv import GenerateGesture
from geometry_msgs.msg import Point

rclpy.init()
node = Node('echo_peer')
# echo every message back on <topic>_echo; answer the service from the request's contents
pubs = {}
for name, kind in (('audio', AudioChunk), ('prosody', Prosody), ('skeleton', SkeletonFrame)):
    pubs[name] = node.create_publisher(kind, name + '_echo', 10)
    node.create_subscription(kind, name, lambda msg, n=name: pubs[n].publish(msg), 10)

def serve(request, response):
    response.success = request.audio.sample_rate == 16000 and request.seed == 7
    response.message = f'{len(request.audio.data)} bytes {request.audio.encoding} F={request.chunk_frames}'
    response.trajectory.joint_names = ['a', 'b']
    response.frames = [SkeletonFrame(joint_names=['Head'], positions=[Point(x=1.0, y=2.0, z=3.0)])]
    return response

node.create_service(GenerateGesture, 'generate_gesture', serve)
print('ready', flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
'''


@pytest.fixture
def ros(tmp_path):
    env = isolated_ros_env(tmp_path)
    saved = dict(os.environ)
    os.environ.update(env)
    peer = start_python(PEER, env)
    rclpy.init()
    node = rclpy.create_node('roundtrip_test')
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        _, err = stop(peer)
        os.environ.clear()
        os.environ.update(saved)
        assert 'Traceback' not in err, err


def _spin_until(node, predicate, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not predicate():
        rclpy.spin_once(node, timeout_sec=0.05)
    return predicate()


def test_messages_and_service_round_trip_between_processes(ros):
    node = ros
    audio = AudioChunk(sample_rate=16000, channels=2, encoding=AudioChunk.ENCODING_S16LE,
                       data=bytes(range(256)) * 4, end_of_stream=True)
    audio.header.stamp = Time(sec=12, nanosec=345)
    audio.header.frame_id = 'mic'
    prosody = Prosody(seq=2**40 + 3, f0=123.5, intensity=61.25, voiced=True,
                      features=[0.5, -0.1, 0.01, 0.9, 0.02, -0.003], end_of_stream=True)
    skeleton = SkeletonFrame(joint_names=['Spine', 'Head'],
                             positions=[Point(x=0.1, y=0.2, z=0.3), Point(x=-1.0, y=0.0, z=2.5)])
    sent = {'audio': audio, 'prosody': prosody, 'skeleton': skeleton}
    received = {}
    pubs = {}
    for name, msg in sent.items():
        pubs[name] = node.create_publisher(type(msg), name, 10)
        node.create_subscription(type(msg), name + '_echo',
                                 lambda m, n=name: received.setdefault(n, m), 10)
    assert _spin_until(node, lambda: all(p.get_subscription_count() for p in pubs.values())), \
        'the peer process never subscribed'
    deadline = time.monotonic() + 20
    while len(received) < len(sent) and time.monotonic() < deadline:
        for name, msg in sent.items():
            if name not in received:
                pubs[name].publish(msg)
        _spin_until(node, lambda: len(received) == len(sent), timeout=0.5)
    assert set(received) == set(sent)
    assert bytes(received['audio'].data) == bytes(range(256)) * 4
    assert received['audio'].header == audio.header and received['audio'].channels == 2
    assert received['audio'].encoding == 'S16LE' and received['audio'].end_of_stream
    assert received['prosody'].seq == prosody.seq and received['prosody'].voiced
    assert received['prosody'].end_of_stream
    assert list(received['prosody'].features) == pytest.approx(list(prosody.features), abs=1e-7)
    assert received['skeleton'] == skeleton

    client = node.create_client(GenerateGesture, 'generate_gesture')
    assert client.wait_for_service(timeout_sec=20)
    request = GenerateGesture.Request(seed=7, chunk_frames=40, publish=True)
    request.audio = audio
    request.audio.sample_rate = 16000
    future = client.call_async(request)
    assert _spin_until(node, future.done)
    response = future.result()
    assert response.success and response.message == '1024 bytes S16LE F=40'
    assert response.frames[0].positions[0] == Point(x=1.0, y=2.0, z=3.0)
    assert list(response.trajectory.joint_names) == ['a', 'b']
