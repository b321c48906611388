"""Analysis that survives (issue 12 §3): unreadable files skipped and listed, a resumed run recorded in
two files analysed as one run, plots that tell runs apart and say their units."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pi2_analysis as an
from pi2_learner.convergence import convergence
from pi2_msgs_py.report_msgs import decode_progress
from pi2_msgs_py.trajectories import decode_trajectory
from pi2_recording import BagWriter, iter_raw, read_metadata

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
from make_recording import make_foreign, make_recording  # noqa: E402

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "analyse_runs.py"
U, K = 30, 10


@pytest.fixture(scope="module")
def rec_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("survives")


@pytest.fixture(scope="module")
def whole(rec_dir):
    return make_recording(
        rec_dir / "whole.mcap", task="discrete_2d", variant="pibb", updates=U, n_rollouts=K, seed=2, run_id="res-run"
    )


def _tail(src: Path, dst: Path, first: int) -> Path:
    """The recording a resumed run writes into its second file: the same run from iteration ``first``
    on (its metadata, every message of the iterations from ``first``)."""
    keep_iteration = {"progress": decode_progress, "learned_trajectory": decode_trajectory}
    with BagWriter(dst) as bag:
        for topic, type_name, stamp, data in iter_raw(src):
            short = topic.rsplit("/", 1)[-1]
            if short in keep_iteration and keep_iteration[short](data).iteration < first:
                continue
            bag.add_topic(topic, type_name)
            bag.write(topic, data, log_time_ns=stamp)
        for name, values in read_metadata(src).items():
            if name != "rosbag2":
                bag.add_metadata(name, values)
    return dst


def test_a_resumed_run_in_two_files_is_one_run(whole, rec_dir):
    head = make_recording(
        rec_dir / "head.mcap",
        task="discrete_2d",
        variant="pibb",
        updates=U,
        n_rollouts=K,
        seed=2,
        run_id="res-run",
        stop_after=12,
    )  # interrupted after iteration 11
    tail = _tail(whole.path, rec_dir / "tail.mcap", first=9)  # resumed from the checkpoint of update 9
    runs, skipped = an.load_runs([tail, head.path])
    assert skipped == [] and len(runs) == 1
    (run,) = runs
    np.testing.assert_array_equal(run.iterations, np.arange(U + 1))
    np.testing.assert_array_equal(run.costs, whole.costs)  # bitwise: the same run
    np.testing.assert_array_equal(run.exploration, whole.exploration)
    assert run.complete and run.end == "completed" and run.parts == [head.path, tail]
    assert run.file == "head.mcap+tail.mcap"
    assert any("one run in 2 files" in n for n in run.notes)
    assert not any(n.startswith("incomplete") or "ended interrupted" in n for n in run.notes)
    (row,) = an.summary([run])
    (ref,) = an.summary([an.load_run(whole.path)])
    assert row["converged_at"] == ref["converged_at"] == convergence(whole.costs).update
    assert row["updates"] == U and row["file"] == "head.mcap+tail.mcap"
    assert row["via_point_distance"] == ref["via_point_distance"]
    alone = an.load_run(head.path)  # one part alone: an incomplete run
    assert not alone.complete and alone.updates_done < U


def test_analyse_runs_skips_unreadable_files_and_says_why(whole, tmp_path):
    foreign = make_foreign(tmp_path / "foreign.mcap")
    text = tmp_path / "broken.mcap"
    text.write_text("not mcap")
    out = tmp_path / "out"
    p = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            str(whole.path),
            str(foreign),
            str(text),
            str(tmp_path / "missing.mcap"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    assert "res-run" in p.stdout
    for name, reason in (
        ("foreign.mcap", "not a recording of a pi2 run"),
        ("broken.mcap", "not an MCAP file"),
        ("missing.mcap", "no such file"),
    ):
        assert f"skipped {tmp_path / name}: {reason}" in p.stderr
        assert f"{name}: {reason}" in (out / "summary.md").read_text()
    assert (out / "costs.png").is_file() and (out / "whole_updates.csv").is_file()
    p = subprocess.run(
        [sys.executable, str(SCRIPT), str(foreign), str(text), "--out", str(tmp_path / "none")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and "none of the 2 file(s) could be analysed" in p.stderr
    assert not (tmp_path / "none").exists()


def test_plots_tell_runs_apart_and_say_their_units(whole, rec_dir, monkeypatch, tmp_path):
    twin = make_recording(
        rec_dir / "twin.mcap", task="discrete_2d", variant="pibb", updates=U, n_rollouts=K, seed=2, run_id="twin-run"
    )  # the same task, variant and seed, another run
    figures = []
    monkeypatch.setattr(an.plots, "_save", lambda fig, path: figures.append(fig) or Path(path))
    runs = [an.load_run(whole.path), an.load_run(twin.path)]
    an.plot_costs(runs, tmp_path / "c.png")
    an.plot_exploration(runs, tmp_path / "e.png")
    an.plot_trajectory(runs[0], tmp_path / "t.png")
    costs_fig, expl_fig, traj_fig = figures
    (ax,) = [a for a in costs_fig.axes if a.get_visible()]
    labels = [ln.get_label() for ln in ax.get_lines() if ln.get_label().startswith("PI")]
    assert len(labels) == 2 and len(set(labels)) == 2
    assert any("run res-run" in lb for lb in labels) and any("run twin-run" in lb for lb in labels)
    for fig in (costs_fig, expl_fig):
        for a in (a for a in fig.axes if a.get_visible()):
            assert "(" in a.get_xlabel() and "units" in a.get_ylabel()
    task = runs[0].task
    for j, a in enumerate(traj_fig.axes):
        assert a.get_xlabel() in ("", "time (s)") and "(m or rad)" in a.get_ylabel()
        (goal,) = [ln for ln in a.get_lines() if ln.get_label().startswith("goal")]
        assert not goal.get_clip_on()  # at t = T, on the axis' edge: drawn whole
        legend = [tx.get_text() for tx in a.get_legend().get_texts()]  # every panel: its own joint's via-point
        assert f"via-point (t_v = {task.cost.via_time:g} s, q_v = {task.cost.via_point[j]:g})" in legend
    assert traj_fig.axes[-1].get_xlabel() == "time (s)"
