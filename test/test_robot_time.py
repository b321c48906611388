"""Robot time, without DDS: the robot_time message, the ledger's sums (closed forms, any arrival
order), a learning run's result and checkpoint with it, and the reference without J*."""

from __future__ import annotations

import random
import re

import core_helpers as H
import numpy as np
import pytest

from pi2_learner.convergence import REFERENCE_BEST, REFERENCE_OPTIMUM, reference
from pi2_learner.learning_run import LearningRun
from pi2_learner.robot_time import RobotTimeLedger
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.report_msgs import decode_robot_time, encode_robot_time
from pi2_msgs_py.run_status import run_of
from pi2_msgs_py.work_msgs import encode_executor_ready


def test_the_robot_time_message_round_trips_and_refuses_bad_values():
    data = encode_robot_time(run="r1", iteration=4, rollout=7, executor="arm1", reset=0.25, movement=1.01, measured=1)
    m = decode_robot_time(data)
    assert (m.run, m.iteration, m.rollout, m.executor) == ("r1", 4, 7, "arm1")
    assert (m.reset, m.movement, m.measured, m.seconds) == (0.25, 1.01, True, 0.25 + 1.01)
    assert run_of("std_msgs/msg/Float64MultiArray", data) == "r1"
    with pytest.raises(MessageError, match=">= 0"):
        encode_robot_time(run="r1", iteration=0, rollout=0, executor="a", reset=-1.0, movement=0.0, measured=True)
    with pytest.raises(MessageError, match="non-finite"):
        encode_robot_time(run="r1", iteration=0, rollout=0, executor="a", reset=np.nan, movement=0.0, measured=1)
    with pytest.raises(MessageError, match="executor"):
        encode_robot_time(run="r1", iteration=0, rollout=0, executor="a b", reset=0.0, movement=0.0, measured=1)
    bad = encode_executor_ready(run="r1", iteration=0, executor="a")  # another layout
    with pytest.raises(MessageError):
        decode_robot_time(bad)


def _rows(iterations: int, k: int):
    """(iteration, rollout, seconds, robot): rollout k of iteration i takes 1 + i/8 + k/64 s (exact in
    binary) on robot k % 2."""
    return [(i, r, 1 + i / 8 + r / 64, f"arm{r % 2}") for i in range(iterations) for r in range(k)]


def test_the_ledger_sums_in_closed_form_whatever_the_order():
    k, u = 4, 3
    rows = _rows(u, k) + [(u, 0, 2.5, "arm0")]  # iteration U: the mean alone
    a, b = RobotTimeLedger(), RobotTimeLedger()
    for row in rows:
        a.add(*row)
    shuffled = rows[:]
    random.Random(3).shuffle(shuffled)
    for row in shuffled:
        b.add(*row)
    per_iteration = [sum(1 + i / 8 + r / 64 for r in range(k)) for i in range(u)]
    # at(u): every execution of iterations < u, then iteration u's rollout 0
    want = [sum(per_iteration[:v]) + (1 + v / 8 if v < u else 2.5) for v in range(u + 1)]
    assert a.curve(u + 1) == want and b.curve(u + 1) == want
    assert [a.at(v) for v in range(u + 1)] == want and a.at(None) is None
    assert a.total == b.total == sum(per_iteration) + 2.5
    arm1 = sum(1 + i / 8 + r / 64 for i in range(u) for r in range(1, k, 2))
    assert a.by_robot == {"arm0": a.total - arm1, "arm1": arm1}
    assert a.executions == len(rows) and bool(a) and not RobotTimeLedger()
    with pytest.raises(ValueError, match="finite"):
        a.add(0, 0, float("inf"))
    again = RobotTimeLedger.from_state(a.state_dict())
    assert again.curve(u + 1) == want and again.total == a.total and again.by_robot == a.by_robot


def _learn(run: LearningRun, rows: bool, until: int | None = None) -> None:
    task = run.task
    while not run.done and (until is None or run.completed_updates < until):
        samples = run.next_samples()
        _, costs = task.evaluate(samples)
        if rows:  # the robot executor's rows come before the iteration's costs
            for r in range(len(samples)):
                run.record_robot_time(run.iteration, r, 1.0 + (r == 0) / 4, "arm0")
        run.tell(costs)


