"""Joint limits: position clamping and velocity/acceleration rate limiting, step by step.

The limiter never commands a position outside [lower, upper], a velocity beyond +-velocity or
an acceleration beyond +-acceleration (finite differences at the step dt), whatever the target:
when a target moves faster than allowed it follows as fast as allowed, and it brakes early
enough to stop on a position limit, and on a target, without overshooting. A target that is
not a finite number (NaN from a degenerate pose, an infinity) never moves a joint: the joint
keeps its previous target, and `nonfinite_targets` counts such values for the caller to report.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class JointLimits:
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray       # rad/s, > 0
    acceleration: np.ndarray   # rad/s^2, > 0

    def __post_init__(self) -> None:
        for name in ('lower', 'upper', 'velocity', 'acceleration'):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.float64))
        if np.any(self.lower > self.upper):
            raise ValueError('a joint has lower > upper limit')
        if np.any(self.velocity <= 0) or np.any(self.acceleration <= 0):
            raise ValueError('velocity and acceleration limits must be > 0')


class RateLimiter:
    """Follows targets within the limits; state = the last commanded position and velocity."""

    def __init__(self, limits: JointLimits, dt: float, position: np.ndarray,
                 velocity: np.ndarray | None = None) -> None:
        if not dt > 0:
            raise ValueError(f'dt must be > 0, got {dt}')
        self.limits, self.dt = limits, float(dt)
        self.position = np.clip(np.asarray(position, dtype=np.float64), limits.lower, limits.upper)
        self.velocity = np.zeros_like(self.position) if velocity is None else \
            np.asarray(velocity, dtype=np.float64).copy()
        self._last_target = self.position.copy()
        self.nonfinite_targets = 0

    def reset(self, position: np.ndarray) -> None:
        """Start again from `position` (clamped to the limits), at rest."""
        self.position = np.clip(np.asarray(position, dtype=np.float64), self.limits.lower,
                                self.limits.upper)
        self.velocity = np.zeros_like(self.position)
        self._last_target = self.position.copy()

    def _stop_speed(self, distance: np.ndarray) -> np.ndarray:
        # Largest speed v from which braking at a per step (v, v - a dt, ...) stops within
        # `distance`: v dt + v^2 / (2a) <= distance.
        a, dt = self.limits.acceleration, self.dt
        d = np.maximum(distance, 0.0)
        return np.maximum(0.0, -a * dt + np.sqrt((a * dt) ** 2 + 2 * a * d))

    def step(self, target: np.ndarray) -> np.ndarray:
        lim, dt = self.limits, self.dt
        target = np.asarray(target, dtype=np.float64)
        finite = np.isfinite(target)
        if not finite.all():
            self.nonfinite_targets += int(np.sum(~finite))
            target = np.where(finite, target, self._last_target)
        target = np.clip(target, lim.lower, lim.upper)
        wanted = (target - self.position) / dt
        # Hard bounds: velocity, acceleration, and braking early enough to stop on a position limit.
        lo = np.maximum(-lim.velocity, self.velocity - lim.acceleration * dt)
        hi = np.minimum(lim.velocity, self.velocity + lim.acceleration * dt)
        hi = np.minimum(hi, self._stop_speed(lim.upper - self.position))
        lo = np.maximum(lo, -self._stop_speed(self.position - lim.lower))
        # They conflict only in a state the limiter never enters by itself (a velocity given to
        # the constructor): deceleration wins, the acceleration bound is the physical one.
        hi = np.maximum(hi, self.velocity - lim.acceleration * dt)
        lo = np.minimum(lo, self.velocity + lim.acceleration * dt)
        hi = np.maximum(hi, lo)
        # Soft bounds, inside the hard ones: brake for the target too (relative to the target's
        # own motion), so that a fast approach stops on it instead of overshooting, while a
        # moving target is followed. They must never widen the hard bounds: a target that jumps
        # would otherwise drive the arm into a position limit faster than it can brake.
        gap = target - self.position
        moving = (target - self._last_target) / dt
        self._last_target = target
        hi = np.where(gap >= 0, np.clip(moving + self._stop_speed(gap), lo, hi), hi)
        lo = np.where(gap < 0, np.clip(moving - self._stop_speed(-gap), lo, hi), lo)
        velocity = np.clip(wanted, lo, hi)
        position = np.clip(self.position + velocity * dt, lim.lower, lim.upper)
        self.velocity = (position - self.position) / dt
        self.position = position
        return position.copy()

    def follow(self, targets: np.ndarray) -> np.ndarray:
        """(T, n) targets -> (T, n) commanded positions."""
        return np.array([self.step(t) for t in np.asarray(targets)]).reshape(np.shape(targets))

    def brake(self) -> np.ndarray:
        """(K, n) positions that bring every joint to a stop at the acceleration limit.

        Empty when the joints are still. The limiter keeps every joint able to stop before its
        position limits, so the stop lies within them; the limiter ends at rest there.
        """
        out = []
        while np.any(self.velocity != 0):
            speed = np.maximum(np.abs(self.velocity) - self.limits.acceleration * self.dt, 0.0)
            position = np.clip(self.position + np.sign(self.velocity) * speed * self.dt,
                               self.limits.lower, self.limits.upper)
            self.velocity = (position - self.position) / self.dt
            self.position = position
            self._last_target = position.copy()
            out.append(position.copy())
        return np.array(out).reshape(-1, len(self.position))
