"""The coordinator's protocol at its edges, from what it promises (coordination.py's rules):

* an iteration closes when, and only when, all K of its rollouts have costs: K − 1 distinct rows
  never close it, whatever else arrives (duplicates, rows of other iterations, rows beyond K);
* it closes once, and the K × N matrix it sends has every row as first received, no NaN row;
* costs that arrive before their iteration's rollouts count when it opens; those of older
  iterations never count;
* the bounds on early messages, the retry timeout and the learned trajectory's wait, each at,
  just inside and just outside its value.

No DDS: messages are decoded contract objects, times passed in.
"""

from __future__ import annotations

import numpy as np
import pytest

from pi2_learner.coordination import (
    CoordinatorProtocol,
    Drop,
    EarlyMessages,
    Iteration,
    LearnedSequencer,
    RequestRollouts,
    RetryNotice,
    SendIterationCosts,
)
from pi2_msgs_py.iteration_msgs import (
    CostChunk,
    IterationSamples,
    decode_costs,
    decode_rollouts,
    encode_costs,
    encode_rollouts,
)
from pi2_msgs_py.work_msgs import ExecutorReady, decode_executor_ready, encode_executor_ready

RUN, N = "edge", 4


def rollouts(iteration: int, k: int) -> IterationSamples:
    return decode_rollouts(encode_rollouts(run=RUN, iteration=iteration, samples=np.zeros((k, 2))))


def chunk(iteration: int, first: int, rows: np.ndarray) -> CostChunk:
    return decode_costs(encode_costs(run=RUN, iteration=iteration, first=first, costs=np.atleast_2d(rows)))


def ready(iteration: int, executor: str = "e") -> ExecutorReady:
    return decode_executor_ready(encode_executor_ready(run=RUN, iteration=iteration, executor=executor, batch=0))


def sent(actions) -> list[SendIterationCosts]:
    return [a for a in actions if isinstance(a, SendIterationCosts)]


def drops(actions) -> list[str]:
    return [a.reason for a in actions if isinstance(a, Drop)]


def costs_of(iteration: int, k: int) -> np.ndarray:
    """Distinct, recognisable rows: row r of iteration u is 1000·u + 10·r + step."""
    return 1000.0 * iteration + 10.0 * np.arange(k)[:, None] + np.arange(N)[None]


@pytest.mark.parametrize("K", [2, 5])
def test_k_minus_one_rows_never_close_the_kth_closes_once_a_k_plus_first_is_dropped(K):
    m = costs_of(0, K)
    for missing in range(K):  # whichever rollout is the last one
        p = CoordinatorProtocol()
        p.on_rollouts(rollouts(0, K), now=0.0)
        for r in range(K):
            if r != missing:
                assert sent(p.on_costs(chunk(0, r, m[r]), now=0.1 + r)) == []
        assert not p.open.closed and p.open.have.sum() == K - 1  # K − 1 in: still open
        out = p.on_costs(chunk(0, missing, m[missing]), now=10.0)
        (s,) = sent(out)
        assert s.iteration == 0 and s.costs.shape == (K, N) and np.isfinite(s.costs).all()
        np.testing.assert_array_equal(s.costs, m)
        # a (K + 1)-th row: beyond K it is out of range; a row again is a duplicate; neither resends
        assert drops(p.on_costs(chunk(0, K, m[0]), now=11.0)) == ["rollout out of range"]
        assert drops(p.on_costs(chunk(0, missing, m[missing] + 1.0), now=12.0)) == ["duplicate"]
        assert sent(p.on_costs(chunk(0, 0, m), now=13.0)) == []
        np.testing.assert_array_equal(s.costs, m)  # what went out is unchanged


def test_all_k_rows_in_one_chunk_close_at_once_and_one_row_short_does_not():
    K = 4
    m = costs_of(0, K)
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, K), now=0.0)
    assert sent(p.on_costs(chunk(0, 0, m[: K - 1]), now=0.1)) == []
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, K), now=0.0)
    (s,) = sent(p.on_costs(chunk(0, 0, m), now=0.1))
    np.testing.assert_array_equal(s.costs, m)


def test_a_duplicate_does_not_count_as_the_missing_row():
    """K − 1 distinct rows plus one of them again is still K − 1."""
    K = 3
    m = costs_of(0, K)
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, K), now=0.0)
    p.on_costs(chunk(0, 0, m[0]), now=0.1)
    p.on_costs(chunk(0, 1, m[1]), now=0.2)
    out = p.on_costs(chunk(0, 1, m[1] + 5.0), now=0.3)
    assert drops(out) == ["duplicate"] and sent(out) == [] and not p.open.closed
    out = p.on_costs(chunk(0, 0, m[:2]), now=0.4)  # a chunk of duplicates only
    assert drops(out) == ["duplicate"] and sent(out) == []
    (s,) = sent(p.on_costs(chunk(0, 2, m[2]), now=0.5))
    np.testing.assert_array_equal(s.costs, m)  # the first value of row 1 is kept


