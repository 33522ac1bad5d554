"""What joint_trajectory_controller commands over time, given the trajectories it accepted.

The released controllers (ros2_controllers jazzy and kilted, joint_trajectory_controller's
trajectory.cpp and joint_trajectory_controller.cpp) replace the running trajectory as soon as a
new one arrives. The state at arrival (the measured one, or the last commanded one with
`interpolate_from_desired_state`) becomes the point before the message; the controller
interpolates linearly from it, starting at arrival, to the first point at header.stamp +
time_from_start (a zero stamp means the arrival time), then linearly between points
(positions-only messages), and holds the last point. A first point whose time has already passed
is joined at once: the controller samples the segment that holds the current time.

master adds `allow_trajectory_replacement` (default true): a new message whose stamp lies in the
future does not cut the running one; the old one keeps playing until the new one's start and
the controller bridges from there. `semantics='master'` models that (sim_arm_node's parameter).

ROS-free: times in seconds on the controller's clock, positions (points, joints) in rad. Used by
sim_arm_node (the simulated controller), the NAOqi bridge (which plays trajectories to
naoqi_driver2), gesture_node (to know where the controller will be when its next message lands)
and the tests.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

SEMANTICS = ('jazzy', 'kilted', 'master')
# rad: what a joint moves in float64's resolution of a ROS time in seconds (2.4e-7 s in 2026) at
# a few rad/s. A message landing on the path it continues comes out this close to it, not equal.
JUMP_RAD = 1e-5


class Join(NamedTuple):
    """The segment from the state the controller was in to a new trajectory's first point."""

    start_time: float
    start: np.ndarray
    end_time: float      # == start_time when the first point was already due: a jump
    end: np.ndarray

    def speed(self) -> np.ndarray:
        """|velocity| per joint along the join (inf for a jump of more than JUMP_RAD)."""
        distance = np.abs(self.end - self.start)
        span = self.end_time - self.start_time
        if span > 0:
            return distance / span
        return np.where(distance > JUMP_RAD, np.inf, 0.0)


class TrajectoryPlayback:
    def __init__(self, position: np.ndarray, semantics: str = 'jazzy') -> None:
        if semantics not in SEMANTICS:
            raise ValueError(f'semantics must be one of {SEMANTICS}, got {semantics!r}')
        self.semantics = semantics
        self.times = np.zeros(1)                              # knot times (K,)
        self.positions = np.asarray(position, dtype=np.float64)[None].copy()   # (K, n)

    @property
    def end_time(self) -> float:
        return float(self.times[-1])

    def sample(self, t: float | np.ndarray) -> np.ndarray:
        """Commanded positions at time(s) `t`: (n,) for a scalar, (k, n) for an array."""
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if len(self.times) == 1:
            out = np.tile(self.positions[0], (len(ts), 1))
        else:
            out = np.column_stack([np.interp(ts, self.times, self.positions[:, j])
                                   for j in range(self.positions.shape[1])])
        return out[0] if np.ndim(t) == 0 else out

    def velocity(self, t: float) -> np.ndarray:
        """Commanded velocity at `t` (the slope of the segment that holds it; 0 outside)."""
        if len(self.times) == 1 or not self.times[0] <= t < self.times[-1]:
            return np.zeros(self.positions.shape[1])
        i = int(np.searchsorted(self.times, t, side='right')) - 1
        span = self.times[i + 1] - self.times[i]
        return (self.positions[i + 1] - self.positions[i]) / span if span > 0 else \
            np.zeros(self.positions.shape[1])

    def replace(self, now: float, start: float, times_from_start: np.ndarray,
                positions: np.ndarray, state: np.ndarray | None = None) -> Join:
        """Take a new trajectory arriving at `now` whose points lie at start + times_from_start.

        `state` is the joint state the controller joins from (the measured one); None = the
        commanded one (interpolate_from_desired_state). Returns the join, which sim_arm_node checks
        against the limits.
        """
        times = start + np.asarray(times_from_start, dtype=np.float64)
        positions = np.asarray(positions, dtype=np.float64)
        if self.semantics == 'master' and start > now:
            # the old trajectory plays on until the new one starts, then bridges from there
            join_time = start
            keep = (self.times > now) & (self.times < start)
            before_t = np.concatenate([[now], self.times[keep], [start]])
            before_q = np.vstack([self.sample(now) if state is None else state,
                                  self.positions[keep], self.sample(start)])
        else:
            join_time = now
            before_t = np.array([now])
            before_q = (self.sample(now) if state is None else np.asarray(state, dtype=np.float64))[None]
        if times[0] <= join_time:
            # the first point's time has passed: the controller is on the segment holding now
            later = times > join_time
            if not later.any():
                self.times, self.positions = times[-1:], positions[-1:]
                return Join(join_time, before_q[-1], join_time, positions[-1])
            i = int(np.argmax(later))
            entry = positions[0] if i == 0 else positions[i - 1] + (join_time - times[i - 1]) / (
                times[i] - times[i - 1]) * (positions[i] - positions[i - 1])
            self.times = np.concatenate([[join_time], times[i:]])
            self.positions = np.vstack([entry, positions[i:]])
            return Join(join_time, before_q[-1], join_time, entry)
        self.times = np.concatenate([before_t, times])
        self.positions = np.vstack([before_q, positions])
        return Join(float(before_t[-1]), before_q[-1], float(times[0]), positions[0])
