"""Post-analysis of run recordings (pi2_analysis), reading them: ``load_run`` gives back what was
written (bit for bit, the in-process experiment's numbers), and incomplete and damaged files (an
interrupted run, a crashed recorder's file and its recovered copy, a run without progress, files that
are not recordings, repeated and foreign messages) are read or refused with the reason.  A
paper-sized recording (1000 updates, slow) is read, summarised and drawn; its time is printed, not
asserted.

Recordings are synthetic but exact (test/tools/make_recording.py; the shared ones come from
analysis_helpers.py).  Tables: test_analysis_tables.py; plots: test_analysis_plots.py; the script:
test_analysis_script.py; robot time: test_analysis_robot_time.py.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import analysis_helpers
import numpy as np
import pytest
from analysis_helpers import K, U
from analysis_helpers import check_png as _check_png

import pi2_analysis as an
from pi2_learner.experiment import run_experiment
from pi2_msgs_py import topics as t
from pi2_msgs_py.report_msgs import encode_progress
from pi2_msgs_py.trajectories import encode_trajectory
from pi2_recording import BagWriter, recover

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
from make_recording import TASKS, make_foreign, make_recording  # noqa: E402

# the shared recordings (module fixtures), bound here for pytest to find
rec_dir, discrete, rhythmic, interrupted = (
    analysis_helpers.rec_dir,
    analysis_helpers.discrete,
    analysis_helpers.rhythmic,
    analysis_helpers.interrupted,
)


# --------------------------------------------------------------------------------------------------
# load_run


def test_load_run_gives_what_was_written(discrete):
    run = an.load_run(discrete.path)
    assert run.run_id == "disc-run" and run.variant == "pibb-cma" and run.seed == 3
    assert run.config == discrete.config
    assert run.task.to_params() == discrete.task.to_params()
    np.testing.assert_array_equal(run.iterations, np.arange(U + 1))
    np.testing.assert_array_equal(run.costs, discrete.costs)  # bitwise: float64 round trip
    np.testing.assert_array_equal(run.exploration, discrete.exploration)
    np.testing.assert_array_equal(run.best_rollout_cost, discrete.best_rollout_cost)
    assert run.complete and run.end == "completed" and run.state == "done" and run.finalized
    assert run.updates_planned == U and run.updates_done == U and run.has_final
    assert run.notes == []
    assert run.started_at and run.ended_at
    assert set(run.metadata) >= {"pi2_run", "parameters:/learner"}
    assert run.parameters["/learner"]["updates"] == U and run.parameters["/learner"]["variant"] == "pibb-cma"
    assert run.topics["progress"] == "/progress"
    last = run.learned_trajectory()
    assert last.iteration == U and last.rollout == 0 and last.run == "disc-run"
    np.testing.assert_array_equal(last.positions, discrete.positions[U])
    np.testing.assert_allclose(last.times, discrete.task.dmp.times, rtol=0, atol=1e-9)  # ns resolution
    np.testing.assert_array_equal(run.learned_trajectory(0).positions, discrete.positions[0])
    assert run.trajectory_iterations == list(range(U + 1))
    with pytest.raises(LookupError, match="iteration 999"):
        run.learned_trajectory(999)


def test_optimum_is_exact_and_cached(discrete):
    from dmp_executor.optimum import exact_optimum

    run = an.load_run(discrete.path)
    assert run.optimum == exact_optimum(discrete.task).cost
    assert run.optimum is run.optimum  # cached_property: computed once
    assert np.all(run.costs >= run.optimum * (1 - 1e-9))


def test_namespaced_topics_and_rollout_trajectories(rhythmic):
    run = an.load_run(rhythmic.path)
    assert run.topics["progress"] == "/exp1/progress"
    assert run.topics["learned_trajectory"] == "/exp1/learned_trajectory"
    np.testing.assert_array_equal(run.costs, rhythmic.costs)
    np.testing.assert_array_equal(run.exploration, rhythmic.exploration)
    assert run.complete and run.variant == "pi2" and run.task.kind == "rhythmic"
    np.testing.assert_array_equal(run.learned_trajectory().positions, rhythmic.positions[U])


def test_same_numbers_as_the_in_process_experiment(discrete):
    """The recording of the in-process loop equals run_experiment's result (same seed)."""
    res = run_experiment(discrete.task, "pibb-cma", seed=3, updates=U, n_rollouts=K, lambda_init=100.0)
    run = an.load_run(discrete.path)
    np.testing.assert_array_equal(run.costs, res.costs)
    np.testing.assert_array_equal(run.exploration, res.exploration)
    np.testing.assert_array_equal(run.best_rollout_cost[:-1], res.best_rollout_cost)
    row = an.summary([run])[0]
    assert row["via_point_distance"] == pytest.approx(res.constraints["via_point_distance"], rel=1e-12)
    assert row["converged_at"] == res.convergence["converged_at"]
    assert row["within_5pct_at"] == res.convergence["within_5pct_at"]
    assert row["optimum"] == res.optimum


