"""rosbag2 bags (MCAP, metadata version 9) with the `rosbags` library: record, write, replay.

rosbag2 itself is C++ and not installable on machines without ROS; `rosbags` writes the same
format, so `ros2 bag play` plays these bags on a ROS install, and `BagPlayer` plays them (and
bags from `ros2 bag record`) where `ros2 bag` is missing. Messages are stored as CDR, our own
message definitions registered in the bag, each topic with the QoS its publisher offered.
`BagPlayer` also replays our messages recorded under an earlier definition of them (before
AudioChunk and Prosody had end_of_stream), with the fields added since at their defaults;
`ros2 bag play` publishes the recorded bytes as they are, which a subscriber of the newer
definition cannot read.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.serialization import serialize_message
from rosbags.interfaces import (
    MessageDefinitionFormat,
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from cospeech_ros.features.audio import Audio, encode_pcm
from cospeech_ros.ros.stamps import NS_PER_S

AUDIO_MSGTYPE = 'cospeech_ros_msgs/msg/AudioChunk'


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


# -- QoS between rclpy and the bag's metadata ---------------------------------------------------
def _qos_time(duration: Duration) -> QosTime:
    sec, nsec = divmod(duration.nanoseconds, NS_PER_S)
    return QosTime(sec=sec, nsec=nsec)


def qos_to_bag(profile: QoSProfile) -> Qos:
    return Qos(history=QosHistory(int(profile.history)), depth=profile.depth,
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def qos_from_bag(offered: list[Qos]) -> QoSProfile:
    """The profile to replay a topic with: as offered, as `ros2 bag play` does.

    A topic without recorded QoS is replayed reliable, depth 100.
    """
    if not offered:
        return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    q = offered[0]

    def policy(kind, value, default):
        try:
            return kind(int(getattr(value, 'value', value)))
        except ValueError:
            return default

    return QoSProfile(
        history=policy(HistoryPolicy, q.history, HistoryPolicy.KEEP_LAST),
        depth=max(int(q.depth), 100),   # a player bursts faster than the original publisher
        reliability=policy(ReliabilityPolicy, q.reliability, ReliabilityPolicy.RELIABLE),
        durability=policy(DurabilityPolicy, q.durability, DurabilityPolicy.VOLATILE),
        liveliness=policy(LivelinessPolicy, q.liveliness, LivelinessPolicy.AUTOMATIC))


# -- writing ------------------------------------------------------------------------------------
def write_audio_bag(audio: Audio, path: str | Path, topic: str = '/robot_speech', chunk_s: float = 0.02,
                    start_ns: int | None = None, encoding: str = 'S16LE', frame_id: str = '') -> int:
    """Speech -> a bag of AudioChunk messages; returns the message count.

    Each message holds `chunk_s` of audio, stamped from `start_ns` on the audio clock (default:
    now) and logged at its stamp; the last is marked end_of_stream, as speech_node marks an
    utterance's.
    """
    if not chunk_s > 0:
        raise ValueError(f'chunk_s must be > 0, got {chunk_s}')
    path = Path(path)
    if path.exists():
        raise FileExistsError(f'{path} exists: rosbag2 bags are never overwritten; remove it first')
    store = typestore_with_ours()
    AudioChunk = store.types[AUDIO_MSGTYPE]
    Header, Time = store.types['std_msgs/msg/Header'], store.types['builtin_interfaces/msg/Time']
    start_ns = time.time_ns() if start_ns is None else int(start_ns)
    step = max(1, round(chunk_s * audio.sample_rate))
    count = 0
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection(topic, AUDIO_MSGTYPE, typestore=store,
                                           offered_qos_profiles=[qos_to_bag(qos_profile_sensor_data)])
        for i in range(0, len(audio.samples), step):
            ns = start_ns + round(i * 1e9 / audio.sample_rate)
            data = np.frombuffer(encode_pcm(audio.samples[i:i + step], encoding), dtype=np.uint8)
            stamp = Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)
            msg = AudioChunk(header=Header(stamp=stamp, frame_id=frame_id),
                             sample_rate=audio.sample_rate, channels=1, encoding=encoding, data=data,
                             end_of_stream=i + step >= len(audio.samples))
            writer.write(connection, ns, store.serialize_cdr(msg, AUDIO_MSGTYPE))
            count += 1
    return count


class BagRecorder:
    """Subscribes `node` to `topics` ({name: message class}) and writes every message.

    Topics in `sensor_topics` are subscribed with SensorData QoS (best effort), as published;
    the subscription's QoS is what the bag records as offered.
    """

    def __init__(self, node, path: str | Path, topics: dict, qos=50, sensor_topics=()) -> None:
        self.store = typestore_with_ours()
        self.writer = Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.clock = node.get_clock()
        self.count = 0
        self.lock = threading.Lock()      # callbacks may run on several executor threads
        for topic, cls in topics.items():
            profile = qos_profile_sensor_data if topic in sensor_topics else \
                QoSProfile(depth=qos, reliability=ReliabilityPolicy.RELIABLE)
            connection = self.writer.add_connection(topic, msgtype(cls), typestore=self.store,
                                                    offered_qos_profiles=[qos_to_bag(profile)])
            node.create_subscription(cls, topic, lambda msg, c=connection: self._write(c, msg), profile)

    def derived_topic(self, topic: str, type_name: str, latched: bool = False):
        """A topic this process computes and writes itself (not subscribed): returns write(message).

        `message` is a rosbags message of `type_name` (from `self.store.types`), so the topic needs
        no Python message package (tf2_msgs is not among the ROS wheels). `latched` records it as
        robot_state_publisher offers /tf_static and /robot_description (transient local), so a
        replay hands it to subscribers that join late.
        """
        profile = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL) if latched else \
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        connection = self.writer.add_connection(topic, type_name, typestore=self.store,
                                                offered_qos_profiles=[qos_to_bag(profile)])
        return lambda message: self._write_cdr(connection, self.store.serialize_cdr(message, type_name))

    def _write(self, connection, msg) -> None:
        self._write_cdr(connection, serialize_message(msg))

    def _write_cdr(self, connection, data) -> None:
        with self.lock:
            if self.writer is not None:
                self.writer.write(connection, self.clock.now().nanoseconds, data)
                self.count += 1

    def close(self) -> None:
        with self.lock:
            if self.writer is not None:
                self.writer.close()
                self.writer = None


# -- replay -------------------------------------------------------------------------------------
class BagPlayer:
    """Publishes a bag's messages from `node` as recorded: the serialized bytes, the offered QoS.

    Messages are paced by their log times divided by `rate`; header stamps are left as recorded,
    as `ros2 bag play` does.
    """

    def __init__(self, node, path: str | Path, rate: float = 1.0, topics: list[str] | None = None) -> None:
        if not rate > 0:
            raise ValueError(f'rate must be > 0, got {rate}')
        self.path = Path(path)
        if not (self.path / 'metadata.yaml').is_file():
            raise FileNotFoundError(f'{self.path} is not a rosbag2 bag (no metadata.yaml)')
        self.rate = rate
        self.node = node
        self.reader = Reader(self.path)
        self.reader.open()
        wanted = set(topics) if topics else None
        self.connections = [c for c in self.reader.connections if wanted is None or c.topic in wanted]
        missing = sorted((wanted or set()) - {c.topic for c in self.connections})
        if missing:
            raise ValueError(f'{self.path} has no topic {missing}; it has '
                             f'{sorted({c.topic for c in self.reader.connections})}')
        self.publishers = {}
        self.upgrades = {}        # connection id -> the bytes as the current definition has them
        # topics whose message package this install lacks (tf2_msgs on the wheels), when the
        # whole bag is played: they are left out, and said; a topic asked for by name is an error
        self.skipped: dict[str, str] = {}
        for c in list(self.connections):
            try:
                cls = _message_class(c.msgtype)
            except ValueError:
                if wanted is not None:
                    raise
                self.skipped[c.topic] = c.msgtype
                self.connections.remove(c)
                continue
            self.publishers[c.id] = node.create_publisher(cls, c.topic, qos_from_bag(
                list(getattr(c.ext, 'offered_qos_profiles', []))))
            upgrade = definition_upgrade(c)
            if upgrade is not None:
                self.upgrades[c.id] = upgrade
        self.message_count = sum(c.msgcount for c in self.connections)

    def wait_for_subscribers(self, timeout: float) -> bool:
        """Wait until every topic has a subscriber (at most `timeout` s)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in self.publishers.values()):
                return True
            time.sleep(0.05)
        return False

    def play(self, progress: bool = False) -> int:
        from tqdm import tqdm

        first = None
        started = time.monotonic()
        sent = 0
        with tqdm(total=self.message_count, unit='msg', desc=f'playing {self.path.name}',
                  disable=not progress) as bar:
            for connection, timestamp, data in self.reader.messages(connections=self.connections):
                first = timestamp if first is None else first
                delay = started + (timestamp - first) / 1e9 / self.rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                upgrade = self.upgrades.get(connection.id)
                try:
                    self.publishers[connection.id].publish(data if upgrade is None else upgrade(data))
                except RCLError:
                    if self.node.context.ok():
                        raise
                    # Ctrl-C or a kill mid-play: rclpy's signal handler shut the context down
                    raise ExternalShutdownException() from None
                sent += 1
                bar.update(1)
        return sent

    def close(self) -> None:
        self.reader.close()


