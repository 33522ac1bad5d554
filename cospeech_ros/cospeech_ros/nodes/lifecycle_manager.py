"""lifecycle_manager: brings managed nodes to active, in order, and ends the process if one fails.

The launch files and cospeech-bringup start it beside prosody_node, gesture_node and speech_node
(`managed:=true`, the default). It configures every node of `node_names` in order, then
activates them in order, through each node's lifecycle services (`<node>/get_state`,
`<node>/change_state`), as `ros2 lifecycle set` does; a node that is already there is left
as it is. When a transition fails, or a node's services do not appear within
`transition_timeout`, it logs which node, which transition and why (the node's own reason, from
its /diagnostics status) and exits with status 1; the launch files end the launch on that.
Nav2's lifecycle_manager does the same job in C++ but is not installable without Nav2.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node

from cospeech_ros.nodes import parameters
from cospeech_ros.ros.node_tools import spin_node

TRANSITIONS = {'configure': (Transition.TRANSITION_CONFIGURE, State.PRIMARY_STATE_INACTIVE),
               'activate': (Transition.TRANSITION_ACTIVATE, State.PRIMARY_STATE_ACTIVE)}
# a state from which the transition has nothing left to do
DONE = {'configure': {State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE},
        'activate': {State.PRIMARY_STATE_ACTIVE}}
REASON_WAIT_S = 1.0      # for the failed node's /diagnostics status, which carries its reason


class LifecycleManager(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('lifecycle_manager', **kwargs)
        parameters.declare(self, 'lifecycle_manager')
        self.exit_code = 0
        self.timeout = self.get_parameter('transition_timeout').value
        names = list(self.get_parameter('node_names').value)
        self.steps = [(n, t) for t in TRANSITIONS for n in names]
        self.clients_of = {n: (self.create_client(GetState, f'{n}/get_state'),
                               self.create_client(ChangeState, f'{n}/change_state')) for n in names}
        self.reasons: dict[str, str] = {}        # a node's last /diagnostics message, by status name
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        self.pending = None                      # (future, kind, since)
        self.step_since = time.monotonic()
        self.failed: tuple[str, str, float] | None = None   # (node, what, when)
        self.timer = self.create_timer(0.05, self._advance)
        self.get_logger().info(f'bringing {", ".join(names)} to active')

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.reasons[status.name] = status.message

    def _advance(self) -> None:
        if self.failed is not None:
            self._report()
            return
        if not self.steps:
            self.destroy_timer(self.timer)
            self.get_logger().info('every managed node is active')
            return
        node, transition = self.steps[0]
        get_state, change_state = self.clients_of[node]
        now = time.monotonic()
        if self.pending is None:
            if not change_state.service_is_ready() or not get_state.service_is_ready():
                if now - self.step_since > self.timeout:
                    self._fail(node, f'no lifecycle services after {self.timeout:.0f} s (is it '
                                     'running, and a lifecycle node?)')
                return
            self.pending = (get_state.call_async(GetState.Request()), 'state', now)
            return
        future, kind, since = self.pending
        if not future.done():
            if now - since > self.timeout:
                self._fail(node, f'{transition} did not answer within {self.timeout:.0f} s')
            return
        self.pending = None
        if kind == 'state':
            if future.result().current_state.id in DONE[transition]:
                self._next()
                return
            request = ChangeState.Request(transition=Transition(id=TRANSITIONS[transition][0]))
            self.pending = (change_state.call_async(request), 'change', now)
        elif future.result().success:
            self._next()
        else:
            self._fail(node, f'{transition} failed')

    def _next(self) -> None:
        self.steps.pop(0)
        self.step_since = time.monotonic()

    def _fail(self, node: str, what: str) -> None:
        self.failed = (node, what, time.monotonic())

    def _report(self) -> None:
        node, what, since = self.failed
        reason = self.reasons.get(self.resolve_topic_name(node).lstrip('/'), '')
        if not reason.startswith(what.split()[0]) and time.monotonic() - since < REASON_WAIT_S:
            return
        detail = reason if reason.startswith(what.split()[0]) else what
        self.get_logger().error(f'{node}: {detail}; stopping')
        self.destroy_timer(self.timer)
        self.exit_code = 1


def main(args=None) -> None:
    spin_node(LifecycleManager, args, 'lifecycle_manager')


if __name__ == '__main__':
    main()