# --------------------------------------------------------------------------------------------------
# incomplete and damaged files


def test_interrupted_run_is_reported_incomplete(interrupted, tmp_path):
    run = an.load_run(interrupted.path)
    assert not run.complete and run.end == "interrupted" and run.state == "interrupted"
    assert run.updates_done == 8 and not run.has_final
    np.testing.assert_array_equal(run.costs, interrupted.costs)
    assert any("incomplete" in n for n in run.notes)
    (row,) = an.summary([run])
    assert row["complete"] is False and row["updates"] == 8 and row["planned"] == U
    assert row["final_cost"] == interrupted.costs[-1]
    assert row["via_point_distance"] == pytest.approx(interrupted.final_constraints["via_point_distance"])
    assert run.learned_trajectory().iteration == 7
    _check_png(an.plot_costs([run], tmp_path / "c.png"))


@pytest.mark.parametrize("stop_after", [12, None])
def test_crashed_recorder_file(stop_after, rec_dir, tmp_path):
    """No footer, no final metadata (a SIGKILLed recorder): read by scanning, reported incomplete;
    the recovered copy reads the same."""
    exp = make_recording(
        rec_dir / f"crash_{stop_after}.mcap",
        task="discrete_2d",
        variant="pi2-cma",
        updates=U,
        n_rollouts=K,
        seed=6,
        run_id="crash-run",
        stop_after=stop_after,
        crash=True,
        chunk_size=4096,
    )
    run = an.load_run(exp.path)
    assert not run.finalized and run.end is None and not run.complete
    n = len(run.costs)
    assert 0 < n <= len(exp.costs)
    np.testing.assert_array_equal(run.costs, exp.costs[:n])
    assert any("no footer" in x for x in run.notes) and any("no end" in x for x in run.notes)
    (row,) = an.summary([run])
    assert row["complete"] is False and row["end"] is None
    fixed = tmp_path / "recovered.mcap"
    recover(exp.path, fixed)
    again = an.load_run(fixed)
    assert again.finalized and again.end is None and not again.complete
    np.testing.assert_array_equal(again.costs, run.costs)
    assert stop_after is not None or again.has_final  # all iterations, still incomplete: no end


def test_run_without_any_progress(tmp_path):
    """Stopped before the first iteration closed: loads, empty curves, summary has no numbers."""
    exp = make_recording(tmp_path / "empty.mcap", updates=5, n_rollouts=K, stop_after=0)
    run = an.load_run(exp.path)
    assert run.costs.size == 0 and not run.complete
    (row,) = an.summary([run])
    assert row["initial_cost"] is None and row["converged_at"] is None and row["via_point_distance"] is None
    _check_png(an.plot_costs([run], tmp_path / "c.png"), min_bytes=5_000)


def test_not_a_recording(tmp_path):
    foreign = make_foreign(tmp_path / "foreign.mcap")
    with pytest.raises(an.RecordingError, match="not a recording of a pi2 run.*(/chatter|/camera)"):
        an.load_run(foreign)
    text = tmp_path / "notes.mcap"
    text.write_text("hello\n")
    with pytest.raises(an.RecordingError, match="not an MCAP file"):
        an.load_run(text)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(an.RecordingError, match="not an MCAP file"):
        an.load_run(empty)
    with pytest.raises(FileNotFoundError):
        an.load_run(tmp_path / "missing.mcap")
    with pytest.raises(an.RecordingError, match="not a file"):
        an.load_run(tmp_path)


