"""Weighted factoring (pi2_learner.work_shares): shares of an iteration's rollouts, no ROS."""

from __future__ import annotations

import math

import pytest

from pi2_learner.work_shares import WorkShares


def _simulate(rates: dict[str, float], *, k: int, iterations: int, shares: WorkShares | None = None):
    """Event-driven simulation of executors with fixed speeds pulling work from ``shares``.

    Returns (rollouts done per executor in the last iteration, its makespan, every share given)."""
    shares = shares or WorkShares()
    now = 0.0
    for it in range(iterations):
        start, left, done, given = now, k, {e: 0 for e in rates}, []
        free_at = {e: now for e in rates}
        busy_until: dict[str, float] = {}
        for e in rates:
            shares.ready(e, iteration=it, now=now)
        while left:
            e = min(free_at, key=free_at.get)  # the executor free first asks next
            t = free_at.pop(e)
            shares.ready(e, iteration=it, now=t)
            n = shares.share(e, left=left, iteration=it, n_connected=len(rates))
            assert 1 <= n <= left
            shares.assigned(e, n, now=t)
            given.append((e, n))
            left -= n
            done[e] += n
            free_at[e] = busy_until[e] = t + n / rates[e]
        now = max(busy_until.values())
        for e in rates:  # everyone reports in before the next iteration
            if e in busy_until:
                shares.ready(e, iteration=it, now=busy_until[e])
    return done, now - start, given


def test_a_lone_executor_gets_the_whole_iteration_in_one_share():
    s = WorkShares()
    s.ready("a", iteration=0, now=0.0)
    assert s.share("a", left=100, iteration=0, n_connected=1) == 100
    assert s.share("a", left=0, iteration=0) == 0


def test_equal_executors_get_factoring_shares_that_halve_each_round():
    s = WorkShares()
    for e in "abcd":
        s.ready(e, iteration=0, now=0.0)
    # nothing measured: equal weights, half of what is left split four ways
    assert s.share("a", left=100, iteration=0, n_connected=4) == math.ceil(100 / 8)
    assert s.share("b", left=50, iteration=0, n_connected=4) == math.ceil(50 / 8)


def test_an_executor_not_heard_from_yet_still_counts_through_the_transport():
    s = WorkShares()
    s.ready("a", iteration=0, now=0.0)
    # only "a" asked so far, but two are connected: "a" must not take everything
    assert s.share("a", left=100, iteration=0, n_connected=2) == 25


def test_every_rollout_is_given_once_and_equal_executors_finish_together():
    done, makespan, given = _simulate({e: 20.0 for e in "abcd"}, k=100, iterations=3)
    assert sum(n for _, n in given) == 100 and sum(done.values()) == 100
    assert max(done.values()) - min(done.values()) <= 2
    ideal = 100 / 80.0
    assert makespan <= ideal * 1.06  # within one rollout-ish of a perfect split


def test_a_faster_executor_does_proportionally_more_once_measured():
    rates = {"fast": 100.0, "slow": 10.0}
    done, makespan, _ = _simulate(rates, k=100, iterations=4)
    # ideal split 100 : 10 of K=100 -> ~91 : ~9; the makespan of a fixed 50/50 split would be 5 s
    assert done["fast"] >= 85 and done["slow"] >= 1
    ideal = 100 / sum(rates.values())
    assert makespan < 1.25 * ideal


def test_the_first_iteration_without_measurements_is_not_worse_than_halving():
    rates = {"fast": 100.0, "slow": 10.0}
    done, makespan, _ = _simulate(rates, k=100, iterations=1)
    # the slow one's first share is a quarter at most: 25 rollouts = 2.5 s, less than half (5 s)
    assert done["slow"] <= 25 and makespan <= 2.5 + 1e-9


def test_rates_are_measured_from_assignment_to_ready():
    s = WorkShares(smoothing=1.0)
    s.assigned("a", 10, now=1.0)
    s.assigned("a", 10, now=1.5)  # more work while busy: the clock runs from the first
    s.ready("a", iteration=0, now=3.0)
    assert s.executors["a"].rate == pytest.approx(20 / 2.0)
    s.ready("a", iteration=0, now=10.0)  # a repeated ready with nothing pending measures nothing
    assert s.executors["a"].rate == pytest.approx(10.0)
    assert s.totals() == {"a": 20}


def test_an_executor_gone_for_two_iterations_no_longer_holds_a_weight():
    s = WorkShares(smoothing=1.0)
    s.assigned("dead", 50, now=0.0)
    s.ready("dead", iteration=0, now=0.1)  # very fast, then gone
    s.ready("b", iteration=3, now=5.0)
    assert s.share("b", left=40, iteration=3, n_connected=1) == 40


def test_bad_smoothing_is_refused():
    with pytest.raises(ValueError, match="smoothing"):
        WorkShares(smoothing=0.0)


def test_the_throughput_over_the_run_is_rollouts_done_over_the_time_from_the_first_share_to_the_last_free():
    """Not the smoothed rate of the last shares: 2 rollouts in 1 s, then 10 in 1 s after a 2 s pause."""
    ws = WorkShares(smoothing=0.5)
    assert ws._stats("a").throughput is None
    ws.assigned("a", 2, now=0.0)
    ws.ready("a", iteration=0, now=1.0)
    ws.assigned("a", 10, now=3.0)
    ws.ready("a", iteration=1, now=4.0)
    st = ws.executors["a"]
    assert st.throughput == pytest.approx(12 / 4.0) and st.rate == pytest.approx(0.5 * 2 + 0.5 * 10)
    ws.ready("a", iteration=2, now=9.0)  # asking again with nothing held does not stretch the span
    assert st.throughput == pytest.approx(12 / 4.0)
