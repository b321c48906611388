"""The coordinator's protocol (pi2_learner.coordination) without DDS: one test per rule, times passed in."""

from __future__ import annotations

import numpy as np

from pi2_learner.coordination import (
    LEARNED_WAIT,
    CoordinatorProtocol,
    Drop,
    EarlyMessages,
    Iteration,
    LearnedSequencer,
    PublishLearned,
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
from pi2_msgs_py.trajectories import Trajectory, decode_trajectory, encode_trajectory
from pi2_msgs_py.work_msgs import ExecutorReady, decode_executor_ready, encode_executor_ready

RUN, N = "r1", 5


def rollouts(iteration: int, k: int = 4, run: str = RUN) -> IterationSamples:
    return decode_rollouts(encode_rollouts(run=run, iteration=iteration, samples=np.zeros((k, 3))))


def costs(iteration: int, first: int, rows: np.ndarray, run: str = RUN) -> CostChunk:
    return decode_costs(encode_costs(run=run, iteration=iteration, first=first, costs=rows))


def ready(iteration: int, executor: str = "e1", batch: int = 0, run: str = RUN) -> ExecutorReady:
    return decode_executor_ready(encode_executor_ready(run=run, iteration=iteration, executor=executor, batch=batch))


def trajectory(iteration: int, rollout: int = 0, run: str = RUN) -> tuple[Trajectory, bytes]:
    data = encode_trajectory(
        run=run,
        iteration=iteration,
        rollout=rollout,
        stamp_ns=1,
        joint_names=["a"],
        times=np.array([0.5, 1.0]),
        positions=np.zeros((2, 1)),
        velocities=np.zeros((2, 1)),
        accelerations=np.zeros((2, 1)),
    )
    return decode_trajectory(data), data


def of(kind, actions):
    return [a for a in actions if isinstance(a, kind)]


def matrix(k: int = 4, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).random((k, N))


def test_all_costs_close_the_iteration_once_and_in_order():
    p = CoordinatorProtocol()
    assert p.on_rollouts(rollouts(0), now=0.0) == []
    m = matrix()
    assert of(SendIterationCosts, p.on_costs(costs(0, 2, m[2:]), now=0.1)) == []
    out = p.on_costs(costs(0, 0, m[:2]), now=0.2)
    sent = of(SendIterationCosts, out)
    assert len(sent) == 1 and sent[0].iteration == 0
    np.testing.assert_array_equal(sent[0].costs, m)  # rows in rollout order, whatever the arrival order
    assert p.open.closed and (RUN, 0) in p.closed


def test_duplicate_costs_are_dropped_and_never_overwrite():
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0), now=0.0)
    m = matrix()
    p.on_costs(costs(0, 0, m[:2]), now=0.1)
    out = p.on_costs(costs(0, 1, m[1:3] + 100.0), now=0.2)  # rollout 1 again, rollout 2 new
    assert of(Drop, out) == [Drop("rollout_costs", "duplicate", "1 rollout(s)")]
    assert p.open.costs[1, 0] == m[1, 0] and p.open.costs[2, 0] == m[2, 0] + 100.0


def test_costs_out_of_range_or_of_another_length_are_dropped():
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, k=4), now=0.0)
    assert of(Drop, p.on_costs(costs(0, 3, matrix(2)), now=0.1))[0].reason == "rollout out of range"
    p.on_costs(costs(0, 0, matrix(1)), now=0.1)
    bad = decode_costs(encode_costs(run=RUN, iteration=0, first=1, costs=np.zeros((1, N + 1))))
    assert of(Drop, p.on_costs(bad, now=0.2))[0].reason == "wrong number of steps"
    assert p.open.have.tolist() == [True, False, False, False]


def test_other_runs_are_dropped_once_a_run_is_served():
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0), now=0.0)
    assert p.run_id == RUN
    for out in (
        p.on_rollouts(rollouts(1, run="other"), now=0.1),
        p.on_costs(costs(0, 0, matrix(1), run="other"), now=0.1),
        p.on_ready(ready(0, run="other"), now=0.1),
    ):
        assert [(d.reason, d.detail) for d in of(Drop, out)] == [("unknown run", "other")]
    assert p.open.iteration == 0
    given = CoordinatorProtocol(run_id="mine")
    assert of(Drop, given.on_rollouts(rollouts(0), now=0.0))[0].reason == "unknown run"
    assert given.open is None


