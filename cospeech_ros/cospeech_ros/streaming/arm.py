"""What the controller executes, and trajectories that go on from it within the limits.

`ArmPlan` keeps the commanded path: what gesture_node sent, played by the released
joint_trajectory_controller's rules (retarget/playback.py), and the measured joints. It builds
every trajectory the session sends (`anchored`): stamped with the time it is planned (the points'
times absolute), it starts with that path until its first new point, at least `lead_time` ahead,
so the message may reach the controller up to `lead_time` minus a frame late and the controller
simply goes on along its path into the new motion; the new motion is planned from the
controller's position and velocity there, within the velocity and acceleration limits, and
ends braking to a stop, so a trajectory that is never followed (a stalled computer) leaves the
arm still, not lurching. While the arm moves, all points lie on one 50 ms grid, so a new
trajectory's points coincide with the running one's.

When the measured joints show the arm elsewhere (the controller rejected trajectories or was
inactive), the plan goes on from the measured position, timed for the controller to reach it
from either state. Measurements that cannot be (not finite, far outside the limits) are refused.

ROS-free; times are ROS-clock integer nanoseconds.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cospeech_ros.retarget.limits import RateLimiter
from cospeech_ros.retarget.playback import TrajectoryPlayback
from cospeech_ros.retarget.robot import Retargeter, RobotConfig
from cospeech_ros.timebase import FRAME_NS, FRAME_PERIOD

MEASURED_FRESH_S = 0.5   # joint states older than this are not used
MEASURED_MARGIN = 0.1    # rad: a joint measured further outside its limits is refused
# ns a trajectory is allowed at least to reach the controller: one sent later than its first new
# point minus a frame minus this (planning took long on a busy computer) is planned again
DELIVERY_MIN_NS = 40_000_000
REST_TOLERANCE = 1e-4    # rad: this close to rest is on it


@dataclass
class Hop:
    """One trajectory to publish: header.stamp `stamp_ns`, a point every frame from `first` s.

    Points before `new_at` are the controller's own path (the running trajectory); the frames of
    the hop follow, then the frames only predicted so far and a stop. `frames`: the hop's final
    frames, (audio stamp ns, when its pose plays ns, pose cm), for the skeleton topic; `pose` the
    last of them. `lateness_s`: how far behind its schedule the hop's first frame came;
    `skipped`: its frames left out for it.
    """

    positions: np.ndarray
    first: float
    stamp_ns: int
    pose: np.ndarray | None = None
    frames: list = field(default_factory=list)
    new_at: int = 0
    kind: str = 'stream'          # stream, glide, rest, utterance or hold
    lateness_s: float = 0.0
    skipped: int = 0
    final_end_ns: int = 0         # when its last final point plays
    end_activity: float = 0.0     # the activity (before smoothstep) there, for an utterance
    committed: RateLimiter | None = field(default=None, repr=False)   # the limiter there
    replan: Callable[[int], Hop | None] | None = field(default=None, repr=False)

    def time_ns(self, point: int) -> int:
        return self.stamp_ns + round(self.first * 1e9) + point * FRAME_NS

    @property
    def send_by_ns(self) -> int:
        """Sent later than this, it may reach the controller after its own path has ended."""
        return self.time_ns(self.new_at) - FRAME_NS - DELIVERY_MIN_NS


def grid_from(ref_ns: int, t_ns: int) -> int:
    """The first time at or after `t_ns` on the 50 ms grid through `ref_ns`."""
    return int(ref_ns + -(-(int(t_ns) - int(ref_ns)) // FRAME_NS) * FRAME_NS)


class ArmPlan:
    def __init__(self, robot: RobotConfig, report) -> None:
        """`robot` with the acceleration the motion is planned with; `report` as the session's."""
        self.robot, self.report = robot, report
        self.retargeter = Retargeter(robot, FRAME_PERIOD)
        self.playback = TrajectoryPlayback(robot.rest)    # what the controller executes
        self.committed: tuple[RateLimiter, int] | None = None   # the last sent hop's final state
        self.next_ns: int | None = None   # the frame after the last sent hop's final ones
        self.measured: tuple[int, np.ndarray] | None = None
        self.no_points_before_ns = 0      # after a resync: time for the controller to join
        self.resyncs = 0                  # how often planning found the arm elsewhere

    def joint_states(self, positions: np.ndarray, stamp_ns: int) -> None:
        """The joints as measured at `stamp_ns` (the message's own stamp: a late message is old).

        Refused, and the last good measurement kept, when a value is not finite or lies further
        than MEASURED_MARGIN outside its joint's limits: no arm is there, and planning from it
        would drive the joint to its limit.
        """
        q = np.asarray(positions, dtype=np.float64).reshape(-1)
        lim = self.robot.limits
        if q.shape != lim.lower.shape:
            self.report.warn('joint_states', f'ignoring joint states with {q.size} positions for '
                                             f'{lim.lower.size} joints')
            return
        bad = ~np.isfinite(q) | (q < lim.lower - MEASURED_MARGIN) | (q > lim.upper + MEASURED_MARGIN)
        if bad.any():
            i = int(np.argmax(bad))
            self.report.warn('joint_states', f'ignoring joint states with {self.robot.joint_names[i]} '
                                             f'at {q[i]} rad, outside [{lim.lower[i]}, {lim.upper[i]}]: '
                                             f'keeping the last good ones (is the driver publishing '
                                             f'garbage?)')
            return
        self.report.clear('joint_states')
        self.measured = (stamp_ns, q)

    def sent(self, hop: Hop, now_ns: int) -> None:
        """`hop` was published at `now_ns`: the controller now executes it."""
        times = hop.first + FRAME_PERIOD * np.arange(len(hop.positions))
        self.playback.replace(now_ns / 1e9, hop.stamp_ns / 1e9, times, hop.positions)
        self.committed = (hop.committed, hop.final_end_ns)
        self.next_ns = hop.final_end_ns + FRAME_NS

    def ends_at_rest(self) -> bool:
        """Whether the running trajectory ends at the rest pose."""
        return not np.any(np.abs(self.playback.positions[-1] - self.robot.rest) > REST_TOLERANCE)

    def earliest(self, now_ns: int, lead_time: float, resync_threshold: float) -> int:
        """The first time new motion planned at `now_ns` may start, after a resync check.

        When the measured joints show that the arm is not where the controller should have put it
        (it rejected trajectories, or was inactive), the plan goes on from the measured position,
        and its first point leaves the controller time to join it from either state.
        """
        lead = max(round(lead_time * 1e9), FRAME_NS + 1_000_000)
        if self.measured is not None and resync_threshold > 0:
            stamp, measured = self.measured
            age = (now_ns - stamp) / 1e9
            if 0 <= age < MEASURED_FRESH_S:
                v = self.robot.limits.velocity
                commanded = self.playback.sample(now_ns / 1e9)
                gap = np.abs(self.playback.sample(stamp / 1e9) - measured)
                if np.any(gap > v * (lead_time + age) + resync_threshold):
                    self.report.warn('desync', f'the arm is {gap.max():.2f} rad from where the last '
                                               f'trajectories should have put it (did the controller '
                                               f'reject them?): going on from its measured position')
                    # time to join from either, for a message landing as late as its lead allows
                    # (while the controller may go on along its old path meanwhile)
                    join = float(np.max(np.abs(commanded - measured) / v)) + \
                        2 * (lead / 1e9 - FRAME_PERIOD)
                    self.no_points_before_ns = now_ns + round(join * 1e9)
                    # what the next trajectory commands: from where the controller was sent to the
                    # measured position by then (the arm may be there already)
                    self.playback.replace(now_ns / 1e9, now_ns / 1e9, np.array([join]), measured[None])
                    self.committed = None
                    self.measured = None
                    self.resyncs += 1
                else:
                    self.report.clear('desync')
        return max(now_ns, self.no_points_before_ns) + lead

    def on_grid(self, t_ns: int, now_ns: int, nearest: bool = False) -> int:
        """`t_ns`, moved onto the running trajectory's 50 ms grid while the controller executes one.

        The first grid time from `t_ns` on (`nearest`: the nearest): the new points then coincide
        with the running trajectory's.
        """
        if not self.running(now_ns):
            return int(t_ns)
        return grid_from(self.next_ns, t_ns - FRAME_NS // 2 if nearest else t_ns)

    def running(self, now_ns: int) -> bool:
        """Whether the controller still executes a trajectory at `now_ns`."""
        return self.next_ns is not None and self.playback.end_time > now_ns / 1e9

    def anchored(self, now_ns: int, start_ns: int, poses: np.ndarray, activity: np.ndarray,
                 kind: str, frames: list = (), final: int | None = None, lateness: float = 0.0,
                 skipped: int = 0, replan=None) -> Hop | None:
        """The trajectory whose new motion starts at `start_ns`, led in by the controller's path.

        `poses` and their `activity` (rest blended with the pose): the first `final` of them
        final, the rest predicted. `frames`: (audio ns, play ns, pose) of the final frames, for
        the skeleton topic. A hop on its way to rest (`kind` not stream) ends on it.
        """
        final = len(poses) if final is None else final
        after = max(now_ns, self.no_points_before_ns)
        lead_in = max(0, (start_ns - after - 1) // FRAME_NS)
        times = start_ns - FRAME_NS * np.arange(lead_in, 0, -1)
        path = self.playback.sample(times / 1e9).reshape(len(times), len(self.robot.rest))
        limiter = self._limiter_at(start_ns - FRAME_NS)
        goals = self.retargeter.goals(poses, activity)
        before = limiter.nonfinite_targets
        points = limiter.follow(goals[:final])
        committed = copy.deepcopy(limiter)
        points = np.vstack([points, limiter.follow(goals[final:])])
        if limiter.nonfinite_targets > before:
            self.report.warn('nonfinite', 'the retargeted pose has NaN or Inf angles (a degenerate '
                                          'skeleton): those joints hold their last target')
        if kind != 'stream':
            points, final, committed = self._settle(points, final, committed, activity)
        stop = limiter.brake() if len(points) == len(poses) else np.zeros((0, points.shape[1]))
        first_ns = int(times[0]) if len(times) else start_ns
        last = max(final, 1) - 1
        return Hop(np.vstack([path, points, stop]), (first_ns - now_ns) / 1e9, now_ns,
                   poses[min(last, len(poses) - 1)], list(frames), new_at=lead_in, kind=kind,
                   lateness_s=lateness, skipped=skipped, final_end_ns=start_ns + (final - 1) * FRAME_NS,
                   committed=committed, replan=replan)

    def hold(self, now_ns: int, pose: np.ndarray | None) -> Hop:
        """Hold where the arm was measured, reached in time from where the controller may be."""
        at = max(self.no_points_before_ns, now_ns + FRAME_NS)
        position = self.playback.positions[-1]
        return Hop(position[None].copy(), (at - now_ns) / 1e9, now_ns, pose, [], 0, 'hold',
                   final_end_ns=at, committed=RateLimiter(self.robot.limits, FRAME_PERIOD, position))

    def _settle(self, points: np.ndarray, final: int, committed: RateLimiter, activity: np.ndarray):
        """On the way to rest: once within REST_TOLERANCE of it with the activity 0, on it.

        (The limiter approaches a target without reaching it; such a step is far below every
        limit.) The points up to there, how many of them are final, and the limiter after those.
        """
        rest = self.robot.rest
        done = np.all(np.abs(points - rest) <= REST_TOLERANCE, axis=1) & (activity[:len(points)] == 0)
        if not done.any():
            return points, final, committed
        at = int(np.argmax(done))
        if at < final:
            final, committed = at + 1, RateLimiter(self.robot.limits, FRAME_PERIOD, rest)
        return np.vstack([points[:at], rest[None]]), final, committed

    def _limiter_at(self, t_ns: int) -> RateLimiter:
        """A limiter in the controller's state at `t_ns` (its position and velocity there).

        The last sent hop's own limiter when the plan goes on from its last final point (the same
        state, and its memory of the target's motion).
        """
        position = self.playback.sample(t_ns / 1e9)
        if self.committed is not None:
            limiter, at_ns = self.committed
            if at_ns == t_ns and np.allclose(limiter.position, position, rtol=0, atol=1e-9):
                return copy.deepcopy(limiter)
        v = self.robot.limits.velocity
        velocity = np.clip(self.playback.velocity(t_ns / 1e9 - 1e-6), -v, v)
        return RateLimiter(self.robot.limits, FRAME_PERIOD, position, velocity)
