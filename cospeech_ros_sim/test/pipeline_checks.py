"""What a replayed bag must produce, end to end; shared by the multi-process pytest tests
(test_integration.py) and the launch_testing tests (test_launch_pipeline.py).

`TopicLog` listens to the pipeline's outputs from a test node; `play_and_collect` replays a bag
into /robot_speech and returns what came out; the `check_*` functions assert the guarantees.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from limit_oracle import audit
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray
from waiting import steady_publishing, wait_until

from cospeech_ros.model.generate import load_model
from cospeech_ros.motion.skeleton import BONES, JOINT_COUNT
from cospeech_ros.nodes.prosody_node import IDLE_FLUSH_S
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.ros.bag import BagPlayer
from cospeech_ros.ros.diagnostics import status_values
from cospeech_ros.ros.stamps import NS_PER_S, received_ns, to_ns, to_seconds
from cospeech_ros.ros.trajectory import rejection_reason
from cospeech_ros_msgs.msg import Prosody, SkeletonFrame

ROBOT = RobotConfig.load('sim')
TRAJECTORY_TOPIC = f'/{ROBOT.controller}/joint_trajectory'
# Bounds stated in docs/ros.md ("What the integration tests guarantee").
# rad, sim arm's worst |desired - actual| over a run. Trajectories start on arrival (stamp 0),
# so a hop published late by j seconds shifts the desired path by j: on a loaded 2-core machine
# (j up to ~0.1 s) at gesture speeds (3 rad/s) that alone is 0.3 rad.
# With one of the two cores kept busy (bench/ros_tests_under_load.py) j reached ~0.14 s: 0.41 rad.
TRACKING_ERROR_BOUND = 0.5
MOTION_ONSET_BOUND = 1.0           # s, first voiced Prosody -> first trajectory leaving rest
REST_RETURN_BOUND = 3.5            # s, last voiced Prosody -> the trajectory that reaches rest
# s: how far the frames' arrival may drift from a steady 20 fps (a 1 s idle flush, scheduling
# stalls); a node that held the frames back and sent them in a burst drifts by the utterance.
STREAMING_DRIFT_BOUND = 1.2
MOVED = 0.02                       # rad away from rest counts as motion


class TopicLog:
    """Every message of the pipeline's output topics, with its arrival time (monotonic)."""

    TOPICS: ClassVar[dict] = {
              'prosody': (Prosody, '/prosody'), 'trajectory': (JointTrajectory, TRAJECTORY_TOPIC),
              'markers': (MarkerArray, '/visualization_marker_array'),
              'skeleton': (SkeletonFrame, '/skeleton'), 'joints': (JointState, '/joint_states'),
              'status': (DiagnosticArray, '/diagnostics')}

    def __init__(self, node) -> None:
        self.node = node
        self.lock = threading.Lock()
        self.got: dict[str, list] = {k: [] for k in self.TOPICS}
        self.delivered: dict[str, list[float]] = {k: [] for k in self.TOPICS}
        self.subscriptions = [node.create_subscription(cls, topic, self._keep(key), 1000)
                              for key, (cls, topic) in self.TOPICS.items()]

    def _keep(self, key):
        def keep(msg, info):
            if key == 'status' and status_values(msg, 'sim_arm_node') is None:
                return              # another node's diagnostics
            # when the middleware took it (the system clock, as the stamps): what the
            # controller's callback would see, not when this test's executor got to it
            delivered = received_ns(info, time.time_ns()) / NS_PER_S
            with self.lock:
                self.got[key].append((time.monotonic(), msg))
                self.delivered[key].append(delivered)
        return keep

    def wait_for_publishers(self, timeout: float = 60.0) -> None:
        """Until each of this node's subscriptions has matched a publisher (what is published
        before a reliable subscription matches is not delivered to it)."""
        missing = lambda: [sub.topic_name for sub in self.subscriptions  # noqa: E731
                           if not sub.get_publisher_count()]
        wait_until(lambda: not missing(), timeout, f'a publisher matched on each of {missing()} (did '
                   f'a node fail to start?)')

    def clear(self) -> None:
        with self.lock:
            for v in (*self.got.values(), *self.delivered.values()):
                v.clear()

    def delivered_trajectories(self) -> list[tuple[float, JointTrajectory]]:
        """(delivery time s, message) of every trajectory, as limit_oracle.audit takes them."""
        with self.lock:
            return list(zip(self.delivered['trajectory'], (m for _, m in self.got['trajectory'])))

    def snapshot(self) -> dict[str, list]:
        with self.lock:
            return {k: list(v) for k, v in self.got.items()}

    def arm_status(self) -> dict[str, str]:
        with self.lock:
            if not self.got['status']:
                return {}
            return status_values(self.got['status'][-1][1], 'sim_arm_node')


