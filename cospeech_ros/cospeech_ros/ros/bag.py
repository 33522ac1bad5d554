"""Recording topics into a rosbag2 bag (MCAP, metadata version 9) with the `rosbags` library.

rosbag2 itself is C++ and not installable on machines without ROS; `rosbags` writes the same
format, and `ros2 bag play` plays the result on a ROS install. Messages are stored exactly as
rclpy serialised them (CDR), our own message definitions registered in the bag.
"""

from __future__ import annotations

import threading
from pathlib import Path

from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def msgtype(cls) -> str:
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


def typestore_with_ours():
    store = get_typestore(Stores.ROS2_JAZZY)
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory('cospeech_ros_msgs')) / 'msg'
    except (ImportError, LookupError):
        share = Path(__file__).resolve().parents[3] / 'cospeech_ros_msgs' / 'msg'
    types = {}
    for path in sorted(share.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'cospeech_ros_msgs/msg/{path.stem}'))
    store.register(types)
    return store


class BagRecorder:
    """Subscribes `node` to `topics` ({name: message class}) and writes every message.

    Topics in `sensor_topics` are subscribed with SensorData QoS (best effort), as published.
    """

    def __init__(self, node, path: str | Path, topics: dict, qos=50, sensor_topics=()) -> None:
        self.store = typestore_with_ours()
        self.writer = Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.clock = node.get_clock()
        self.count = 0
        self.lock = threading.Lock()      # callbacks may run on several executor threads
        for topic, cls in topics.items():
            connection = self.writer.add_connection(topic, msgtype(cls), typestore=self.store)
            profile = qos_profile_sensor_data if topic in sensor_topics else qos
            node.create_subscription(cls, topic, lambda msg, c=connection: self._write(c, msg), profile)

    def _write(self, connection, msg) -> None:
        data = serialize_message(msg)
        with self.lock:
            if self.writer is not None:
                self.writer.write(connection, self.clock.now().nanoseconds, data)
                self.count += 1

    def close(self) -> None:
        with self.lock:
            if self.writer is not None:
                self.writer.close()
                self.writer = None
