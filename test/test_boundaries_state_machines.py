"""The start gate and the work shares at their edges, from their rules (start_gate.py, work_shares.py):

* start gate: the run starts with ``expected`` rollouts subscribers (not one fewer), a coordinator
  and ``watchers`` watchers; only after ``start_timeout`` s (0: never) without the missing
  subscribers, never without the coordinator or a watcher; "waiting" is said every 5 s;
* work shares: n_e = ⌈left · r_e / (2 Σ_f r_f)⌉, at least 1 and at most ``left`` (0 when none is
  left), all of ``left`` for a lone executor; an executor counts while it asked for work in this
  or the previous iteration; ``smoothing`` in (0, 1].
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pi2_learner.start_gate import WAIT_REPORT, StartGate
from pi2_learner.work_shares import WorkShares


def _gate(expected=3, watchers=1, start_timeout=10.0):
    return StartGate(expected=expected, watchers=watchers, start_timeout=start_timeout, now=100.0)


@pytest.mark.parametrize("subscribers, starts", [(2, False), (3, True), (4, True)])
def test_the_gate_opens_at_expected_subscribers_not_one_fewer(subscribers, starts):
    g = _gate()
    d = g.check(subscribers=subscribers, coordinators=1, watchers=1, now=101.0)
    assert d.start == starts and g.started == starts
    if starts:
        assert d.message == ""  # all there: no warning


@pytest.mark.parametrize("watchers, starts", [(0, False), (1, True), (2, True)])
def test_the_gate_needs_every_watcher(watchers, starts):
    g = _gate(watchers=1)
    assert g.check(subscribers=3, coordinators=1, watchers=watchers, now=101.0).start == starts


def test_the_gate_never_opens_without_a_coordinator_nor_a_watcher_even_after_the_timeout():
    g = _gate()
    assert not g.check(subscribers=3, coordinators=0, watchers=1, now=10**6).start
    assert not g.check(subscribers=3, coordinators=1, watchers=0, now=10**6).start
    assert g.check(subscribers=3, coordinators=1, watchers=1, now=10**6).start


def test_the_start_timeout_at_just_before_and_after_its_value():
    g = _gate(start_timeout=10.0)
    assert not g.check(subscribers=2, coordinators=1, watchers=1, now=100.0 + 10.0 - 1e-6).start
    d = g.check(subscribers=2, coordinators=1, watchers=1, now=100.0 + 10.0 + 1e-6)
    assert d.start and "2/3" in d.message and "start_timeout" in d.message
    assert g.check(subscribers=0, coordinators=0, watchers=0, now=200.0).start  # once started, started


def test_a_zero_start_timeout_waits_forever_for_the_subscribers():
    g = _gate(start_timeout=0.0)
    assert not g.check(subscribers=2, coordinators=1, watchers=1, now=10**9).start
    assert g.check(subscribers=3, coordinators=1, watchers=1, now=10**9).start


def test_waiting_is_said_every_wait_report_seconds():
    g = _gate(start_timeout=0.0)
    said = []
    for i in range(1, 4 * 50 + 1):  # every 0.1 s for 20 s
        d = g.check(subscribers=1, coordinators=0, watchers=0, now=100.0 + 0.1 * i + 1e-9)
        if d.message:
            said.append(round(0.1 * i, 6))
            assert d.message.startswith("waiting: 1/3 subscriber(s)") and "0 coordinator(s)" in d.message
    # the first line just after WAIT_REPORT s, then one every WAIT_REPORT s (the next check after it)
    assert said and said[0] == pytest.approx(WAIT_REPORT, abs=0.1 + 1e-6)
    gaps = [b - a for a, b in zip(said, said[1:])]
    assert len(said) >= 3 and all(WAIT_REPORT - 1e-6 <= gap <= WAIT_REPORT + 0.1 + 1e-6 for gap in gaps)


# -- work shares -------------------------------------------------------------------------------------
@pytest.mark.parametrize("smoothing, ok", [(0.0, False), (1e-9, True), (1.0, True), (1.0 + 1e-9, False), (-0.5, False)])
def test_smoothing_at_the_edges_of_its_range(smoothing, ok):
    if ok:
        assert WorkShares(smoothing=smoothing).smoothing == smoothing
    else:
        with pytest.raises(ValueError, match="smoothing must be in"):
            WorkShares(smoothing=smoothing)


def test_no_rollout_left_gives_nothing_one_left_gives_it():
    w = WorkShares()
    for e in "abcd":
        w.ready(e, iteration=0, now=0.0)
    assert w.share("a", left=0, iteration=0, n_connected=4) == 0
    assert w.share("a", left=-1, iteration=0, n_connected=4) == 0
    assert w.share("a", left=1, iteration=0, n_connected=4) == 1  # ⌈1/8⌉
    assert w.share("a", left=1, iteration=0, n_connected=1000) == 1  # never 0 while any is left


@pytest.mark.parametrize("left", [1, 2, 7, 8, 9, 100])
@pytest.mark.parametrize("n", [1, 2, 3])
def test_equal_executors_get_ceil_left_over_2n(left, n):
    w = WorkShares()
    for i in range(n):
        w.ready(f"e{i}", iteration=0, now=0.0)
    want = left if n == 1 else max(1, min(left, math.ceil(left / (2 * n))))
    assert w.share("e0", left=left, iteration=0, n_connected=n) == want


def test_an_executor_counts_in_the_next_iteration_but_not_the_one_after():
    w = WorkShares()
    w.ready("a", iteration=5, now=0.0)
    w.ready("b", iteration=5, now=0.0)
    assert w.share("a", left=8, iteration=5) == 2  # two executors: ⌈8/4⌉
    assert w.share("a", left=8, iteration=6) == 2  # b asked in the previous iteration: still counts
    assert w.share("a", left=8, iteration=7) == 8  # b last asked two iterations ago: a is alone


def test_a_rate_is_measured_only_over_a_positive_time():
    w = WorkShares(smoothing=1.0)
    w.assigned("a", 4, now=1.0)
    w.ready("a", iteration=0, now=1.0)  # same instant: no measurement (no division by zero)
    assert w.executors["a"].rate is None and w.executors["a"].pending == 0
    w.assigned("a", 4, now=1.0)
    w.ready("a", iteration=0, now=3.0)
    assert w.executors["a"].rate == pytest.approx(2.0)
    w.ready("a", iteration=0, now=4.0)  # nothing pending: the rate stays
    assert w.executors["a"].rate == pytest.approx(2.0)


# -- every bounded node parameter ----------------------------------------------------------------------
def _bounded_specs():
    from dmp_executor.executor_params import EXECUTOR_PARAMS, ROBOT_EXECUTOR_PARAMS
    from pi2_learner.node_params import COORDINATOR_PARAMS, LEARNER_PARAMS
    from pi2_recording.recorder_params import RECORDER_PARAMS

    seen = {}
    for table in (LEARNER_PARAMS, COORDINATOR_PARAMS, EXECUTOR_PARAMS, ROBOT_EXECUTOR_PARAMS, RECORDER_PARAMS):
        for spec in table.values():
            if spec.type in ("integer", "double") and (spec.low is not None or spec.high is not None):
                seen[spec.name] = spec
    return sorted(seen.values(), key=lambda s: s.name)


def _just(spec, x: float, direction: int):
    """The nearest value of the parameter's type beyond x in ``direction`` (+1 above, −1 below)."""
    if spec.type == "integer":
        return int(x) + direction
    return float(np.nextafter(float(x), direction * np.inf))


