"""Hops of generated poses -> the joint positions of one trajectory, within the robot's limits.

A hop's final frames advance the plan (the rate limiter's state); the frames the generator has
only predicted so far follow them in the same trajectory without advancing it, so that the arm
keeps moving if the next hop comes late (the next trajectory replaces them). When the measured
joints show that the arm is not where the plan says (the controller rejected trajectories), the
hop is planned again from the measured position, so the controller is never asked to rush.
"""

from __future__ import annotations

import copy

import numpy as np

from cospeech_ros.retarget.robot import Retargeter, RobotConfig
from cospeech_ros.timebase import FRAME_PERIOD


class TrajectoryPlanner:
    def __init__(self, robot: RobotConfig, dt: float, resync_threshold: float = 0.1) -> None:
        self.robot = robot
        self.retargeter = Retargeter(robot, dt)
        self.resync_threshold = resync_threshold

    @property
    def position(self) -> np.ndarray:
        """The last committed joint positions."""
        return self.retargeter.limiter.position

    def plan(self, poses: np.ndarray, activity, predicted: np.ndarray | None = None,
             measured: np.ndarray | None = None,
             first: float = FRAME_PERIOD) -> tuple[np.ndarray, float | None]:
        """(positions (len(poses) + len(predicted), joints), resync gap in rad or None).

        `first` is the time_from_start of the first point; `measured` the joints now, if known.
        """
        before = copy.deepcopy(self.retargeter.limiter)
        positions = self.retargeter.retarget(poses, activity)
        gap = None
        if measured is not None and self.resync_threshold > 0:
            distance = np.abs(positions[0] - measured)
            if np.any(distance > self.robot.limits.velocity * first + self.resync_threshold):
                gap = float(distance.max())
                self.retargeter.limiter = before
                self.retargeter.limiter.reset(measured)
                positions = self.retargeter.retarget(poses, activity)
        if predicted is not None and len(predicted):
            committed = copy.deepcopy(self.retargeter.limiter)
            last = np.broadcast_to(np.asarray(activity, dtype=np.float64), (len(poses),))[-1]
            ahead = self.retargeter.retarget(predicted, last)
            self.retargeter.limiter = committed
            positions = np.vstack([positions, ahead])
        return positions, gap
