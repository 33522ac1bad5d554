"""Watch a running pipeline from the outside: what the controller was asked, and how it went.

`PipelineWatch` subscribes to the controller's trajectory topic and to /diagnostics. Every
trajectory, with the time it reached this process, goes through retarget/audit.py (the
controller's rules rebuilt independently of the planning code), so limit violations and
trajectories the controller would refuse as expired are counted from the outside; the nodes'
own counts (the simulated controller's accepted, rejected and violations; gesture_node's late,
skipped, replanned and unsent hops) come from their diagnostics. `verdict` turns it into one
line: OK, or DEGRADED with why. cospeech-say, cospeech-demo and bench/bench_under_load.py use it.
"""

from __future__ import annotations

import threading

import numpy as np

from cospeech_ros.retarget.audit import LimitAudit
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.ros.stamps import received_ns, to_ns, to_seconds

GESTURE_COUNTS = ('late_hops', 'skipped_frames', 'replanned', 'not_sent')
CONTROLLER_COUNTS = ('accepted', 'rejected', 'limit_violations')
OFFSET_P95_MS = 40.0      # the speech path's target for |sound - motion| per word


class PipelineWatch:
    def __init__(self, node, robot: RobotConfig, controller: str | None = None) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from trajectory_msgs.msg import JointTrajectory

        lim = robot.limits
        self.robot = robot
        self.audit = LimitAudit(lim.lower, lim.upper, lim.velocity, lim.acceleration, robot.rest)
        self.index = {name: i for i, name in enumerate(robot.joint_names)}
        self.lock = threading.Lock()
        self.statuses: dict[str, dict[str, str]] = {}
        self.trajectories: list[tuple[int, int]] = []     # (arrival ns, header.stamp ns)
        self.first_violations: list[dict] = []            # what and when, for the first few
        self.node = node
        node.create_subscription(JointTrajectory, f'/{controller or robot.controller}/joint_trajectory',
                                 self._on_trajectory, 1000)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)

    def _on_trajectory(self, msg, info) -> None:
        on_clock_topic = self.node.get_parameter('use_sim_time').value
        arrival = received_ns(None if on_clock_topic else info, self.node.get_clock().now().nanoseconds)
        positions = np.tile(self.robot.rest, (len(msg.points), 1))
        try:
            order = [self.index[name] for name in msg.joint_names]
        except KeyError:
            return              # not this robot's joints: the controller rejects it (counted there)
        positions[:, order] = np.array([p.positions for p in msg.points])
        times = np.array([to_seconds(p.time_from_start) for p in msg.points])
        with self.lock:
            self.trajectories.append((arrival, to_ns(msg.header.stamp)))
            found = self.audit.receive(arrival / 1e9, to_seconds(msg.header.stamp), times, positions)
            if found and len(self.first_violations) < 5:
                stamp = to_ns(msg.header.stamp) or arrival
                first = found[0]
                self.first_violations.append({'kind': first.kind, 'value': round(first.value, 3),
                                              'joint': self.robot.joint_names[first.joint],
                                              'arrived_after_stamp_ms': round((arrival - stamp) / 1e6, 1),
                                              'first_point_ms': round(1e3 * times[0], 1)})

    def _on_diagnostics(self, msg) -> None:
        with self.lock:
            for status in msg.status:
                self.statuses[status.name] = {kv.key: kv.value for kv in status.values}

    def counts(self, name: str, keys) -> dict[str, int]:
        """The latest integer counts `keys` of the node called `name` on /diagnostics."""
        status = self.statuses.get(name, {})
        return {key: int(float(status.get(key, 0))) for key in keys}

    def summary(self) -> dict:
        with self.lock:
            audit = self.audit.summary()
            return {'trajectories_seen': audit['trajectories'],
                    'limit_violations': audit['violations'],
                    'violations_by_kind': audit['by_kind'],
                    'first_violations': list(self.first_violations),
                    'expired_trajectories': audit['refused'],
                    'controller': self.counts('sim_arm_node', CONTROLLER_COUNTS)
                    if 'sim_arm_node' in self.statuses else None,
                    'gesture_node': self.counts('gesture_node', GESTURE_COUNTS)}


def verdict(summary: dict, offsets: dict | None = None) -> tuple[bool, str]:
    """(ok, one line): OK, or DEGRADED and every reason, from a PipelineWatch summary.

    `offsets`: speech.sync.offset_summary of the words, judged against OFFSET_P95_MS.
    """
    reasons = []
    if summary['limit_violations']:
        kinds = ', '.join(f'{n} {k}' for k, n in sorted(summary['violations_by_kind'].items()))
        reasons.append(f'{summary["limit_violations"]} limit violations ({kinds})')
    controller = summary.get('controller') or {}
    refused = summary['expired_trajectories'] + controller.get('rejected', 0)
    if refused:
        reasons.append(f'{refused} trajectories refused by the controller')
    if controller.get('limit_violations'):
        reasons.append(f'the simulated controller counted {controller["limit_violations"]} violations')
    gesture = summary['gesture_node']
    if gesture['skipped_frames']:
        reasons.append(f'{gesture["late_hops"]} hops late, {gesture["skipped_frames"]} frames skipped')
    if gesture['not_sent']:
        reasons.append(f'{gesture["not_sent"]} trajectories planned too late to be sent')
    if offsets and offsets.get('words') and offsets['abs_p95_ms'] > OFFSET_P95_MS:
        reasons.append(f'words {offsets["abs_p95_ms"]} ms from their gestures (p95; target '
                       f'<= {OFFSET_P95_MS:.0f} ms)')
    if reasons:
        return False, 'DEGRADED: ' + '; '.join(reasons) + \
            ' (a busy computer? docs/ros.md "When the computer is too slow")'
    return True, 'OK: every trajectory within the limits and accepted, none late'
