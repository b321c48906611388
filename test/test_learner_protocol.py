"""The learner node's protocol without DDS (pi2_learner.learner_protocol): a run driven through it
equals the plain loop bit for bit, its messages and log lines, the drops, the stall warning, a run
failed by another node or by the start gate, the result file and the start refusals."""

from __future__ import annotations

import json

import core_helpers as H
import numpy as np
import pytest

from pi2_learner.coordination import Drop
from pi2_learner.learner_protocol import (
    LINGER,
    STALL_WARNING,
    LearnerProtocol,
    Linger,
    Log,
    Publish,
    ResultFile,
    Started,
    StartRefused,
    converged_text,
)
from pi2_learner.learning_run import LearningRun
from pi2_learner.start_gate import StartGate
from pi2_learner.variants import DEFAULT_LAMBDA_INIT
from pi2_msgs_py import topics as t
from pi2_msgs_py.iteration_msgs import IterationCosts, decode_rollouts
from pi2_msgs_py.report_msgs import decode_progress
from pi2_msgs_py.run_status import decode_status

U, K = 4, 6


def _run(variant="pibb-cma"):
    task = H.cached_task("discrete_2d")
    return LearningRun(
        task, variant, updates=U, options={"n_rollouts": K, "lambda_init": DEFAULT_LAMBDA_INIT, "seed": 0}, run_id="r1"
    )


def _protocol(run, *, result=None, expected=1, now=0.0, dropped=None):
    gate = StartGate(expected=expected, watchers=0, start_timeout=0.0, now=now)
    return LearnerProtocol(
        run,
        gate,
        progress_every=1,
        progress_seconds=0.0,
        checkpoint="",
        result=result,
        dropped=dropped or (lambda: {}),
        now=now,
    )


def _published(actions, topic):
    return [a.data for a in actions if isinstance(a, Publish) and a.topic is topic]


def _start(proto, now=1.0):
    return proto.on_gate(subscribers=1, coordinators=1, watchers=0, now=now)


def test_a_run_through_the_protocol_equals_the_plain_loop_bit_for_bit(tmp_path):
    run = _run()
    result = ResultFile(str(tmp_path / "r.json"))
    result.reserve(False)
    proto = _protocol(run, result=result)
    assert not any(isinstance(a, Started) for a in proto.on_gate(subscribers=0, coordinators=1, watchers=0, now=0.5))
    actions = _start(proto)
    assert isinstance(actions[0], Started)
    assert decode_status(_published(actions, t.RUN_STATUS)[0])["state"] == "running"
    now = 2.0
    while True:
        (data,) = _published(actions, t.ROLLOUTS)
        msg = decode_rollouts(data)
        _, costs = run.task.evaluate(msg.samples)
        actions = proto.on_costs(IterationCosts(msg.run, msg.iteration, costs), now=now)
        assert len(_published(actions, t.PROGRESS)) == 1
        if any(isinstance(a, Linger) for a in actions):
            break
        now += 1.0
    ref = H.learning_loop(run.task, "pibb-cma", updates=U, n_rollouts=K, lambda_init=DEFAULT_LAMBDA_INIT, seed=0)
    np.testing.assert_array_equal(run.costs, ref["costs"])
    assert decode_progress(_published(actions, t.PROGRESS)[0]).cost == run.costs[-1]
    (done,) = [a.text for a in actions if isinstance(a, Log)]
    assert done.startswith(f"run {run.run_id} done: {U} updates in ") and "dropped messages: 0" in done
    assert decode_status(_published(actions, t.RUN_STATUS)[0])["state"] == "done"
    record = json.loads((tmp_path / "r.json").read_text())["runs"][0]
    assert record["costs"] == run.costs and record["run_id"] == run.run_id and record["dropped"] == {}
    assert not proto.finished and proto.failure is None
    proto.end()
    assert proto.finished and proto.exit_code == 0
    assert proto.fail("late") == []  # over: nothing fails it any more
    result.remove_if_unwritten()
    assert (tmp_path / "r.json").exists()