@pytest.mark.parametrize("spec", _bounded_specs(), ids=lambda s: s.name)
def test_every_bounded_parameter_at_inside_and_outside_its_bounds(spec):
    """The range a ParamSpec states (``allowed()``, the text of the error) is the range it takes:
    [low, high] inclusive, or open at an end with low_open / high_open (and the error says which)."""
    from pi2_msgs_py.params import ParamError, check_value

    cast = int if spec.type == "integer" else float
    if spec.low is not None:
        low = cast(spec.low)
        if spec.low_open:
            with pytest.raises(ParamError, match=f"'{spec.name}'"):
                check_value(spec, low)
        else:
            assert check_value(spec, low) == low
        assert check_value(spec, _just(spec, low, +1)) == _just(spec, low, +1)
        with pytest.raises(ParamError, match=f"'{spec.name}'"):
            check_value(spec, _just(spec, low, -1))
    if spec.high is not None and abs(spec.high) < 1e300:
        high = cast(spec.high)
        if spec.high_open:
            with pytest.raises(ParamError, match=rf"'{spec.name}'.*{spec.high:g}\)"):
                check_value(spec, high)
        else:
            assert check_value(spec, high) == high
        assert check_value(spec, _just(spec, high, -1)) == _just(spec, high, -1)
        with pytest.raises(ParamError, match=f"'{spec.name}'"):
            check_value(spec, _just(spec, high, +1))