def test_stale_iterations_are_dropped_and_the_same_sample_ignored():
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(3), now=0.0)
    opened = p.open
    assert p.on_rollouts(rollouts(3), now=0.1) == [] and p.open is opened  # the latched sample again
    assert of(Drop, p.on_rollouts(rollouts(2), now=0.1)) == [Drop("rollouts", "stale iteration", "2")]
    out = p.on_costs(costs(1, 0, matrix(1)), now=0.2)
    assert of(Drop, out) == [Drop("rollout_costs", "stale or unknown iteration", f"{RUN}/1")]


def test_a_closed_iteration_asked_again_gets_its_costs_again():
    """A restarted learner (resume) publishes the rollouts of an iteration closed already."""
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0), now=0.0)
    m = matrix()
    p.on_costs(costs(0, 0, m), now=0.1)
    again = p.on_rollouts(rollouts(0), now=0.2)
    assert len(again) == 1 and isinstance(again[0], SendIterationCosts)
    np.testing.assert_array_equal(again[0].costs, m)
    assert p.on_ready(ready(0), now=0.3) == []  # an idle executor repeating itself: nothing to do


def test_early_messages_are_replayed_when_their_iteration_opens():
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0), now=0.0)
    m = matrix()
    assert p.on_costs(costs(1, 0, m), now=0.1) == []  # iteration 1's costs before its rollouts
    assert p.on_ready(ready(1), now=0.1) == []
    out = p.on_rollouts(rollouts(1), now=0.2)
    sent = of(SendIterationCosts, out)
    assert len(sent) == 1 and sent[0].iteration == 1
    np.testing.assert_array_equal(sent[0].costs, m)
    assert len(p.early) == 0


def test_early_messages_are_bounded_and_discarded_when_never_opened():
    early = EarlyMessages(iterations=2, per_iteration=3)
    assert all(early.keep(("r", 5), ("costs", i, None)) for i in range(3))
    assert not early.keep(("r", 5), ("costs", 3, None))  # per iteration
    assert early.keep(("r", 6), ("costs", 0, None))
    assert not early.keep(("r", 7), ("costs", 0, None))  # iterations
    assert early.release("r", 6) == [("costs", 0, None)]
    assert len(early) == 0  # iteration 5 will never open
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0), now=0.0)
    for u in (1, 2, 3, 4):
        assert p.on_costs(costs(u, 0, matrix(1)), now=0.1) == []
    assert of(Drop, p.on_costs(costs(5, 0, matrix(1)), now=0.1))[0].reason == "stale or unknown iteration"


def test_free_executors_get_their_batch_or_a_share_first_come_first_served():
    connected = {"n": 2}
    p = CoordinatorProtocol(n_connected=lambda: connected["n"])
    p.on_rollouts(rollouts(0, k=10), now=0.0)
    first = of(RequestRollouts, p.on_ready(ready(0, "a"), now=0.0))
    assert [(r.executor, r.rollouts) for r in first] == [("a", [0, 1, 2])]  # ⌈10/4⌉ of 2 executors
    second = of(RequestRollouts, p.on_ready(ready(0, "b", batch=2), now=0.0))
    assert [(r.executor, r.rollouts) for r in second] == [("b", [3, 4])]
    connected["n"] = 1  # b is still active in this iteration: two executors share
    again = of(RequestRollouts, p.on_ready(ready(0, "a"), now=1.0))  # a measured: 3 rollouts/s
    assert [(r.executor, r.rollouts) for r in again] == [("a", [5, 6])]  # ⌈5·3/(2·(3 + 3))⌉
    assert p.shares.totals() == {"a": 5, "b": 2}