def test_a_chunk_reaching_past_k_is_dropped_whole_and_does_not_close_the_iteration():
    K = 3
    m = costs_of(0, K)
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, K), now=0.0)
    p.on_costs(chunk(0, 0, m[:2]), now=0.1)
    out = p.on_costs(chunk(0, 2, np.vstack([m[2], m[2]])), now=0.2)  # rows 2 and 3 (3 ≥ K)
    assert drops(out) == ["rollout out of range"] and sent(out) == []
    assert p.open.have.tolist() == [True, True, False]
    (s,) = sent(p.on_costs(chunk(0, 2, m[2]), now=0.3))
    np.testing.assert_array_equal(s.costs, m)


def test_rows_of_an_older_iteration_never_fill_the_open_one():
    K = 3
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, K), now=0.0)
    p.on_costs(chunk(0, 0, costs_of(0, K)), now=0.1)  # iteration 0 closed
    p.on_rollouts(rollouts(1, K), now=0.2)
    m1 = costs_of(1, K)
    p.on_costs(chunk(1, 0, m1[:2]), now=0.3)  # K − 1 rows of iteration 1
    out = p.on_costs(chunk(0, 2, costs_of(0, K)[2]), now=0.4)  # the missing rollout, but of iteration 0
    assert drops(out) == ["stale or unknown iteration"] and sent(out) == []
    assert not p.open.closed and p.open.have.tolist() == [True, True, False]
    (s,) = sent(p.on_costs(chunk(1, 2, m1[2]), now=0.5))
    assert s.iteration == 1
    np.testing.assert_array_equal(s.costs, m1)


@pytest.mark.parametrize("before", [0, 1, 2, 3])
def test_costs_before_the_rollouts_count_when_the_iteration_opens(before):
    """``before`` of the K = 3 rows come before iteration 1's rollouts (and while iteration 0 is open
    with K − 1 rows, which they must not close), the rest after."""
    K = 3
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, K), now=0.0)
    m0, m1 = costs_of(0, K), costs_of(1, K)
    p.on_costs(chunk(0, 0, m0[:2]), now=0.1)
    for r in range(before):
        assert p.on_costs(chunk(1, r, m1[r]), now=0.2) == []  # kept, nothing to do yet
    assert not p.open.closed and p.open.iteration == 0
    opened = p.on_rollouts(rollouts(1, K), now=0.3)
    assert p.open.iteration == 1
    if before < K:
        assert sent(opened) == [] and p.open.have.sum() == before
        for r in range(before, K):
            out = p.on_costs(chunk(1, r, m1[r]), now=0.4 + r)
        (s,) = sent(out)
    else:
        (s,) = sent(opened)  # all K were in before: it closes as it opens
    assert s.iteration == 1
    np.testing.assert_array_equal(s.costs, m1)


def test_costs_before_any_rollouts_at_all_count_when_the_first_iteration_opens():
    K = 2
    m = costs_of(0, K)
    p = CoordinatorProtocol()
    assert p.on_costs(chunk(0, 1, m[1]), now=0.0) == []
    assert sent(p.on_rollouts(rollouts(0, K), now=0.1)) == []
    (s,) = sent(p.on_costs(chunk(0, 0, m[0]), now=0.2))
    np.testing.assert_array_equal(s.costs, m)


def test_early_rows_beyond_the_iterations_k_are_dropped_on_replay():
    """Costs kept before the rollouts, for rollouts 0..3, but the iteration has K = 3: the chunk is
    out of range when replayed, and the iteration waits for its rows."""
    p = CoordinatorProtocol()
    assert p.on_costs(chunk(0, 0, costs_of(0, 4)), now=0.0) == []
    out = p.on_rollouts(rollouts(0, 3), now=0.1)
    assert drops(out) == ["rollout out of range"] and sent(out) == []
    (s,) = sent(p.on_costs(chunk(0, 0, costs_of(0, 3)), now=0.2))
    assert s.costs.shape == (3, N)


