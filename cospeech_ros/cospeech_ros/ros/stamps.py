"""builtin_interfaces Time and Duration to and from nanoseconds and seconds, in one place."""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time

NS_PER_S = 1_000_000_000
RECEIPT_WINDOW_NS = 60 * NS_PER_S


def to_ns(stamp) -> int:
    """A Time or Duration message as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def to_seconds(stamp) -> float:
    """A Time or Duration message in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def time_msg(ns: int) -> Time:
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def duration_msg(seconds: float) -> Duration:
    """Rounded to the nearest nanosecond as a whole (1.9999999996 s is 2 s, never 1 s + 0 ns)."""
    sec, nanosec = divmod(round(seconds * NS_PER_S), NS_PER_S)
    return Duration(sec=sec, nanosec=nanosec)


def received_ns(info, now_ns: int) -> int:
    """When the middleware took a message (rmw's received_timestamp, on the system clock).

    Not when this process's executor ran the callback: on a loaded computer a callback can run
    seconds after the message arrived, and a trajectory's expiry or join judged from then blames
    the sender for this process's lag. `now_ns` stands in where the rmw gives no receive time (0)
    or one on another clock (more than a minute from `now_ns`); a node on /clock passes
    info=None, since receive times are on the system clock.
    """
    received = info['received_timestamp'] if info is not None else 0
    return received if now_ns - RECEIPT_WINDOW_NS <= received <= now_ns else now_ns