OUR_PACKAGE = 'cospeech_ros_msgs/'


def definition_upgrade(connection):
    """Recorded bytes -> today's, for a connection of our messages under an earlier definition.

    The fields added since take their defaults. None when the bag's definition is today's (the
    bytes are published as recorded) or the type is not ours; ValueError when a field cannot be
    carried over.
    """
    msgdef = connection.msgdef
    if not connection.msgtype.startswith(OUR_PACKAGE) or msgdef.format != MessageDefinitionFormat.MSG:
        return None        # not ours, or a bag without (readable) definitions: as recorded
    ours = typestore_with_ours()
    try:
        recorded = get_types_from_msg(msgdef.data, connection.msgtype)
    except TypesysError:
        return None        # a definition rosbags cannot parse: as recorded

    def fields(typedefs, name):
        return [(f.lower(), desc) for f, desc in typedefs[name][1]]

    changed = sorted(name for name in recorded if name.startswith(OUR_PACKAGE)
                     and name in ours.fielddefs and fields(recorded, name) != fields(ours.fielddefs, name))
    if not changed:
        return None
    old = Typestore()          # the bag's own definitions (with the std_msgs they use)
    old.register(recorded)
    for name in changed:
        _check_upgradable(fields(recorded, name), fields(ours.fielddefs, name), name)

    def upgrade(data):
        message = old.deserialize_cdr(data, connection.msgtype)
        return bytes(ours.serialize_cdr(_as_current(message, connection.msgtype, ours), connection.msgtype))
    return upgrade