def test_random_arrival_orders_never_close_with_a_missing_row():
    """Many interleavings of rows, duplicates, rows of older and newer iterations and repeats of the
    rollouts: every matrix sent is complete (all K rows as first received) and sent once, and each
    iteration whose K rows all arrived is sent."""
    rng = np.random.default_rng(2024)
    for trial in range(150):
        K = int(rng.integers(2, 7))
        p = CoordinatorProtocol()
        first_value: dict[tuple[int, int], np.ndarray] = {}
        closed: dict[int, np.ndarray] = {}
        for u in range(3):
            events = []
            for r in range(K):  # every row once, some twice (altered), some split into chunks
                events.append(("cost", u, r, 1))
                if rng.random() < 0.3:
                    events.append(("cost", u, r, 1))
            if rng.random() < 0.5:
                events.append(("cost", u, 0, K))  # the whole matrix again
            if u > 0 and rng.random() < 0.7:
                events.append(("cost", u - 1, int(rng.integers(K)), 1))  # a late row of the previous one
            if rng.random() < 0.5:
                events.append(("cost", u + 1, int(rng.integers(K)), 1))  # an early row of the next one
            order = rng.permutation(len(events)).tolist()
            at = int(rng.integers(len(events) + 1))  # the rollouts arrive somewhere among the costs
            seq = [events[i] for i in order[:at]] + [("rollouts", u)] + [events[i] for i in order[at:]]
            if rng.random() < 0.3:
                seq.insert(int(rng.integers(at + 1, len(seq) + 1)), ("rollouts", u))  # the latched sample again
            for t, e in enumerate(seq):
                now = u * 100.0 + t
                if e[0] == "rollouts":
                    out = p.on_rollouts(rollouts(u, K), now=now)
                else:
                    _, it, first, n = e
                    rows = costs_of(it, K)[first : first + n] + rng.integers(0, 3) * 0.5  # duplicates differ
                    out = p.on_costs(chunk(it, first, rows), now=now)
                    for r in range(first, first + n):
                        first_value.setdefault((it, r), rows[r - first])
                for s in sent(out):
                    assert s.costs.shape == (K, N) and np.isfinite(s.costs).all(), (trial, s)
                    if s.iteration in closed:  # only a repeated rollouts message may send it again
                        assert e[0] == "rollouts"
                        np.testing.assert_array_equal(s.costs, closed[s.iteration])
                    closed[s.iteration] = s.costs.copy()
            assert u in closed, f"trial {trial}: iteration {u} got all its rows but was not sent"
            expected = np.array([first_value[(u, r)] for r in range(K)])
            # rows of iteration u that came while an older one was open were kept and replayed in order,
            # so the first value received is the one kept
            np.testing.assert_array_equal(closed[u], expected, err_msg=f"trial {trial}, iteration {u}")


# -- the bounds ----------------------------------------------------------------------------------
def test_early_messages_at_just_inside_and_beyond_their_bounds():
    early = EarlyMessages(iterations=3, per_iteration=2)
    for u in range(3):  # exactly `iterations` iterations, exactly `per_iteration` each: all kept
        assert early.keep((RUN, u), ("costs", u, None)) and early.keep((RUN, u), ("costs", u, None))
    assert len(early) == 6
    assert not early.keep((RUN, 0), ("costs", 0, None))  # one more for a held iteration
    assert not early.keep((RUN, 3), ("costs", 3, None))  # one more iteration
    assert len(early) == 6
    assert len(early.release(RUN, 1)) == 2 and len(early) == 2  # 0 discarded (older), 2 kept
    assert early.keep((RUN, 3), ("costs", 3, None))  # room again


def test_the_retry_timeout_at_just_before_and_after_its_value():
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, 3), now=0.0)
    p.on_ready(ready(0, "a"), now=0.0)  # a takes all three and goes silent
    p.on_costs(chunk(0, 0, costs_of(0, 3)[0]), now=1.0)  # progress at t = 1
    p.on_ready(ready(0, "b"), now=1.5)  # b is free, nothing left to hand out
    assert p.on_timer(now=1.0 + 2.0 - 1e-9, retry_timeout=2.0) == []  # just before
    out = p.on_timer(now=1.0 + 2.0 + 1e-9, retry_timeout=2.0)  # just after
    assert [a for a in out if isinstance(a, RetryNotice)] == [RetryNotice(0, 2, ("b",))]
    (req,) = [r for r in out if isinstance(r, RequestRollouts)]
    assert req.executor == "b" and set(req.rollouts) <= {1, 2} and req.rollouts


def test_the_learned_wait_at_just_before_and_after_its_value():
    seq = LearnedSequencer(wait=3.0)
    seq.start_at(0)
    it = Iteration(RUN, 1, 1, now=10.0)  # iteration 1 complete at t = 10, iteration 0 missing
    it.costs, it.have[:], it.trajectory = np.zeros((1, N)), True, b"t1"
    seq.offer(it)
    assert seq.due(now=13.0 - 1e-9) == [] and seq.waiting == [1]
    assert [x.iteration for x in seq.due(now=13.0 + 1e-9)] == [1] and seq.last == 1
