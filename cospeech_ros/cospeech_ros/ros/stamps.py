"""builtin_interfaces Time and Duration to and from nanoseconds and seconds, in one place."""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time

NS_PER_S = 1_000_000_000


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
