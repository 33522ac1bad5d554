"""Managed (lifecycle) nodes as this package's nodes are, and what each transition does.

configure loads and checks what is heavy and can fail (a model, a voice, a parameter) and creates
the publishers; activate starts the subscriptions, services and timers; deactivate leaves the
hardware safe (the arm gliding to rest, the speech stopped) and stops them; cleanup releases
what configure made. A transition that cannot be made fails with its reason: logged once, on
/diagnostics as ERROR, and kept in `failure` for a lifecycle manager to report.

Without a manager (`autostart: true`: cospeech-bringup, `managed:=false` launches, `ros2 run`
with `-p autostart:=true`) the node configures and activates itself once it is built, and a
failure ends the process with status 1, as an unmanaged node's error would.
"""

from __future__ import annotations

import traceback

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.action import ActionClient, ActionServer
from rclpy.client import Client
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import LifecycleNode, LifecyclePublisher, LifecycleState, TransitionCallbackReturn
from rclpy.service import Service
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from cospeech_ros.nodes import parameters
from cospeech_ros.ros.diagnostics import PERIOD_S, diagnostic_array, status_name
from cospeech_ros.ros.node_tools import OncePerCause

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class TransitionError(RuntimeError):
    """A transition that could not be made (`reason`: what to do about it)."""


class ManagedNode(LifecycleNode):
    """A lifecycle node whose subclass says what configure, activate, deactivate and cleanup do.

    Its parameters are those of nodes/parameters.py under its name, declared here. Subclasses
    implement `configure()`, `activate()`, `deactivate()`, `cleanup()` (raise ValueError with the
    reason to fail one) and `status()` for /diagnostics. What `configure()` creates goes through
    `made()` and is destroyed on cleanup (or when configure fails half-way); what `activate()`
    creates goes through `live()` and is destroyed on deactivate.
    """

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        parameters.declare(self, name)
        self.parameters_of = name
        self.once = OncePerCause(self.get_logger())
        self.state = 'unconfigured'
        self.failure = ''
        self._made: list = []
        self._live: list = []
        # a plain publisher: the node reports in every state, a failed transition too
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(PERIOD_S, self.publish_diagnostics)

    # -- what subclasses implement -------------------------------------------------------------
    def configure(self) -> None: ...

    def activate(self) -> None: ...

    def deactivate(self) -> None: ...

    def cleanup(self) -> None: ...

    def status(self) -> tuple[str, frozenset, dict]:
        """(hardware id, causes that are ERRORs, values) for /diagnostics while configured."""
        return '', frozenset(), {}

    # -- the transitions -------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('configure', self._checked_configure, 'inactive',
                                lambda: super(ManagedNode, self).on_configure(state), self._undo_configure)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        # lifecycle publishers first: what activate starts may publish at once
        super().on_activate(state)
        return self._transition('activate', self.activate, 'active', lambda: SUCCESS,
                                lambda: (self._drop_live(), super(ManagedNode, self).on_deactivate(state)))

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        # The last messages (the arm's way to rest) leave before the publishers close. The node
        # stops even when its own step failed (the failure stays on /diagnostics): a node that
        # cannot be silenced would be worse.
        self._transition('deactivate', self.deactivate, 'inactive', lambda: SUCCESS)
        self._drop_live()
        super().on_deactivate(state)
        self.state = 'inactive'
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('cleanup', self._cleanup, 'unconfigured',
                                lambda: super(ManagedNode, self).on_cleanup(state))

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.state == 'active':
            self.on_deactivate(state)
        if self.state == 'inactive':
            self.on_cleanup(state)
        self.state = 'finalized'
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._drop_live()
        self.state = 'unconfigured'
        return SUCCESS

    def _transition(self, name: str, step, reached: str, base, undo=None) -> TransitionCallbackReturn:
        try:
            step()
        except Exception as err:  # rclpy would swallow it without a word
            if undo is not None:
                undo()
            expected = isinstance(err, (ValueError, ParameterException, TransitionError))
            self.failure = f'{name} failed: {err}' if expected else f'{name} failed: {err!r}'
            self.get_logger().error(self.failure if expected else
                                    f'{self.failure}\n{traceback.format_exc()}')
            self.publish_diagnostics()
            return FAILURE
        self.failure = ''
        self.state = reached
        result = base()
        self.publish_diagnostics()
        return result

    def _checked_configure(self) -> None:
        parameters.check_choices(self, self.parameters_of)
        self.configure()

    def _cleanup(self) -> None:
        self.cleanup()
        self._destroy(self._made)

    def _undo_configure(self) -> None:
        try:
            self._cleanup()
        except Exception:  # configure stopped half-way: its reason is the one to report
            self.get_logger().debug(f'cleanup after a failed configure: {traceback.format_exc()}')

    # -- what configure and activate create ------------------------------------------------------
    def made(self, entity):
        """Keep a publisher, subscription or client that configure made, for cleanup to destroy."""
        self._made.append(entity)
        return entity

    def live(self, entity):
        """Keep a subscription, timer, service or action server for deactivate to destroy."""
        self._live.append(entity)
        return entity

    def _drop_live(self) -> None:
        self._destroy(self._live)

    def _destroy(self, entities: list) -> None:
        """Destroy `entities`, the newest first, and forget them."""
        destroy = {LifecyclePublisher: self.destroy_lifecycle_publisher,
                   Subscription: self.destroy_subscription, Timer: self.destroy_timer,
                   Service: self.destroy_service, Client: self.destroy_client,
                   ActionServer: lambda server: server.destroy(),
                   ActionClient: lambda client: client.destroy()}
        for entity in reversed(entities):
            next(f for kind, f in destroy.items() if isinstance(entity, kind))(entity)
        entities.clear()

    # -- without a manager -----------------------------------------------------------------------
    @property
    def autostart(self) -> bool:
        return bool(self.get_parameter('autostart').value)

    def start(self) -> None:
        """Configure and activate now; TransitionError with the reason when one fails."""
        for trigger in (self.trigger_configure, self.trigger_activate):
            if trigger() != SUCCESS:
                raise TransitionError(self.failure or f'{trigger.__name__} did not succeed')

    def shutdown(self) -> None:
        """The process is ending: leave the hardware safe (deactivate) if the node is active."""
        if self.state == 'active':
            self.trigger_deactivate()

    # -- /diagnostics ------------------------------------------------------------------------------
    def publish_diagnostics(self) -> None:
        stamp = self.get_clock().now().to_msg()
        if self.failure or self.state != 'active':
            level = DiagnosticStatus.ERROR if self.failure else DiagnosticStatus.OK
            status = DiagnosticStatus(name=status_name(self), level=level,
                                      message=self.failure or self.state)
            array = DiagnosticArray(status=[status])
            array.header.stamp = stamp
        else:
            hardware_id, errors, values = self.status()
            array = diagnostic_array(status_name(self), hardware_id, self.once, errors, values, stamp)
        array.status[0].values.insert(0, KeyValue(key='lifecycle_state', value=self.state))
        self.diagnostics_pub.publish(array)
