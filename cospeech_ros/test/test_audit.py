"""retarget/audit.py against hand-worked cases: one joint, limits 1 rad/s and 10 rad/s^2."""

from __future__ import annotations

import numpy as np
import pytest

from cospeech_ros.retarget.audit import LimitAudit


def audit(initial: float = 0.0) -> LimitAudit:
    return LimitAudit(lower=[-1.0], upper=[1.0], velocity=[1.0], acceleration=[10.0], initial=[initial])


def kinds(found) -> list[str]:
    return sorted(v.kind for v in found)


def test_a_slow_ramp_from_rest_is_within_every_limit():
    a = audit()
    # stamp 0 = on arrival: 0.004 ... 0.06 rad at 2.1 ... 2.5 s; speeds 0.04 ... 0.2 rad/s, each
    # 0.04 rad/s more than the last (0.4 rad/s^2), then holding (0.2 rad/s lost in 0.1 s: 2 rad/s^2)
    times = np.arange(1, 6) * 0.1
    positions = np.cumsum([0.004, 0.008, 0.012, 0.016, 0.02])[:, None]
    assert a.receive(2.0, 0.0, times, positions) == []
    assert a.summary() == {'trajectories': 1, 'refused': 0, 'violations': 0, 'by_kind': {}}
    np.testing.assert_allclose(a.state(2.25)[0], [0.018])
    np.testing.assert_allclose(a.state(2.25)[1], [0.12])


def test_a_segment_faster_than_the_limit_and_a_point_outside_are_found():
    a = audit()
    found = a.receive(1.0, 1.0, [0.1, 0.2], [[0.05], [1.5]])    # 14.5 rad/s, 1.5 rad
    assert {'position', 'velocity'} <= set(kinds(found))
    velocity = next(v for v in found if v.kind == 'velocity')
    assert velocity.value == pytest.approx(14.5)


def test_the_join_is_judged_from_where_the_controller_is_at_arrival():
    a = audit(0.5)
    # from 0.5 to 0.0 in 0.1 s: 5 rad/s on the join
    found = a.receive(1.0, 1.0, [0.1, 0.2], [[0.0], [0.0]])
    join = [v for v in found if v.kind == 'join']
    assert join and join[0].value == pytest.approx(5.0)


def test_a_message_landing_after_its_first_point_puts_the_controller_on_that_segment():
    a = audit()
    a.receive(0.0, 0.0, [1.0], [[0.0]])                  # hold at 0
    # points at 1.1 (0.0) and 1.2 (0.05), landing at 1.15: the controller jumps to 0.025
    found = a.receive(1.15, 1.0, [0.1, 0.2], [[0.0], [0.05]])
    jump = [v for v in found if v.kind == 'jump']
    assert jump and jump[0].value == pytest.approx(0.025)
    # landing before 1.1 it would have joined (0 -> 0 -> 0.05: 0.5 rad/s, 5 rad/s^2): fine
    b = audit()
    assert b.receive(1.05, 1.0, [0.1, 0.2], [[0.0], [0.05]]) == []


def test_a_message_that_ended_before_it_landed_is_refused_and_changes_nothing():
    a = audit(0.2)
    assert a.receive(5.0, 1.0, [0.1, 0.2], [[0.9], [0.9]]) == []
    assert a.refused == 1
    np.testing.assert_allclose(a.state(6.0)[0], [0.2])


def test_a_sudden_stop_at_the_end_is_an_acceleration_beyond_the_limit():
    a = audit()
    # 0.45, then 0.9 rad/s (9 rad/s^2 on the way up), then holding: 0.9 rad/s lost in 0.05 s
    ramp = [[0.0225], [0.0675], [0.1125]]              # 0.45, 0.9, 0.9 rad/s over 0.05 s steps
    found = a.receive(1.0, 1.0, [0.05, 0.1, 0.15], ramp)
    assert kinds(found) == ['acceleration']
    assert found[0].value == pytest.approx(18.0)


def test_landing_on_the_running_path_does_not_shorten_its_segment():
    # the same path sent twice, the second landing 1 ms before one of its points: no acceleration
    a = audit()
    times = np.arange(1, 21) * 0.05
    positions = (0.004 * np.arange(1, 21) ** 1.5)[:, None] / 4
    assert a.receive(1.0, 1.0, times, positions) == []
    assert a.receive(1.249, 1.0, times, positions) == []


def test_before_the_first_knot_the_controller_holds_where_it_started():
    a = audit(0.3)
    # lands at 1.0 and starts at 1.5: the controller holds 0.3 until then
    assert a.receive(1.0, 1.5, [0.0, 0.5], [[0.3], [0.32]]) == []
    position, velocity, _ = a.state(0.5)
    np.testing.assert_array_equal(position, [0.3])
    np.testing.assert_array_equal(velocity, [0.0])
    # another landing a hair earlier (two messages' receive times out of order) is judged from
    # there too: 0.3 -> 0.9 at once is a jump, not a comparison with NaN that finds nothing
    found = a.receive(0.9999, 0.9, [0.0, 0.2], [[0.9], [0.9]])
    assert 'jump' in kinds(found)
