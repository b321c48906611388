"""The recorder's bookkeeping without DDS (pi2_recording.session): which run it records, its state,
the per-step costs decision, stop_when_done's timing, the run metadata and the path refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pi2_msgs_py import topics as t
from pi2_msgs_py.iteration_msgs import encode_rollouts
from pi2_msgs_py.run_status import PER_STEP_COSTS, encode_status
from pi2_recording import format as fmt
from pi2_recording.session import DONE_LINGER, PathRefused, RecordingSession, open_bag, unmatched_topics


def status(run: str, state: str, **extra) -> bytes:
    return encode_status({"run": run, "state": state, **extra})


def session(run_id: str = "", *, intermediate: bool = False, stop: bool = True) -> RecordingSession:
    return RecordingSession(
        run_id, intermediate, stop, started_at="2026-01-01T00:00:00.000+00:00", versions={"numpy": "2"}
    )


def test_states_and_the_failure_is_final():
    s = session()
    assert s.state == "waiting" and s.run_id == ""
    assert s.on_status(status("r1", "waiting", config={"a": 1}), now=0.0) is True  # config first: rewrite
    assert s.on_status(status("r1", "running", config={"a": 1}), now=1.0) is False
    assert (s.run_id, s.state, s.config) == ("r1", "running", {"a": 1})
    s.on_status(status("r1", "failed", reason="coordinator: stalled"), now=2.0)
    s.on_status(status("r1", "failed", reason="later"), now=3.0)
    assert (s.state, s.failure, s.done_at) == ("failed", "coordinator: stalled", 2.0)


def test_other_runs_and_ends_before_the_run_are_ignored():
    s = session()
    s.on_status(status("old", "done"), now=0.0)  # a latched end of an earlier run
    assert s.run_id == "" and s.state == "waiting"
    s = session("r1")
    s.on_status(status("r2", "running"), now=0.0)
    assert s.state == "waiting"
    assert s.on_status(b"garbage", now=0.0) is False


def test_totals_only_for_a_black_box_variant_without_record_intermediate():
    s = session()
    assert not s.totals_only()  # unknown: per-step costs kept
    s.on_status(status("r1", "running", config={}, **{PER_STEP_COSTS: False}), now=0.0)
    assert s.totals_only()
    s = session(intermediate=True)
    s.on_status(status("r1", "running", config={}, **{PER_STEP_COSTS: False}), now=0.0)
    assert not s.totals_only()
    s = session()
    s.on_status(status("r1", "running", config={}, **{PER_STEP_COSTS: True}), now=0.0)
    assert not s.totals_only()


def test_finish_due_once_after_the_linger_only_with_stop_when_done():
    s = session()
    assert not s.finish_due(now=100.0)
    s.on_status(status("r1", "running"), now=0.0)
    s.on_status(status("r1", "done"), now=10.0)
    assert not s.finish_due(now=10.0 + DONE_LINGER)
    assert s.finish_due(now=10.0 + DONE_LINGER + 0.01)
    assert not s.finish_due(now=20.0)  # once
    s = session(stop=False)
    s.on_status(status("r1", "running"), now=0.0)
    s.on_status(status("r1", "done"), now=1.0)
    assert not s.finish_due(now=100.0)


def test_offer_adopts_the_run_of_rollouts_and_names_another_run_once():
    s = session()
    costs = (t.RUN_STATUS.name, status("old", "done"), 1)
    assert s.offer(t.RUN_STATUS, costs) == ([], None)  # waits: the run is not known
    r1 = (t.ROLLOUTS.name, encode_rollouts(run="r1", iteration=0, samples=np.zeros((2, 3))), 2)
    kept, other = s.offer(t.ROLLOUTS, r1)
    assert kept == [r1] and other == "old" and s.runs.others["old"] == 1  # the pending one of another run
    r2 = (t.ROLLOUTS.name, encode_rollouts(run="r2", iteration=0, samples=np.zeros((2, 3))), 3)
    assert s.offer(t.ROLLOUTS, r2) == ([], "r2")
    assert s.offer(t.ROLLOUTS, r2) == ([], None)


def test_run_metadata_and_summary():
    s = session()
    s.on_status(status("r1", "running", config={"k": 2}), now=0.0)
    m = s.run_metadata(["/a"])
    assert m == {
        "run_id": "r1",
        "config": json.dumps({"k": 2}),
        "started_at": "2026-01-01T00:00:00.000+00:00",
        "versions": json.dumps({"numpy": "2"}),
        "recorded_topics": json.dumps(["/a"]),
    }
    s.on_status(status("r1", "failed", reason="x"), now=1.0)
    final = s.run_metadata([], ended_at="later")
    assert (final["ended_at"], final["end"], final["failure"], final["other_runs"]) == ("later", "failed", "x", "{}")
    assert s.summary(5, "f.mcap") == "recorded 5 messages to f.mcap (run r1, failed)"


def test_unmatched_topics_waits_for_robot_topics_only_if_asked():
    robot = next(iter(fmt.ROBOT_EXECUTOR_TOPICS))
    counts = [(t.ITERATION_COSTS, 0), (robot, 0), (t.PROGRESS, 1)]
    assert unmatched_topics(counts, wait_for_executed=False) == [t.ITERATION_COSTS.name]
    assert unmatched_topics(counts, wait_for_executed=True) == [t.ITERATION_COSTS.name, robot.name]


def test_open_bag_refuses_a_taken_path(tmp_path):
    path = tmp_path / "sub" / "run.mcap"
    open_bag(path, compression="zstd", chunk_size=1024, overwrite=False).close()
    with pytest.raises(PathRefused, match="exists already; another name, or overwrite:=true"):
        open_bag(path, compression="zstd", chunk_size=1024, overwrite=False)
    open_bag(path, compression="zstd", chunk_size=1024, overwrite=True).close()