@dataclass
class Run:
    got: dict
    status_before: dict
    status_after: dict
    played: int
    started: float               # monotonic time the first chunk was published
    delivered: list              # (delivery time s, JointTrajectory) of got['trajectory']


def wait_for_arm_status(log: TopicLog, timeout: float = 20.0) -> dict:
    return wait_until(log.arm_status, timeout, 'a status from sim_arm_node (is it running?)')


def unsettled_after_speech(log: TopicLog, finished: float) -> str:
    """What the outputs of an utterance whose last chunk went out at `finished` still lack, or
    '' once they are complete: the stream's last Prosody frames came (prosody_node flushes once
    the audio stops), the last trajectory brings the arm to rest and nothing new came for a
    second after both, and a status message came after that motion ended, so its counters
    include all of it."""
    got = log.snapshot()
    now = time.monotonic()
    # prosody_node flushes a stream IDLE_FLUSH_S after its last chunk (by its own rule)
    if now < finished + IDLE_FLUSH_S + 0.5:
        return 'the flush of the last Prosody frames'
    if not got['trajectory']:
        return f'a trajectory (none came; {len(got["prosody"])} Prosody frames did)'
    if not got['status']:
        return 'a status from sim_arm_node'
    last_frame = got['prosody'][-1][0] if got['prosody'] else finished
    arrived, last = got['trajectory'][-1]
    ends = arrived + to_seconds(last.points[-1].time_from_start)
    off_rest = np.abs(np.array(last.points[-1].positions) - ROBOT.rest).max()
    if off_rest > MOVED:
        return (f'the arm back at rest (the last of {len(got["trajectory"])} trajectories, '
                f'{now - arrived:.1f} s ago, ends {off_rest:.3f} rad from it)')
    # quiet for a second after the flush (an arm already at rest gets no new trajectory)
    if now - max(arrived, last_frame) <= 1.0:
        return (f'a quiet second (the last trajectory came {now - arrived:.1f} s ago, the last '
                f'Prosody frame {now - last_frame:.1f} s ago)')
    if got['status'][-1][0] <= ends:
        return (f'a status after the motion ended (the last came {now - got["status"][-1][0]:.1f} '
                f's ago, the motion ended {now - ends:.1f} s ago)')
    return ''


def play_and_collect(node, log: TopicLog, bag, settle: float = 3.5, rate: float = 1.0) -> Run:
    """Replay `bag` from `node` (its executor must be spinning) and collect the outputs until
    the utterance has settled (`unsettled_after_speech`), which must happen within `settle` s
    after the last chunk plus a margin for a loaded machine (the time bounds themselves are
    checked on the arrival times, by the check_* functions)."""
    before = wait_for_arm_status(log)
    player = BagPlayer(node, bag, rate)
    try:
        assert player.wait_for_subscribers(20), 'prosody_node does not subscribe to /robot_speech'
        wait_for_audio_matched(node)
        log.clear()
        started = time.monotonic()
        with steady_publishing():
            played = player.play()
    finally:
        player.close()
    finished = time.monotonic()
    wait_until(lambda: not unsettled_after_speech(log, finished), settle + 20,
               lambda: f'the utterance settled: still missing {unsettled_after_speech(log, finished)}'
                       f' ({graph(node)})')
    return Run(log.snapshot(), before, log.arm_status(), played, started, log.delivered_trajectories())


def graph(node) -> str:
    """Who is on the test's ROS graph: its nodes and each output topic's publishers (more than
    the pipeline's own means another run shares the domain)."""
    names = sorted(n for n, _ in node.get_node_names_and_namespaces())
    counts = {topic: node.count_publishers(topic) for _, topic in TopicLog.TOPICS.values()}
    return f'nodes {names}, publishers {counts}'