def test_a_run_with_robot_time_gives_it_beside_the_rollouts_and_keeps_it_through_a_checkpoint(tmp_path):
    task = H.cached_task("discrete_2d")
    opts = {"n_rollouts": 5, "lambda_init": 100.0, "seed": 2}
    run = LearningRun(task, "pibb-cma", updates=20, options=opts)
    _learn(run, rows=True)
    res = run.result()
    conv = res.convergence
    # K rollouts of 1 s each (rollout 0: 1.25 s) per update, then the mean's 1.25 s
    assert res.robot_time == 20 * (5 + 0.25) + 1.25 and res.robot_time_by_robot == {"arm0": res.robot_time}
    assert res.cumulative_robot_time == [u * 5.25 + 1.25 for u in range(21)]
    w1 = conv["within_1pct_at"]
    assert conv["reference"] == REFERENCE_BEST and w1 is not None
    assert conv["robot_time_to_1pct"] == w1 * 5.25 + 1.25 and conv["rollouts_to_1pct"] == w1 * 5 + 1
    assert res.summary()["robot_time"] == res.robot_time
    # the costs are those of a run without robot time, bit for bit
    plain = LearningRun(task, "pibb-cma", updates=20, options=opts)
    _learn(plain, rows=False)
    assert plain.costs == run.costs and plain.result().robot_time is None
    # J* given: the model's costs are measured against it, a robot's against their own best
    j_star = 0.5 * min(run.costs)
    assert plain.result(optimum=j_star).convergence["reference"] == REFERENCE_OPTIMUM
    assert run.result(optimum=j_star).convergence["reference"] == REFERENCE_BEST
    assert "robot_time" not in plain.state_dict()  # a checkpoint without robot time is as before
    # resumed from a checkpoint: the same robot time
    first = LearningRun(task, "pibb-cma", updates=20, options=opts)
    _learn(first, rows=True, until=8)
    first.save_checkpoint(tmp_path / "ck.json")
    second = LearningRun(task, "pibb-cma", updates=20, options=opts)
    second.resume(tmp_path / "ck.json")
    _learn(second, rows=True)
    assert second.costs == run.costs and second.result().cumulative_robot_time == res.cumulative_robot_time
    # rows the run cannot place are refused, nothing recorded
    with pytest.raises(ValueError, match="not opened"):
        second.record_robot_time(99, 0, 1.0)
    with pytest.raises(ValueError, match="has 1 rollouts"):
        second.record_robot_time(20, 3, 1.0)


def test_the_reference_is_j_star_where_known_else_the_best_recorded_cost():
    assert reference([3.0, 2.0, 2.5], 1.5) == (1.5, REFERENCE_OPTIMUM)
    assert reference([3.0, 2.0, 2.5], None) == (2.0, REFERENCE_BEST)
    assert reference([], None) == (None, None)
    # a robot's measured costs: against their own best, even where the model's J* is known
    assert reference([3.0, 2.0, 2.5], 1.5, measured_on_robot=True) == (2.0, REFERENCE_BEST)


def test_the_summary_table_shows_robot_time_when_a_result_has_it():
    from pi2_learner.summary import summary_table

    base = {
        "task": "mine",
        "variant": "pibb-cma",
        "seed": 1,
        "n_rollouts": 10,
        "costs": [10.0, 5.0, 2.0, 1.005, 1.0],
        "wall_time": 1.0,
    }
    robot = {**base, "robot_time": 605.0, "cumulative_robot_time": [2.0, 22.0, 42.0, 62.0, 82.0]}
    head, plain_line = summary_table([base]).splitlines()
    assert "robot time" not in head and " best " in plain_line  # no J*: the best recorded cost
    assert " best " in summary_table([{**robot, "optimum": 0.5}]).splitlines()[1]  # measured: not J*
    assert " J* " in summary_table([{**base, "optimum": 0.5}]).splitlines()[1]
    head, line = summary_table([robot]).splitlines()
    assert head.split()[-4:] == ["robot", "time", "robot", "≤1%"]
    # within 1 % of the best (1.0) at update 3: 31 rollouts, 62 s of robot time; 605 s in all
    assert re.search(r" best +3 +3 +31 +1\.0s +10 min 05 s +1 min 02 s$", line), line