def test_costs_that_are_not_the_open_iterations_are_dropped():
    run = _run()
    proto = _protocol(run)
    _start(proto)
    n = run.task.n_steps
    name = t.ITERATION_COSTS.name
    assert proto.on_costs(IterationCosts("other", 0, np.ones((K, n))), now=2.0) == [Drop(name, "unknown run", "other")]
    stale = proto.on_costs(IterationCosts(run.run_id, 3, np.ones((K, n))), now=2.0)
    assert stale == [Drop(name, "stale or unknown iteration", f"{run.run_id}/3, open: {run.run_id}/0")]
    assert proto.on_costs(IterationCosts(run.run_id, 0, np.ones((K - 1, n))), now=2.0) == [
        Drop(name, "wrong number of rollouts")
    ]
    bad = np.ones((K, n))
    bad[0, 0] = np.nan
    (drop,) = proto.on_costs(IterationCosts(run.run_id, 0, bad), now=2.0)
    assert drop.reason == "invalid costs" and run.completed_updates == 0


def test_the_stall_warning_every_ten_seconds():
    run = _run()
    proto = _protocol(run)
    _start(proto, now=0.0)
    assert proto.on_timer(subscribers=2, now=STALL_WARNING - 1) == []
    (warn,) = proto.on_timer(subscribers=2, now=STALL_WARNING + 1)
    assert warn == Log(
        "warning",
        f"iteration 0: no costs for 11 s; waiting (2 subscriber(s) of '{t.ROLLOUTS.name}': is an executor running?)",
    )
    assert proto.on_timer(subscribers=2, now=STALL_WARNING + 5) == []
    assert len(proto.on_timer(subscribers=2, now=2 * STALL_WARNING + 2)) == 1


def test_a_run_failed_by_another_node_ends_once_with_exit_1():
    run = _run()
    proto = _protocol(run)
    _start(proto)
    assert proto.on_status({"run": run.run_id, "state": "failed", "by": "learner"}) == []
    assert proto.on_status({"run": "other", "state": "failed", "by": "coordinator"}) == []
    actions = proto.on_status({"run": run.run_id, "state": "failed", "by": "coordinator", "reason": "stalled"})
    assert isinstance(actions[0], Linger)
    status = decode_status(_published(actions, t.RUN_STATUS)[0])
    assert (status["state"], status["reason"]) == ("failed", "coordinator: stalled")
    assert proto.failure == f"run {run.run_id} failed: coordinator: stalled" and proto.exit_code == 1
    assert proto.on_status({"run": run.run_id, "state": "failed", "by": "executor"}) == []
    n = run.task.n_steps
    assert proto.on_costs(IterationCosts(run.run_id, 0, np.ones((K, n))), now=3.0) == []


def test_the_start_gate_failure_fails_the_run():
    run = _run()
    gate = StartGate(expected=1, watchers=1, start_timeout=0.0, watcher_timeout=5.0, now=0.0)
    proto = LearnerProtocol(
        run, gate, progress_every=1, progress_seconds=0.0, checkpoint="", result=None, dropped=dict, now=0.0
    )
    actions = proto.on_gate(subscribers=1, coordinators=0, watchers=0, now=6.0)
    assert isinstance(actions[0], Linger) and "the run cannot start" in proto.failure


def test_the_result_file_is_reserved_exclusively_and_removed_unwritten(tmp_path):
    path = tmp_path / "r.json"
    first = ResultFile(str(path))
    first.reserve(False)
    with pytest.raises(StartRefused, match="exists already \\(overwrite:=true replaces it\\)"):
        ResultFile(str(path)).reserve(False)
    ResultFile(str(path)).reserve(True)
    first.remove_if_unwritten()
    assert not path.exists()
    with pytest.raises(StartRefused, match="cannot create"):
        ResultFile(str(tmp_path / "no" / "r.json")).reserve(False)


def test_converged_text_and_linger():
    assert converged_text(40) == "converged at update 40"
    assert converged_text(None).startswith("not converged")
    assert LINGER == 0.5