def wait_for_status(node, name: str, condition, what: str, timeout: float = 30.0) -> dict:
    """The values of the first status of node `name` on /diagnostics, stamped after the call,
    that meet `condition` (the nodes publish theirs once a second)."""
    since = time.time()
    statuses = []
    sub = node.create_subscription(DiagnosticArray, '/diagnostics', statuses.append, 10)

    def met():
        for array in list(statuses):
            values = status_values(array, name)
            if values and to_seconds(array.header.stamp) >= since and condition(values):
                return values
        return None
    try:
        return wait_until(met, timeout, what)
    finally:
        node.destroy_subscription(sub)


def wait_for_audio_matched(node, timeout: float = 30.0) -> None:
    """Until prosody_node says its audio subscription has matched every publisher this test
    node sees on /robot_speech: then the subscriber's side of discovery is done too, and the
    first chunk is not lost to it."""
    publishers = max(node.count_publishers('/robot_speech'), 1)
    wait_for_status(node, 'prosody_node', lambda v: int(v.get('audio_publishers', 0)) >= publishers,
                    'prosody_node matched to the audio publishers (is it running?)', timeout)


def _delta(run: Run, key: str) -> int:
    return int(run.status_after.get(key, 0)) - int(run.status_before.get(key, 0))


# -- checks -------------------------------------------------------------------------------------
def check_prosody(run: Run, expected_frames: int, audio_start_ns: int, chunk_s: float) -> dict:
    """Every frame once, in order, 20 fps on the audio clock, and streamed: each frame arrives
    within STREAMING_DRIFT_BOUND of a steady 20 fps schedule (judged on arrival order, not a
    measured rate, which one stall on a loaded machine moves more than any tolerance)."""
    frames = [m for _, m in run.got['prosody']]
    # a best-effort first chunk may be lost before the subscription settles: one chunk of slack
    slack = int(np.ceil(chunk_s / 0.05)) + 1
    assert expected_frames - slack <= len(frames) <= expected_frames, (len(frames), expected_frames)
    seqs = [f.seq for f in frames]
    breaks = [i for i, s in enumerate(seqs) if s != i]
    assert not breaks, f'Prosody seq is not 0, 1, 2, ...: frame {breaks[0]} has seq ' \
                       f'{seqs[breaks[0]]} (around it: {seqs[max(0, breaks[0] - 3):breaks[0] + 3]})'
    stamps = np.array([to_ns(f.header.stamp) for f in frames])
    np.testing.assert_allclose(np.diff(stamps), 50_000_000, atol=1_000)     # 20 fps, audio clock
    first_offset = (stamps[0] - audio_start_ns) / 1e9 - 0.025              # first frame's centre
    assert -1e-6 < first_offset < chunk_s + 1e-6, f'first frame stamped {first_offset:.4f} s late'
    voiced = [i for i, f in enumerate(frames) if f.voiced]
    assert voiced, 'no voiced frame in the speech'
    arrival = np.array([t for t, _ in run.got['prosody']])
    span = slice(voiced[0], voiced[-1] + 1)
    if voiced[-1] - voiced[0] < 40:             # under 2 s: a burst would not stand out
        return {'frames': len(frames)}
    behind = arrival[span] - 0.05 * np.arange(len(frames))[span]      # arrival less schedule
    drift = float(behind.max() - behind.min())
    assert drift <= STREAMING_DRIFT_BOUND, f'frames arrived {drift:.2f} s off a steady 20 fps'
    return {'frames': len(frames), 'drift_s': round(drift, 3)}


def check_trajectories(run: Run, tracking: bool = True) -> dict:
    """Every trajectory valid for the controller and accepted by the arm, and within the limits
    twice over: by sim_arm_node's count and by the test's own (limit_oracle, from the delivered
    points and the measured joint states); `tracking`: the measured arm within the bound of
    the command."""
    trajectories = [m for _, m in run.got['trajectory']]
    assert trajectories, 'gesture_node published no trajectory'
    for t in trajectories:
        assert rejection_reason(t, ROBOT.joint_names) is None, rejection_reason(t, ROBOT.joint_names)
    assert _delta(run, 'rejected') == 0, run.status_after.get('last_rejection')
    assert _delta(run, 'limit_violations') == 0
    assert _delta(run, 'accepted') == len(trajectories), (run.status_before, run.status_after)
    joints = [(to_seconds(m.header.stamp), m) for _, m in run.got['joints']]
    oracle, error = audit(ROBOT, run.delivered, joints)
    assert not oracle.found, f'{len(oracle.found)} violations of the limits: {oracle.found[:5]}'
    assert not tracking or error <= TRACKING_ERROR_BOUND, f'the arm {error:.3f} rad from its command'
    return {'trajectories': len(trajectories), 'tracking_error_max_rad': round(error, 4)}


