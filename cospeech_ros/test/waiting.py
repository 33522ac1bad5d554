"""Waiting on ROS processes in tests: on the condition itself, always with a deadline.

A fixed sleep followed by an exact count fails on a loaded machine (the count is not there yet)
and proves less on a fast one; these wait for what the test needs and say what never came.
"""

from __future__ import annotations

import contextlib
import gc
import time
from collections.abc import Callable
from typing import TypeVar

import numpy as np

T = TypeVar('T')
POLL_S = 0.02


def wait_until(condition: Callable[[], T], timeout: float, what: str | Callable[[], str]) -> T:
    """condition()'s first truthy value; AssertionError naming `what` after `timeout` s (a
    callable `what` is asked then, so the message can say what was missing at the deadline)."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f'{what() if callable(what) else what}: not within {timeout:g} s')
        time.sleep(POLL_S)


def settled(read: Callable[[], T], quiet: float, timeout: float, what: str) -> T:
    """read()'s value once it has stayed the same for `quiet` s (a count that stops growing)."""
    deadline = time.monotonic() + timeout
    value, since = read(), time.monotonic()
    while time.monotonic() - since < quiet:
        if time.monotonic() > deadline:
            raise AssertionError(f'{what}: still changing after {timeout:g} s (last {value!r})')
        time.sleep(POLL_S)
        now = read()
        if now != value:
            value, since = now, time.monotonic()
    return value


def trajectories_ended_at(entries, pose, quiet_s: float, tolerance: float = 1e-3) -> bool:
    """The last of `entries` ((arrival, time.monotonic() s), JointTrajectory) ends at `pose`
    (within `tolerance` rad), and none has come for `quiet_s`: the arm is back and stays."""
    if not entries:
        return False
    arrived, last = entries[-1]
    return (np.abs(np.array(last.points[-1].positions) - pose).max() < tolerance
            and time.monotonic() - arrived > quiet_s)


def logged_once(read_log: Callable[[], str], text: str, timeout: float = 15.0) -> int:
    """How often `text` is in a node's log once it has appeared and the log has gone quiet."""
    wait_until(lambda: text in read_log(), timeout, f'{text!r} in the log')
    return settled(lambda: read_log().count(text), 0.5, timeout, f'count of {text!r}')


@contextlib.contextmanager
def steady_publishing():
    """No garbage collection while the test streams audio in real time.

    After the suite has imported torch and logged thousands of messages, one full collection in
    the test process paused the audio for over a second, at the same point of the same
    utterance each run, and prosody_node rightly ended the stream (it flushes a stream whose
    audio stopped); a TTS does not pause like that, so the test must not either.
    """
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.unfreeze()