# a field added to one of our messages since a bag was recorded takes its type's default
BASE_DEFAULTS = {'bool': False, 'string': ''}


def _check_upgradable(recorded: list, current: list, name: str) -> None:
    was = dict(recorded)
    for field, desc in current:
        if field in was:
            if was[field] != desc:
                raise ValueError(f'cannot replay {name}: its field {field!r} changed type since the bag '
                                 f'was recorded ({was[field]} -> {desc})')
        elif desc[0] != Nodetype.BASE:
            raise ValueError(f'cannot replay {name}: the field {field!r} is newer than the bag and has '
                             f'no default to fill in')


def _as_current(message, name: str, store):
    """The rosbags message `message` (another store's class) as `store`'s class of `name`."""
    values = {}
    for field, desc in store.fielddefs[name][1]:
        if hasattr(message, field):
            value = getattr(message, field)
            values[field] = _as_current(value, desc[1], store) if desc[0] == Nodetype.NAME else value
        else:
            base = desc[1][0]
            values[field] = BASE_DEFAULTS.get(base, 0.0 if base.startswith('float') else 0)
    return store.types[name](**values)


def _message_class(name: str):
    # rosidl_runtime_py.utilities.get_message does this, but it is not among the PyPI wheels.
    import importlib

    package, kind, cls = name.split('/')
    try:
        return getattr(importlib.import_module(f'{package}.{kind}'), cls)
    except (AttributeError, ModuleNotFoundError) as err:
        raise ValueError(f'cannot replay {name}: its package is not installed here ({err})') from err