def test_recording_without_configuration(tmp_path):
    path = tmp_path / "noconfig.mcap"
    with BagWriter(path) as bag:
        bag.add_topic("/progress", t.FLOAT64_MULTIARRAY)
        bag.write(
            "/progress",
            encode_progress(run="r", iteration=0, cost=1.0, exploration=1.0, best_cost=1.0),
            log_time_ns=1,
        )
    with pytest.raises(an.RecordingError, match="configuration is missing"):
        an.load_run(path)


def test_repeated_and_foreign_messages(tmp_path):
    """A latched message recorded twice counts once (the last); messages of another run are ignored."""
    tk_params = TASKS["discrete_2d"]
    from dmp_executor.task import Task

    tk = Task.from_params(tk_params)
    config = {"variant": "pibb", "task": tk.to_params(), "updates": 2, "seed": 0, "run_id": "mine"}
    path = tmp_path / "dup.mcap"
    with BagWriter(path) as bag:
        for tp in (t.PROGRESS, t.RUN_STATUS, t.LEARNED_TRAJECTORY):
            bag.add_topic(tp.name, tp.type_name)
        bag.add_metadata("pi2_run", {"run_id": "mine", "config": json.dumps(config), "end": "completed"})
        n = 0
        for run, u, cost in [("mine", 0, 3.0), ("other", 0, 9.0), ("mine", 1, 2.0), ("mine", 1, 2.5), ("mine", 2, 2.2)]:
            n += 1
            bag.write(
                "progress",
                encode_progress(run=run, iteration=u, cost=cost, exploration=1.0, best_cost=cost),
                log_time_ns=n,
            )
        r, cst = tk.evaluate(np.zeros((1, tk.n_params)))
        for _ in range(2):
            n += 1
            bag.write(
                "learned_trajectory",
                encode_trajectory(
                    run="mine",
                    iteration=2,
                    rollout=0,
                    stamp_ns=0,
                    joint_names=tk.joint_names,
                    times=tk.dmp.times,
                    positions=r.positions[0],
                ),
                log_time_ns=n,
            )
    run = an.load_run(path)
    np.testing.assert_array_equal(run.iterations, [0, 1, 2])
    np.testing.assert_array_equal(run.costs, [3.0, 2.5, 2.2])
    assert run.complete and any("other runs" in x for x in run.notes)
    assert run.trajectory_iterations == [2]


# --------------------------------------------------------------------------------------------------
# a paper-sized run: 1000 updates, K = 100, 3 DOF


@pytest.mark.slow
def test_1000_update_recording(tmp_path_factory, capsys):
    """Reading + summarising + drawing a 1000-update recording (K=100, N=100, P=30, trajectories,
    rollout_costs too). The time is printed, not asserted."""
    d = tmp_path_factory.mktemp("big")
    t0 = time.perf_counter()
    exp = make_recording(
        d / "big.mcap", task="discrete_3d", variant="pibb", updates=1000, n_rollouts=100, seed=1, run_id="big"
    )
    made = time.perf_counter() - t0
    size = exp.path.stat().st_size
    out = d / "out"
    t0 = time.perf_counter()
    run = an.load_run(exp.path)
    t_load = time.perf_counter() - t0
    rows = an.summary([run])
    an.to_markdown(rows)
    an.to_csv(rows, out / "summary.csv")
    an.to_csv(an.per_update_table(run), out / "big_updates.csv")
    t_tables = time.perf_counter() - t0
    an.plot_costs([run], out / "costs.png")
    an.plot_exploration([run], out / "exploration.png")
    an.plot_trajectory(run, out / "big_trajectory.png")
    total = time.perf_counter() - t0
    np.testing.assert_array_equal(run.costs, exp.costs)
    assert run.complete and len(run.costs) == 1001 and rows[0]["final_over_optimum"] >= 1 - 1e-9
    for png in out.glob("*.png"):
        _check_png(png)
    with capsys.disabled():
        print(
            f"\n[1000-update recording: {size / 1e6:.0f} MB, {exp.messages} messages, written in {made:.1f} s] "
            f"load_run {t_load:.2f} s, + summary/tables {t_tables:.2f} s, + 3 plots {total:.2f} s total"
        )
