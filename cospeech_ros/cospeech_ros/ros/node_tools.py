"""Small pieces every node uses: log-once-per-cause and spinning.

Also the QoS of the latency gesture_node publishes for speech_node.
"""

from __future__ import annotations

import threading
import time

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# gesture_node/latency (std_msgs/Float64, s): latched, so speech_node has it whenever it starts
LATENCY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class OncePerCause:
    """Log a problem when its cause appears, then count it silently while it persists.

    `clear(cause)` says the input is fine again (a good frame after bad ones). A cleared cause
    that has not been seen for `quiet_s` is logged again when it comes back, so input that
    alternates bad and good frames is still one message, and a problem that returns after a
    quiet spell is not hidden. `counts` keeps every occurrence for diagnostics; `active` is what
    is wrong now (until cleared and quiet).
    """

    def __init__(self, logger, quiet_s: float = 5.0) -> None:
        self.logger = logger
        self.quiet_s = quiet_s
        self.counts: dict[str, int] = {}
        self.active: set[str] = set()
        self._cleared: set[str] = set()
        self._last_seen: dict[str, float] = {}

    def warn(self, cause: str, message: str) -> None:
        now = time.monotonic()
        self._expire(cause, now)
        self.counts[cause] = self.counts.get(cause, 0) + 1
        self._last_seen[cause] = now
        self._cleared.discard(cause)
        if cause not in self.active:
            self.active.add(cause)
            again = ' again' if self.counts[cause] > 1 else ''
            self.logger.warning(f'{message} (logged{again} now; counting further ones until it clears)')

    def clear(self, *causes: str) -> None:
        now = time.monotonic()
        for cause in causes:
            if cause in self.active:
                self._cleared.add(cause)
                self._expire(cause, now)

    def _expire(self, cause: str, now: float) -> None:
        if cause in self._cleared and now - self._last_seen[cause] >= self.quiet_s:
            self.active.discard(cause)
            self._cleared.discard(cause)


def spin_node(factory, args=None, name: str = 'node') -> None:
    """main() of a node, as ros2/demos: init, build, spin until Ctrl-C or shutdown, clean up."""
    spin_nodes([factory], args, name)


def spin_nodes(factories, args=None, name: str = 'node') -> None:
    """Build the nodes, spin them on one thread, and end cleanly on SIGINT or SIGTERM.

    An error while building a node (a bad config, a parameter outside its range), or in the
    configure or activate of a managed node with `autostart` (a missing model), is logged as
    fatal with its reason and exits with status 1 instead of a traceback; so does a node whose
    `exit_code` becomes non-zero while it spins (a lifecycle manager whose node failed).
    rclpy's own signal handler is off: it would shut the context down at the first SIGINT,
    before a node's `shutdown()` could send the arm to rest. Instead SIGINT and SIGTERM end
    the spin, `shutdown()` runs while messages can still go out, and a second signal (launch
    sends one when the first takes long; a terminal sends one per Ctrl-C) is ignored while the
    nodes clean up, so the exit status is 0 and no traceback is printed.

    A node class with EXECUTOR_THREADS > 0 (speech_node, whose action blocks while it plays)
    spins on a multi-threaded executor of its own, in a thread beside the others.
    """
    import signal

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stopping = []

    # The handler only records the signal: an exception raised from it could land anywhere,
    # between two statements of the setup below or inside rclpy's C++ (a pybind11
    # RuntimeError), and leave a traceback or a half-built executor behind. The spin loop
    # looks at the record at least every 0.2 s.
    def stop(signum, frame):
        stopping.append(signum)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    from cospeech_ros.ros.lifecycle import ManagedNode, TransitionError

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    try:
        for factory in factories:
            nodes.append(factory())
            if isinstance(nodes[-1], ManagedNode) and nodes[-1].autostart:
                nodes[-1].start()
    except (ValueError, ParameterException, TransitionError) as err:  # a parameter outside its
        # descriptor's range raises InvalidParameterValueException with the reason
        if isinstance(err, TransitionError):      # its reason is in the node's error just above
            rclpy.logging.get_logger(nodes[-1].get_name()).fatal('cannot start: exiting with status 1')
        else:
            rclpy.logging.get_logger(name).fatal(f'cannot start: {err}')
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        raise SystemExit(1) from err
    # One thread: with rclpy's multi-threaded executor the threads' hand-offs of the GIL made
    # every callback wait (hops of 700 ms for 2 ms of work on an idle 2-core VM, measured).
    executor = SingleThreadedExecutor()
    own, spinning = [], []
    try:
        for node in nodes:
            if getattr(node, 'EXECUTOR_THREADS', 0):
                own.append(MultiThreadedExecutor(num_threads=node.EXECUTOR_THREADS))
                own[-1].add_node(node)
                spinning.append(threading.Thread(target=own[-1].spin, daemon=True))
                spinning[-1].start()
            else:
                executor.add_node(node)
        # spin_once with a timeout, not spin(): without rclpy's handler nothing wakes the wait
        # set on a signal, and with use_sim_time and no /clock no timer would ever wake it
        # either, so the signal would wait for the next message
        while not stopping and not any(getattr(node, 'exit_code', 0) for node in nodes):
            if executor.get_nodes():
                executor.spin_once(timeout_sec=0.2)
            else:
                time.sleep(0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # rclpy's C++ reports a call into a context shut down under it (rclpy.shutdown() from
        # a callback, or from a handler of the user's own) as pybind11's RuntimeError: a stop,
        # not an error, once a stop signal came or the context is down
        if not stopping and all(node.context.ok() for node in nodes):
            raise
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        resting = [node for node in nodes if hasattr(node, 'shutdown') and node.context.ok()]
        for node in resting:
            node.shutdown()
        if resting:
            time.sleep(0.2)     # let the last messages (the way to rest) leave before teardown
        executor.shutdown(timeout_sec=0.5)
        for other in own:
            other.shutdown(timeout_sec=0.5)
        # a thread still inside the executor's C++ when the interpreter exits aborts the process
        # (terminate called without an active exception): joined before the nodes go
        for thread in spinning:
            thread.join(timeout=5.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    code = max((getattr(node, 'exit_code', 0) or 0 for node in nodes), default=0)
    if code:
        raise SystemExit(code)