def test_missing_rollouts_are_handed_out_again_after_the_retry_timeout():
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, k=4), now=0.0)
    p.on_ready(ready(0, "dead"), now=0.0)  # takes all four, then dies
    p.on_costs(costs(0, 0, matrix(1)), now=0.5)
    assert p.on_timer(now=2.4, retry_timeout=2.0) == []  # 1.9 s since the last progress
    p.on_ready(ready(0, "alive"), now=2.45)  # nothing left to hand out yet: it waits
    out = p.on_timer(now=2.6, retry_timeout=2.0)
    assert of(RetryNotice, out) == [RetryNotice(0, 3, ("alive",))]
    # its share of the three: ⌈3/(2·2)⌉, the dead one still counting as active in this iteration
    assert [(r.executor, r.rollouts) for r in of(RequestRollouts, out)] == [("alive", [1])]
    assert p.open.unassigned == [2, 3]
    assert p.on_timer(now=3.0, retry_timeout=2.0) == []  # the retry counts as progress
    p.on_costs(costs(0, 1, matrix(1)), now=3.1)
    assert [r.rollouts for r in of(RequestRollouts, p.on_ready(ready(0, "alive"), now=3.2))] == [[2]]
    p.on_costs(costs(0, 2, matrix(2)), now=3.3)
    assert p.open.closed and p.on_timer(now=9.0, retry_timeout=2.0) == []


def test_learned_trajectories_go_out_in_order_once_costs_and_trajectory_are_in():
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, k=2), now=0.0)
    traj0, data0 = trajectory(0)
    assert p.on_trajectory(traj0, data0, now=0.0) == []  # rollout 0's costs not in yet
    m = matrix(2)
    out = p.on_costs(costs(0, 0, m), now=0.1)
    learned = of(PublishLearned, out)
    assert learned == [PublishLearned(RUN, 0, data0, float(m[0].sum()))]
    assert out.index(learned[0]) > out.index(of(SendIterationCosts, out)[0])  # the costs go first
    assert p.on_trajectory(traj0, data0, now=0.2) == []  # once only
    bad, bad_data = trajectory(0, rollout=1)
    assert of(Drop, p.on_trajectory(bad, bad_data, now=0.2))[0].reason == "not rollout 0"


def test_a_late_learned_trajectory_holds_newer_ones_back_then_is_given_up():
    seq = LearnedSequencer(wait=LEARNED_WAIT)
    seq.start_at(0)
    its = []
    for u in range(3):
        it = Iteration(RUN, u, 1, now=float(u))
        it.costs, it.have[:] = np.full((1, N), float(u)), True
        it.trajectory = f"t{u}".encode()
        its.append(it)
    seq.offer(its[1])
    seq.offer(its[2])
    assert seq.due(now=2.0) == [] and seq.waiting == [1, 2]  # iteration 0 late
    assert [p.iteration for p in seq.due(now=1.0 + LEARNED_WAIT + 0.01)] == [1, 2]  # 0 given up
    assert seq.last == 2 and seq.waiting == []


def test_a_resumed_run_starts_the_sequence_at_its_first_iteration():
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(7, k=1), now=0.0)
    traj, data = trajectory(7)
    p.on_trajectory(traj, data, now=0.0)
    assert [a.iteration for a in of(PublishLearned, p.on_costs(costs(7, 0, matrix(1)), now=0.1))] == [7]


def test_stop_gives_up_the_gaps():
    p = CoordinatorProtocol()
    for u in (0, 1, 2):
        p.on_rollouts(rollouts(u, k=1), now=0.0)
        if u != 1:  # iteration 1's trajectory never comes
            traj, data = trajectory(u)
            p.on_trajectory(traj, data, now=0.0)
        out = p.on_costs(costs(u, 0, matrix(1)), now=0.0)
        assert [a.iteration for a in of(PublishLearned, out)] == ([0] if u == 0 else [])
    assert [a.iteration for a in p.on_timer(now=1.0, retry_timeout=2.0)] == []  # within LEARNED_WAIT
    assert [a.iteration for a in p.on_stop(now=1.0)] == [2]


def test_a_trajectory_that_comes_after_the_next_iteration_opened_is_still_published_first():
    """Topics are not ordered with each other: iteration 0's noiseless trajectory may arrive after its
    costs closed it and iteration 1 opened.  It still goes out, before iteration 1's."""
    p = CoordinatorProtocol()
    p.on_rollouts(rollouts(0, k=1), now=0.0)
    assert of(PublishLearned, p.on_costs(costs(0, 0, matrix(1)), now=0.0)) == []
    p.on_rollouts(rollouts(1, k=1), now=0.1)
    traj1, data1 = trajectory(1)
    p.on_trajectory(traj1, data1, now=0.1)
    assert of(PublishLearned, p.on_costs(costs(1, 0, matrix(1)), now=0.2)) == []  # 1 waits for 0
    traj0, data0 = trajectory(0)
    assert [a.iteration for a in p.on_trajectory(traj0, data0, now=0.3)] == [0, 1]