def check_motion_timing(run: Run) -> dict:
    """Motion starts soon after the voice does and the arm is back at rest after the speech."""
    voiced = [t for t, m in run.got['prosody'] if m.voiced]
    trajectories = run.got['trajectory']
    moving = [t for t, m in trajectories
              if np.abs(np.array(m.points[-1].positions) - ROBOT.rest).max() > MOVED]
    assert moving, 'the arm never left its rest pose'
    assert moving[0] - voiced[0] <= MOTION_ONSET_BOUND, f'motion began {moving[0] - voiced[0]:.2f} s late'
    last = np.array(trajectories[-1][1].points[-1].positions)
    np.testing.assert_allclose(last, ROBOT.rest, atol=1e-3)
    at_rest = [t for t, m in trajectories
               if t > voiced[-1] and np.abs(np.array(m.points[-1].positions) - ROBOT.rest).max() < 1e-3]
    assert at_rest and at_rest[0] - voiced[-1] <= REST_RETURN_BOUND
    return {'motion_onset_s': round(moving[0] - voiced[0], 3),
            'rest_return_s': round(at_rest[0] - voiced[-1], 3)}


def check_markers(run: Run) -> None:
    """Valid markers (no NaN, an even LINE_LIST, unique ids), the same joints as SkeletonFrame."""
    arrays = [m for _, m in run.got['markers']]
    # (a glide's held pose and the next hop's frame can share a stamp when that hop replaces
    # the glide before it plays: any frame of that stamp)
    skeletons: dict[tuple, list] = {}
    for _, s in run.got['skeleton']:
        skeletons.setdefault((s.header.stamp.sec, s.header.stamp.nanosec), []).append(s)
    assert arrays and skeletons
    paired = 0
    for array in arrays:
        assert array.markers[0].action == Marker.DELETEALL
        body = array.markers[1:]
        assert [m.type for m in body] == [Marker.SPHERE_LIST, Marker.LINE_LIST]
        assert len({(m.ns, m.id) for m in array.markers}) == len(array.markers)
        spheres, lines = body
        assert len(spheres.points) == JOINT_COUNT and len(lines.points) % 2 == 0
        points = np.array([(p.x, p.y, p.z) for p in spheres.points + lines.points])
        assert np.all(np.isfinite(points))
        same = skeletons.get((spheres.header.stamp.sec, spheres.header.stamp.nanosec), [])
        if same:
            assert all(s.header.frame_id == spheres.header.frame_id for s in same)
            joints = points[:len(spheres.points)]
            assert any(np.allclose([(p.x, p.y, p.z) for p in s.positions], joints, atol=1e-6)
                       for s in same), 'markers unlike every SkeletonFrame of their stamp'
            paired += 1
    assert paired >= len(arrays) // 2, 'markers and SkeletonFrame do not come from the same poses'


def check_rigid_skeleton(run: Run) -> dict:
    """Every SkeletonFrame's bones at the shipped model's lengths (within 1 %), as people see it."""
    lengths_m = load_model().bone_lengths / 100.0
    parents, children = np.array(BONES).T
    frames = np.array([[(p.x, p.y, p.z) for p in s.positions] for _, s in run.got['skeleton']])
    assert len(frames), 'no SkeletonFrame'
    got = np.linalg.norm(frames[:, children] - frames[:, parents], axis=-1)
    worst = float(np.abs(got / lengths_m - 1).max())
    assert worst <= 0.01, f'bone lengths vary by {worst:.1%} from the model\'s skeleton'
    return {'bone_length_error': round(worst, 5)}


def check_all(run: Run, expected_frames: int, audio_start_ns: int, chunk_s: float) -> dict:
    """All the checks; returns what they measured (printed by the tests)."""
    measured = check_prosody(run, expected_frames, audio_start_ns, chunk_s)
    measured |= check_trajectories(run) | check_motion_timing(run) | check_rigid_skeleton(run)
    check_markers(run)
    print(measured)
    return measured
