"""An independent audit of what a joint_trajectory_controller is commanded, message by message.

Given the trajectories a controller received and when each arrived, it rebuilds the commanded
path by the released controller's rules (a new message replaces the running one on arrival; the
controller moves linearly from its state at arrival to the first point at header.stamp +
time_from_start, zero stamp = arrival, then linearly between points; a first point already due
puts it on the segment holding the arrival time; a message whose last point is already past is
refused) and checks every segment, every join and every knot against the limits.

It shares no code with retarget/playback.py, retarget/limits.py or the session's planning on
purpose: the benchmarks and the tools count violations with it, so a mistake in the planning
code cannot hide itself. Plain NumPy, seconds and radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# rad: a step in the commanded position larger than this is a jump (infinite speed); below it,
# float64's resolution of a ROS time in seconds (2.4e-7 s in 2026) times a few rad/s
JUMP_RAD = 1e-5
POSITION_RAD = 1e-9      # float noise allowed beyond a position limit
SAME_TIME_S = 1e-6       # knots closer than this are one (float times: 0.7 + 0.05 + 0.05 != 0.8)


@dataclass
class Violation:
    arrival_s: float
    kind: str            # position, velocity, join, jump, acceleration
    joint: int
    value: float         # the offending value (rad, rad/s or rad/s^2)
    limit: float


@dataclass
class LimitAudit:
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    initial: np.ndarray               # where the controller holds before the first message
    tolerance: float = 0.02           # relative: float noise and timestamp rounding
    step_s: float = 0.05              # a velocity change at a knot happens within at most this
    knots_t: np.ndarray = field(init=False)
    knots_q: np.ndarray = field(init=False)
    violations: list[Violation] = field(default_factory=list)
    received: int = 0
    refused: int = 0

    def __post_init__(self) -> None:
        for name in ('lower', 'upper', 'velocity', 'acceleration', 'initial'):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.float64))
        self.knots_t = np.array([-np.inf])
        self.knots_q = self.initial[None].copy()

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """Commanded position, velocity, and the length of the segment holding `t` (inf: holding)."""
        ts, qs = self.knots_t, self.knots_q
        if t >= ts[-1]:
            return qs[-1].copy(), np.zeros(len(qs[-1])), np.inf
        i = int(np.searchsorted(ts, t, side='right')) - 1
        if not np.isfinite(ts[i]):      # holding the initial position until the first knot
            return qs[i].copy(), np.zeros(len(qs[i])), np.inf
        span = ts[i + 1] - ts[i]
        v = (qs[i + 1] - qs[i]) / span
        return qs[i] + v * (t - ts[i]), v, span

    def receive(self, arrival_s: float, stamp_s: float, times_from_start, positions) -> list[Violation]:
        """One message (header.stamp 0 = on arrival); the violations it causes."""
        times = np.asarray(times_from_start, dtype=np.float64)
        points = np.asarray(positions, dtype=np.float64).reshape(len(times), -1)
        start = stamp_s if stamp_s else arrival_s
        absolute = start + times
        self.received += 1
        if absolute[-1] < arrival_s:
            self.refused += 1           # the controller rejects it: the old path goes on
            return []
        found: list[Violation] = []
        here = self.state(arrival_s)[0]
        self._check(found, arrival_s, 'position', np.maximum(points - self.upper, self.lower - points),
                    np.zeros_like(self.lower), POSITION_RAD)
        if absolute[0] > arrival_s + SAME_TIME_S:
            knots_t = np.concatenate([[arrival_s], absolute])
            knots_q = np.vstack([here, points])
        else:
            later = np.nonzero(absolute > arrival_s + SAME_TIME_S)[0]
            i = int(later[0]) if len(later) else len(absolute)
            if i == len(absolute):
                entry = points[-1]
                knots_t, knots_q = np.array([arrival_s]), entry[None]
            else:
                w = (arrival_s - absolute[i - 1]) / (absolute[i] - absolute[i - 1])
                entry = points[i - 1] + w * (points[i] - points[i - 1])
                knots_t = np.concatenate([[arrival_s], absolute[i:]])
                knots_q = np.vstack([entry, points[i:]])
            self._check(found, arrival_s, 'jump', np.abs(entry - here)[None], np.zeros_like(here), JUMP_RAD)
        spans = np.diff(knots_t)
        speeds = np.diff(knots_q, axis=0) / spans[:, None]
        if len(speeds):
            self._check(found, arrival_s, 'join', np.abs(speeds[:1]), self.velocity * (1 + self.tolerance))
            self._check(found, arrival_s, 'velocity', np.abs(speeds[1:]),
                        self.velocity * (1 + self.tolerance))
        keep = self.knots_t < arrival_s - SAME_TIME_S
        self.knots_t = np.concatenate([self.knots_t[keep], knots_t])
        self.knots_q = np.vstack([self.knots_q[keep], knots_q])
        self._check(found, arrival_s, 'acceleration', self._accelerations(int(keep.sum()) - 1),
                    self.acceleration * (1 + self.tolerance))
        self.violations += found
        return found

    def _accelerations(self, since: int) -> np.ndarray:
        """|change of velocity| / time at the knots of the path from knot `since` on.

        Knots on the line through their neighbours (an arrival on a segment the message goes on
        along) are left out first, looking back far enough for the segment they belong to, so
        that a message landing just before one of its points does not make a short segment of
        it. Holding still after the last knot. A change at a knot counts as happening over the
        mean of the two segments' lengths, at most `step_s` (the points' spacing): a velocity
        kept for a long segment and then dropped at once is a sudden stop.
        """
        back = max(since - 3, 0)
        t, q = self.knots_t[back:].copy(), self.knots_q[back:]
        if len(t) > 1 and not np.isfinite(t[0]):
            t[0] = t[1] - 1.0                   # holding since forever: a long, still segment
        if len(t) < 2:
            return np.zeros((0, q.shape[1]))
        keep = [0]
        for k in range(1, len(t) - 1):          # a knot on the line through its neighbours goes
            i, j = keep[-1], k + 1
            on_line = q[i] + (t[k] - t[i]) / (t[j] - t[i]) * (q[j] - q[i])
            if np.any(np.abs(q[k] - on_line) > JUMP_RAD):
                keep.append(k)
        keep.append(len(t) - 1)
        knots = t[keep]
        velocities = np.vstack([np.diff(q[keep], axis=0) / np.diff(knots)[:, None],
                                np.zeros((1, q.shape[1]))])
        durations = np.concatenate([np.diff(knots), [np.inf]])
        around = np.minimum((durations[:-1] + durations[1:]) / 2, self.step_s)
        accelerations = np.abs(np.diff(velocities, axis=0)) / around[:, None]
        return accelerations[knots[1:] >= self.knots_t[since]]

    def _check(self, found: list, arrival: float, kind: str, values: np.ndarray, limit: np.ndarray,
               slack: float = 1e-9) -> None:
        over = values > limit + slack
        for joint in np.unique(np.nonzero(over)[1]):
            column = values[:, joint]
            found.append(Violation(arrival, kind, int(joint), float(column.max()), float(limit[joint])))

    def summary(self) -> dict:
        kinds: dict[str, int] = {}
        for v in self.violations:
            kinds[v.kind] = kinds.get(v.kind, 0) + 1
        return {'trajectories': self.received, 'refused': self.refused,
                'violations': len(self.violations), 'by_kind': kinds}
