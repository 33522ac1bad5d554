"""Small pieces every node uses: parameter descriptors and log-once-per-cause."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


def float_param(description: str, low: float, high: float, step: float = 0.0) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, floating_point_range=[
        FloatingPointRange(from_value=float(low), to_value=float(high), step=float(step))])


def int_param(description: str, low: int, high: int) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, integer_range=[
        IntegerRange(from_value=int(low), to_value=int(high), step=1)])


def plain_param(description: str, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, read_only=read_only)


class OncePerCause:
    """Log a problem the first time its cause is seen, then count it silently.

    A cause that clears (`clear`) may be logged again when it comes back.
    """

    def __init__(self, logger) -> None:
        self.logger = logger
        self.counts: dict[str, int] = {}

    def warn(self, cause: str, message: str) -> None:
        self.counts[cause] = self.counts.get(cause, 0) + 1
        if self.counts[cause] == 1:
            self.logger.warning(f'{message} (logged once; counting further ones)')

    def clear(self, cause: str) -> None:
        self.counts.pop(cause, None)


def spin_node(factory, args=None, name: str = 'node') -> None:
    """main() of a node, as ros2/demos: init, build, spin until Ctrl-C or shutdown, clean up.

    An error while building the node (a missing model, a bad config, a parameter outside its
    range) is logged as fatal with its reason and exits with status 1 instead of a traceback.
    """
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    try:
        node = factory()
    except (ValueError, ParameterException) as err:  # BundleError is a ValueError; a parameter
        # outside its descriptor's range raises InvalidParameterValueException with the reason
        rclpy.logging.get_logger(name).fatal(f'cannot start: {err}')
        rclpy.try_shutdown()
        raise SystemExit(1) from err
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A SIGINT that lands while rclpy converts arguments in C++ (take_message) comes out
        # as pybind11's RuntimeError instead of KeyboardInterrupt; rclpy's signal handler has
        # shut the context down by then, which is what tells it from a real error.
        if node.context.ok():
            raise
    finally:
        if hasattr(node, 'shutdown') and node.context.ok():
            node.shutdown()         # (after Ctrl-C rclpy has shut the context: nothing can go out)
        node.destroy_node()
        rclpy.try_shutdown()
