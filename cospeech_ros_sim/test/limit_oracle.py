"""The ROS tests' own count of limit violations, from what reached the controller's topic.

It rebuilds the command a joint_trajectory_controller (Jazzy/Kilted, positions only,
interpolate_from_desired_state as config/controllers.yaml sets) follows from the trajectories
the test node received and when the middleware delivered them, samples it at the controller's
rate, and checks the samples: position, velocity and acceleration limits, expired messages, and
how far the measured /joint_states were from the command. sim_arm_node counts violations with
the package's own playback and rejection code, which gesture_node plans with; this file imports
nothing of the package but the robot's limits, so a planning mistake that both share shows here.
The rules it follows are those of ../shared/docs/conventions.md and docs/ros.md:

* a message replaces the running one when it arrives; header.stamp 0 means "on arrival";
* a message whose last point is already past is refused (the old command goes on);
* before its first point the controller moves linearly from its commanded state at arrival to
  that point; from a point already due it follows the message's own segments from where the
  arrival falls on them (any distance to the old command is a jump);
* linear between points, holding the last one.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np

CONTROL_DT = 0.01       # s: config/controllers.yaml's update_rate 100 Hz
KNOT_SPACING = 0.05     # s: a velocity change at a point counts as happening over the points' spacing
SLACK = 1.02            # 2 % over a limit: float noise of times in seconds since 1970


def seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass
class Oracle:
    joint_names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    pieces: list = field(default_factory=list)      # (arrival, knot times, knot positions)
    arrivals: list[float] = field(default_factory=list)
    refused: int = 0
    found: list[str] = field(default_factory=list)  # one line per violation

    def command_at(self, t: float, initial: np.ndarray) -> np.ndarray:
        i = bisect.bisect_right(self.arrivals, t) - 1
        if i < 0:
            return initial
        _, times, points = self.pieces[i]
        return np.array([np.interp(t, times, points[:, j]) for j in range(points.shape[1])])

    def receive(self, arrival: float, msg, initial: np.ndarray) -> None:
        order = [msg.joint_names.index(name) for name in self.joint_names]
        points = np.array([p.positions for p in msg.points], dtype=np.float64)[:, order]
        start = seconds(msg.header.stamp) or arrival
        times = start + np.array([seconds(p.time_from_start) for p in msg.points])
        if times[-1] < arrival:
            self.refused += 1
            self.found.append(f'{arrival:.3f}: refused, its last point ended '
                              f'{arrival - times[-1]:.3f} s before')
            return
        outside = (points < self.lower - 1e-9) | (points > self.upper + 1e-9)
        if outside.any():
            self.found.append(f'{arrival:.3f}: a point outside the position limits, joints '
                              f'{sorted({self.joint_names[j] for j in np.nonzero(outside)[1]})}')
        here = self.command_at(arrival, initial)
        if times[0] > arrival:
            times, points = np.concatenate([[arrival], times]), np.vstack([here, points])
        else:
            due = np.array([np.interp(arrival, times, points[:, j]) for j in range(points.shape[1])])
            if np.abs(due - here).max() > 1e-5:
                self.found.append(f'{arrival:.3f}: a jump of {np.abs(due - here).max():.4f} rad '
                                  f'(its points already due are elsewhere than the command)')
        speeds = np.abs(np.diff(points, axis=0)) / np.diff(times)[:, None]
        over = speeds > self.velocity * SLACK
        if over.any():
            k, j = np.unravel_index(np.argmax(speeds / self.velocity), speeds.shape)
            self.found.append(f'{arrival:.3f}: {"the join" if k == 0 else f"segment {k}"} at '
                              f'{speeds[k, j]:.2f} rad/s on {self.joint_names[j]} '
                              f'(limit {self.velocity[j]:.2f})')
        self.pieces.append((arrival, times, points))
        self.arrivals.append(arrival)

    def check_accelerations(self, initial: np.ndarray) -> None:
        """On the command sampled at the controller's rate: the velocity change over any
        window shorter than the points' spacing, taken as happening over that spacing."""
        begin = self.pieces[0][0] - KNOT_SPACING
        end = max(p[1][-1] for p in self.pieces) + KNOT_SPACING
        grid = np.arange(begin, end, CONTROL_DT)
        samples = np.array([self.command_at(t, initial) for t in grid])
        velocity = np.diff(samples, axis=0) / CONTROL_DT
        window = round(KNOT_SPACING / CONTROL_DT) - 1
        change = np.abs(velocity[window:] - velocity[:-window]) / KNOT_SPACING
        # (a 0.03-rad/s^2 slack on top: the sampled velocity of a join that falls between two
        # samples mixes two segments)
        over = change > self.acceleration * SLACK + 0.03
        for j in np.unique(np.nonzero(over)[1]):
            k = int(np.argmax(change[:, j]))
            self.found.append(f'{grid[k]:.3f}: {change[k, j]:.1f} rad/s^2 on {self.joint_names[j]} '
                              f'(limit {self.acceleration[j]:.1f}, {int(over[:, j].sum())} samples over)')

    def tracking_error(self, joint_states, initial: np.ndarray) -> float:
        """Worst |command - measured| over the measured states from the first message on."""
        worst = 0.0
        for stamp, state in joint_states:
            if self.pieces and stamp >= self.pieces[0][0]:
                order = [state.name.index(name) for name in self.joint_names]
                measured = np.array(state.position)[order]
                worst = max(worst, float(np.abs(self.command_at(stamp, initial) - measured).max()))
        return worst


def audit(robot, trajectories, joint_states) -> tuple[Oracle, float]:
    """`trajectories`: (delivery time s, JointTrajectory) in delivery order; `joint_states`:
    (header stamp s, JointState). The command before the first message is the arm's measured
    position then (the tests start each run with the arm holding still)."""
    limits = robot.limits
    oracle = Oracle(robot.joint_names, limits.lower, limits.upper, limits.velocity, limits.acceleration)
    assert joint_states and trajectories, 'no joint states or no trajectories to audit'
    first = trajectories[0][0]
    before = [s for t, s in joint_states if t <= first] or [joint_states[0][1]]
    initial = np.array(before[-1].position)[[before[-1].name.index(n) for n in robot.joint_names]]
    for arrival, msg in trajectories:
        oracle.receive(arrival, msg, initial)
    if oracle.pieces:
        oracle.check_accelerations(initial)
    return oracle, oracle.tracking_error(joint_states, initial)
