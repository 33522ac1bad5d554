"""The guarantees a robot needs before it runs the package (README, "Safety"), property-based:
for any noise and any prosody, extremes included, every trajectory gesture_node's path
(GestureStreamer -> TrajectoryPlanner -> make_trajectory) produces is within the robot's
position, velocity and acceleration limits and is one joint_trajectory_controller accepts."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cospeech_ros.features.prosody import FEATURE_COUNT
from cospeech_ros.model.bundle import ModelBundle, build_meta, load_bundle, save_bundle
from cospeech_ros.model.generate import load_model
from cospeech_ros.model.networks import Generator
from cospeech_ros.model.scaler import MinMaxScaler
from cospeech_ros.retarget.planner import TrajectoryPlanner
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.streaming.gesture_stream import GestureStreamer, StreamSettings
from cospeech_ros.timebase import FRAME_PERIOD

trajectory = pytest.importorskip('cospeech_ros.ros.trajectory', reason='trajectory_msgs is not importable')

TOLERANCE = 1e-9
extreme = st.one_of(st.floats(-1e6, 1e6, allow_nan=False), st.sampled_from([0.0, -1e6, 1e6, 1e-12]))


@pytest.fixture(scope='module')
def bundles(tmp_path_factory) -> dict[str, ModelBundle]:
    """The shipped model and an untrained CGAN (wild, noise-driven motion)."""
    torch.manual_seed(1)
    G = Generator()
    path = tmp_path_factory.mktemp('safety') / 'random.safetensors'
    save_bundle(path, G, MinMaxScaler(np.zeros(6), np.array([1.5, .03, .004, 2.2, .02, .004])),
                MinMaxScaler(np.tile([-40.0, 40.0, -60.0], 11), np.tile([40.0, 160.0, 40.0], 11)),
                build_meta('cgan', G, {}, {}))
    return {'shipped': load_model(None), 'random': load_bundle(path)}


def run_pipeline(bundle, robot, features, seed, chunk, activity, measured_every):
    """Drive the streamer and planner as gesture_node does; return every trajectory's points,
    the committed positions in order, and the resyncs."""
    streamer = GestureStreamer(bundle, StreamSettings(chunk_frames=chunk, seed=seed))
    planner = TrajectoryPlanner(robot, FRAME_PERIOD)
    rng = np.random.default_rng(seed)
    trajectories, committed, resyncs = [], [robot.rest], []
    for i, frame in enumerate(features):
        for hop in (streamer.push(frame), streamer.flush() if i == len(features) - 1 else []):
            if not hop:
                continue
            poses = np.array([p for _, p in hop])
            predicted = np.array([p for _, p in streamer.predicted()]) if streamer.predicted() else None
            measured = None
            if measured_every and i % measured_every == 0:     # the arm somewhere else entirely
                measured = rng.uniform(robot.limits.lower, robot.limits.upper)
            positions, gap = planner.plan(poses, activity, predicted, measured, first=0.1)
            trajectories.append(positions)
            committed.extend(positions[:len(poses)])
            if gap is not None:
                resyncs.append(len(committed) - len(poses))
    return trajectories, np.array(committed), resyncs


# Any model, robot, prosody (extremes included), noise and arm; derandomized so that CI runs the
# same examples every time.
@settings(max_examples=50, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(model=st.sampled_from(['shipped', 'random']), robot_name=st.sampled_from(['sim', 'nao', 'pepper']),
       features=st.integers(20, 60).flatmap(
           lambda n: arrays(np.float64, (n, FEATURE_COUNT), elements=extreme)),
       seed=st.integers(0, 2**31 - 1), chunk=st.one_of(st.none(), st.integers(1, 80)),
       activity=st.floats(0, 1), measured_every=st.sampled_from([0, 0, 7]))
def test_every_trajectory_is_within_the_limits_and_accepted(bundles, model, robot_name, features, seed,
                                                           chunk, activity, measured_every):
    robot = RobotConfig.load(robot_name)
    lim = robot.limits
    trajectories, committed, resyncs = run_pipeline(bundles[model], robot, features, seed, chunk,
                                                    activity, measured_every)
    assert trajectories
    for positions in trajectories:
        assert np.all(np.isfinite(positions))
        assert np.all(positions >= lim.lower - TOLERANCE) and np.all(positions <= lim.upper + TOLERANCE)
        # within one trajectory (final frames, then predicted ones) no segment is too fast
        assert np.all(np.abs(np.diff(positions, axis=0)) <= lim.velocity * FRAME_PERIOD + TOLERANCE)
        msg = trajectory.make_trajectory(robot.joint_names, positions, FRAME_PERIOD, first=0.1)
        assert trajectory.rejection_reason(msg, robot.joint_names) is None
    # the committed motion, hop after hop, respects the velocity and acceleration limits, except
    # where the plan restarted from a measured position (at rest there)
    velocity = np.diff(committed, axis=0) / FRAME_PERIOD
    restart = restarts(len(velocity), resyncs)
    assert np.all(np.abs(velocity[~restart]) <= lim.velocity + TOLERANCE)
    acceleration = np.diff(velocity, axis=0) / FRAME_PERIOD
    ok = ~(restart[1:] | restart[:-1])
    excess = np.abs(acceleration[ok]) - lim.acceleration
    assert np.all(excess <= 1e-6), f'acceleration above the limit by up to {excess.max():.4g}'


def restarts(segments: int, resyncs: list[int]) -> np.ndarray:
    restart = np.zeros(segments, dtype=bool)
    for index in resyncs:
        restart[max(0, index - 1)] = True
    return restart
