"""Post-analysis of run recordings (pi2_analysis, scripts/analyse_runs.py).

Recordings are synthetic but exact: test/tools/make_recording.py runs the in-process learner and
writes every message in the recorder's layout with BagWriter and the contract's encoders, so the
expected numbers are known.  No timed assertions: the 1000-update test prints its time.
"""

from __future__ import annotations

import csv
import json
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import pi2_analysis as an
from pi2_learner.convergence import convergence, first_within
from pi2_learner.experiment import run_experiment
from pi2_msgs_py import topics as t
from pi2_msgs_py.report_msgs import encode_progress
from pi2_msgs_py.trajectories import encode_trajectory
from pi2_recording import BagWriter, recover

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
from make_recording import TASKS, make_foreign, make_recording  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SCRIPT = REPO / "scripts" / "analyse_runs.py"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
U, K = 20, 10


@pytest.fixture(scope="module")
def rec_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("recordings")


@pytest.fixture(scope="module")
def discrete(rec_dir):
    return make_recording(
        rec_dir / "discrete.mcap",
        task="discrete_2d",
        variant="pibb-cma",
        updates=U,
        n_rollouts=K,
        seed=3,
        run_id="disc-run",
    )


@pytest.fixture(scope="module")
def rhythmic(rec_dir):
    return make_recording(
        rec_dir / "rhythmic.mcap",
        task="rhythmic_2d",
        variant="pi2",
        updates=U,
        n_rollouts=K,
        seed=4,
        run_id="rhy-run",
        namespace="/exp1",
        rollout_trajectories=True,
    )


@pytest.fixture(scope="module")
def interrupted(rec_dir):
    return make_recording(
        rec_dir / "interrupted.mcap",
        task="discrete_2d",
        variant="pibb",
        updates=U,
        n_rollouts=K,
        seed=5,
        run_id="int-run",
        stop_after=8,
    )


@pytest.fixture(scope="module")
def crashed(rec_dir):
    return make_recording(
        rec_dir / "crashed.mcap",
        task="discrete_2d",
        variant="pi2-cma",
        updates=U,
        n_rollouts=K,
        seed=6,
        run_id="crash-run",
        stop_after=12,
        crash=True,
        chunk_size=4096,
    )


def _check_png(path: Path, min_bytes: int = 15_000) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert width > 300 and height > 200
    assert len(data) > min_bytes, f"{path}: only {len(data)} bytes"
    import matplotlib.image as mpimg

    img = mpimg.imread(path)  # decodes the whole file
    assert img.shape[:2] == (height, width)
    assert float(np.std(img[..., :3])) > 0.01  # not a blank canvas
    return width, height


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
# tables


@pytest.mark.parametrize("which", ["discrete", "rhythmic"])
def test_summary_row(which, request):
    exp = request.getfixturevalue(which)
    run = an.load_run(exp.path)
    (row,) = an.summary([run])
    assert list(row) == list(an.SUMMARY_COLUMNS)
    costs = np.asarray(exp.costs)
    conv = convergence(costs)
    opt = run.optimum
    assert row["file"] == exp.path.name and row["task"] == exp.task.name and row["variant"] == run.variant
    assert row["seed"] == exp.config["seed"] and row["updates"] == U and row["planned"] == U
    assert row["complete"] is True and row["end"] == "completed"
    assert row["initial_cost"] == costs[0] and row["final_cost"] == costs[-1]
    assert row["final_over_optimum"] >= 1 - 1e-9
    assert row["final_over_optimum"] == costs[-1] / opt
    assert (row["converged_at"], row["decrease_95_at"], row["settled_1pct_at"]) == (
        conv.update,
        conv.decrease_95,
        conv.settled_1pct,
    )
    assert row["within_5pct_at"] == first_within(costs, opt, 0.05)
    assert row["within_1pct_at"] == first_within(costs, opt, 0.01)
    for key, value in exp.final_constraints.items():
        assert row[key] == pytest.approx(value, rel=1e-12, abs=1e-15)
    if exp.task.kind == "discrete":
        assert row["limit_violation"] is None and row["via_point_distance"] >= 0
    else:
        assert row["via_point_distance"] is None and row["extremum_error"] >= 0


def test_summary_accepts_paths(discrete, interrupted):
    rows = an.summary([discrete.path, str(interrupted.path)])
    assert [r["file"] for r in rows] == ["discrete.mcap", "interrupted.mcap"]


def test_per_update_table(discrete):
    run = an.load_run(discrete.path)
    table = an.per_update_table(run)
    assert len(table) == U + 1
    assert list(table[0]) == list(an.UPDATE_COLUMNS)
    assert [r["update"] for r in table] == list(range(U + 1))
    assert [r["cost"] for r in table] == discrete.costs
    assert [r["exploration"] for r in table] == discrete.exploration
    assert [r["best_rollout_cost"] for r in table] == discrete.best_rollout_cost
    assert all(r["cost_over_optimum"] == r["cost"] / run.optimum for r in table)
    assert table[-1]["best_rollout_cost"] == table[-1]["cost"]  # the final evaluation: K = 1


def _parse_markdown(text: str) -> tuple[list[str], list[list[str]]]:
    lines = [ln for ln in text.strip().splitlines()]
    cells = [[x.strip() for x in ln.strip().strip("|").split("|")] for ln in lines]
    assert all(set(x) <= set("-:") for x in cells[1]), "second line must be the separator"
    return cells[0], cells[2:]


def test_markdown_and_csv_parse_back(discrete, rhythmic, interrupted, tmp_path):
    runs = [an.load_run(e.path) for e in (discrete, rhythmic, interrupted)]
    rows = an.summary(runs)
    head, body = _parse_markdown(an.to_markdown(rows))
    assert len(head) == len(an.SUMMARY_COLUMNS) and len(body) == 3
    assert "final/J*" in head and "conv" in head
    by = dict(zip(head, body[0]))
    assert by["file"] == "discrete.mcap" and by["variant"] == "pibb-cma" and by["complete"] == "yes"
    assert float(by["final"]) == pytest.approx(rows[0]["final_cost"], rel=1e-5)
    assert float(by["final/J*"]) == pytest.approx(rows[0]["final_over_optimum"], abs=1e-6)
    assert dict(zip(head, body[2]))["complete"] == "no"
    assert dict(zip(head, body[0]))["limit viol"] == "-"
    keys_head, _ = _parse_markdown(an.to_markdown(rows, labels=False))
    assert keys_head == list(an.SUMMARY_COLUMNS)

    path = an.to_csv(rows, tmp_path / "sub" / "summary.csv")
    with open(path, newline="") as f:
        back = list(csv.DictReader(f))
    assert len(back) == 3 and list(back[0]) == list(an.SUMMARY_COLUMNS)
    for row, got in zip(rows, back):
        for k, v in row.items():
            if v is None:
                assert got[k] == ""
            elif isinstance(v, bool):
                assert got[k] == ("true" if v else "false")
            elif isinstance(v, float):
                assert float(got[k]) == v  # exact round trip
            else:
                assert got[k] == str(v)

    upd = an.to_csv(an.per_update_table(runs[0]), tmp_path / "u.csv")
    arr = np.genfromtxt(upd, delimiter=",", names=True)
    np.testing.assert_array_equal(arr["cost"], discrete.costs)
    np.testing.assert_array_equal(arr["update"], np.arange(U + 1))


# --------------------------------------------------------------------------------------------------
# plots


def test_plots_are_png(discrete, rhythmic, interrupted, tmp_path):
    runs = [an.load_run(e.path) for e in (discrete, rhythmic, interrupted)]
    w1, _ = _check_png(an.plot_costs(runs, tmp_path / "costs.png"))
    _check_png(an.plot_exploration(runs, tmp_path / "exploration.png"))
    w_single, _ = _check_png(an.plot_costs(runs[:1], tmp_path / "costs1.png"))
    assert w1 > w_single  # two tasks: two panels side by side
    _check_png(an.plot_trajectory(runs[0], tmp_path / "traj_discrete.png"))
    _check_png(an.plot_trajectory(runs[1], tmp_path / "traj_rhythmic.png", iteration=5))
    _check_png(an.plot_trajectory(runs[2], tmp_path / "traj_interrupted.png"))


def test_plot_axes(discrete, rhythmic, monkeypatch, tmp_path):
    """Log y axes, legends with the paper's styles, limits drawn (inspect the figures)."""
    figures = []
    monkeypatch.setattr(an.plots, "_save", lambda fig, path: figures.append(fig) or Path(path))
    runs = [an.load_run(discrete.path), an.load_run(rhythmic.path)]
    an.plot_costs(runs, tmp_path / "x.png")
    an.plot_exploration(runs, tmp_path / "y.png")
    an.plot_trajectory(runs[1], tmp_path / "z.png")
    an.plot_trajectory(runs[0], tmp_path / "w.png")
    costs_fig, expl_fig, rhy_fig, disc_fig = figures
    axes = [a for a in costs_fig.axes if a.get_visible()]
    assert [a.get_title() for a in axes] == ["discrete_2d", "rhythmic_2d"]
    for ax in axes + [a for a in expl_fig.axes if a.get_visible()]:
        assert ax.get_yscale() == "log"
        assert ax.get_legend() is not None
    lines = {ln.get_label().split(",")[0]: ln for ln in axes[0].get_lines()}
    assert lines[r"PI$^{BB}$-CMA"].get_linestyle() == "-"
    assert lines[r"PI$^{BB}$-CMA"].get_linewidth() > 2
    (pi2,) = [ln for ln in axes[1].get_lines() if ln.get_label().split(",")[0] == r"PI$^2$"]  # rhythmic: pi2
    assert pi2.get_linestyle() == "--"
    assert any(ln.get_label().startswith("J*") for ln in axes[0].get_lines())
    # rhythmic: q_max / q_min dashed lines at g ± A/2 on every joint panel
    task = runs[1].task
    for j, ax in enumerate(rhy_fig.axes):
        levels = {ln.get_label(): ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_label().startswith("q_")}
        assert levels["q_max = g + A/2"] == pytest.approx(task.cost.q_max[j])
        assert levels["q_min = g − A/2"] == pytest.approx(task.cost.q_min[j])
    # discrete: the via-point marker at (t_v, q_v)
    task = runs[0].task
    for j, ax in enumerate(disc_fig.axes):
        (via,) = [ln for ln in ax.get_lines() if ln.get_label().startswith("via-point")]
        assert via.get_xdata()[0] == task.cost.via_time and via.get_ydata()[0] == task.cost.via_point[j]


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
# the script


def _script(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300)


def test_script_writes_everything(discrete, rhythmic, interrupted, tmp_path):
    out = tmp_path / "analysis"
    p = _script(str(discrete.path), str(rhythmic.path), str(interrupted.path), "--out", str(out))
    assert p.returncode == 0, p.stderr
    head, body = _parse_markdown(p.stdout.split("\nNotes:")[0])
    assert len(body) == 3 and "final/J*" in head
    assert "interrupted.mcap: incomplete" in p.stdout
    for name in (
        "summary.md",
        "summary.csv",
        "costs.png",
        "exploration.png",
        "discrete_updates.csv",
        "rhythmic_updates.csv",
        "interrupted_updates.csv",
        "discrete_trajectory.png",
        "rhythmic_trajectory.png",
        "interrupted_trajectory.png",
    ):
        assert (out / name).is_file(), name
    for png in out.glob("*.png"):
        _check_png(png)
    with open(out / "summary.csv", newline="") as f:
        assert [r["file"] for r in csv.DictReader(f)] == ["discrete.mcap", "rhythmic.mcap", "interrupted.mcap"]
    upd = np.genfromtxt(out / "rhythmic_updates.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(upd["cost"], rhythmic.costs)
    assert (out / "summary.md").read_text().startswith("| file |")


def test_script_format_and_directory(discrete, tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    (src / "a.mcap").write_bytes(discrete.path.read_bytes())
    out = tmp_path / "o"
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        import analyse_runs
    finally:
        sys.path.remove(str(SCRIPT.parent))
    assert analyse_runs.main([str(src), "--out", str(out), "--format", "csv", "--no-plots"]) == 0
    assert (out / "summary.csv").is_file() and not (out / "summary.md").exists()
    assert (out / "a_updates.csv").is_file() and not list(out.glob("*.png"))
    assert analyse_runs._stems([Path("x/run.mcap"), Path("y/run.mcap")]) == ["x_run", "y_run"]


def test_script_exit_codes(discrete, tmp_path):
    p = _script(str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "o1"))
    assert p.returncode == 2 and "missing.mcap: no such file" in p.stderr
    assert not (tmp_path / "o1").exists()
    foreign = make_foreign(tmp_path / "foreign.mcap")
    p = _script(str(foreign), "--out", str(tmp_path / "o2"))
    assert p.returncode == 2 and "foreign.mcap: not a recording of a pi2 run" in p.stderr
    assert not (tmp_path / "o2").exists()
    text = tmp_path / "x.mcap"
    text.write_text("not mcap")
    p = _script(str(text), "--out", str(tmp_path / "o3"))
    assert p.returncode == 2 and "not an MCAP file" in p.stderr
    p = _script(str(discrete.path), "--format", "xml")
    assert p.returncode == 2  # argparse usage error
    p = _script(str(tmp_path / "o9"))  # a missing directory is a missing file
    assert p.returncode == 2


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


# --------------------------------------------------------------------------------------------------
# the hand's path (task-space terms on a robot model)


def test_hand_path_plot_shows_planned_executed_goal_via_and_region(tmp_path, monkeypatch):
    from dmp_executor.task import read_params_file

    config = Path(__file__).resolve().parent.parent / "config"
    params = read_params_file(config / "reach_around_7d.yaml")
    params["task.robot_model"] = str((config / params["task.robot_model"]).resolve())
    exp = make_recording(tmp_path / "arm.mcap", task=params, updates=3, n_rollouts=6, executed=True, run_id="arm")
    run = an.load_run(exp.path)
    assert an.has_hand_path(run) and not an.has_hand_path(
        an.load_run(make_recording(tmp_path / "d.mcap", updates=2).path)
    )
    executed = run.executed_trajectory(3)
    planned = run.learned_trajectory(3)
    np.testing.assert_array_equal(executed.positions[1:], planned.positions[:-1])  # the stand-in: a step late
    assert run.executed_trajectory(99) is None
    _check_png(an.plot_hand_path(run, tmp_path / "hand.png"))
    figures = []
    monkeypatch.setattr(an.plots, "_save", lambda fig, path: figures.append(fig) or Path(path))
    an.plot_hand_path(run, tmp_path / "x.png")
    top, side, clearance = [a for a in figures[0].axes if a.get_visible()]
    terms = run.task.cost.task_space
    hand = terms.hand_path(planned.positions)
    lines = {ln.get_label(): ln for ln in top.get_lines()}
    np.testing.assert_allclose(lines["planned (iteration 3)"].get_xdata(), hand[:, 0])
    np.testing.assert_allclose(side.get_lines()[2].get_ydata(), hand[:, 2])  # initial, its start, planned
    assert "executed on the robot (iteration 3)" in lines and "initial (iteration 0)" in lines
    figures.clear()
    an.plot_trajectory(run, tmp_path / "t.png")  # per joint against time: executed beside planned
    for j, ax in enumerate(figures[0].axes[: len(run.task.joint_names)]):
        joint = {ln.get_label(): ln for ln in ax.get_lines()}
        np.testing.assert_array_equal(joint["learned, planned (iteration 3)"].get_ydata(), planned.positions[:, j])
        np.testing.assert_array_equal(
            joint["executed on the robot (iteration 3)"].get_ydata(), executed.positions[:, j]
        )
    (via,) = [ln for ln in top.get_lines() if ln.get_label().startswith("via-point")]
    assert (via.get_xdata()[0], via.get_ydata()[0]) == (0.30, 0.10)
    (goal,) = [ln for ln in side.get_lines() if ln.get_label() == "hand goal"]
    assert (goal.get_xdata()[0], goal.get_ydata()[0]) == (0.396, 0.516)
    sphere = [p for p in side.patches if p.get_label() == "forbidden sphere"][0]
    assert sphere.center == (0.42, 0.64) and sphere.radius == 0.06
    curve = [ln for ln in clearance.get_lines() if ln.get_label() == "planned (iteration 3)"][0]
    np.testing.assert_allclose(curve.get_ydata(), terms.distances(planned.positions).min(-1))
    with pytest.raises(ValueError, match="no task-space terms"):
        an.plot_hand_path(an.load_run(tmp_path / "d.mcap"), tmp_path / "y.png")


# --------------------------------------------------------------------------------------------------
# robot time, and the reference without J*


@pytest.fixture(scope="module")
def on_robots(rec_dir):
    """A run without J* (reach_around_2d: composable terms) on 2 stand-in robots: every rollout takes
    0.25 s of reset and 1.01 s of movement."""
    from dmp_executor.task import read_params_file

    params = read_params_file(REPO / "config" / "reach_around_2d.yaml")
    exp = make_recording(
        rec_dir / "robots.mcap", task=params, updates=U, n_rollouts=K, seed=2, run_id="robots", robot_time=(0.25, 1.01)
    )
    return exp


def test_robot_time_columns_and_the_best_recorded_reference(on_robots, discrete):
    run = an.load_run(on_robots.path)
    per = 0.25 + 1.01
    assert run.optimum is None and run.robot_time.executions == U * K + 1
    # until c_u is known: the K rollouts of each of u updates, then θ_u's rollout 0
    want = [u * K * per + per for u in range(U + 1)]
    assert [row["robot_time"] for row in an.per_update_table(run)] == pytest.approx(want, rel=1e-12, abs=0)
    assert sum(run.robot_time.by_robot.values()) == pytest.approx((U * K + 1) * per, rel=1e-12)
    assert set(run.robot_time.by_robot) == {"arm0", "arm1"}
    row = an.summary([run])[0]
    best = min(on_robots.costs)
    w1 = next(u for u, cst in enumerate(on_robots.costs) if cst <= 1.01 * best)
    w5 = next(u for u, cst in enumerate(on_robots.costs) if cst <= 1.05 * best)
    assert row["reference"] == "best recorded" and row["optimum"] is None
    assert (row["within_5pct_at"], row["within_1pct_at"]) == (w5, w1)
    assert row["rollouts_to_1pct"] == w1 * K + 1 and row["rollouts_executed"] == U * K + 1
    assert row["robot_time_to_1pct"] == pytest.approx(want[w1], rel=1e-12)
    assert row["robot_time"] == pytest.approx((U * K + 1) * per, rel=1e-12)
    # a run with J* and no robot: the reference is J*, no robot time
    plain = an.summary([an.load_run(discrete.path)])[0]
    assert plain["reference"] == "J*" and plain["robot_time"] is None and plain["robot_time_to_1pct"] is None
    assert [r["robot_time"] for r in an.per_update_table(an.load_run(discrete.path))] == [None] * (U + 1)
    assert "ref" in an.to_markdown([row, plain]) and "robot s" in an.to_markdown([row, plain])


def test_a_paper_task_measured_on_a_robot_is_measured_against_its_own_best(rec_dir):
    """J* is the model's optimum: a robot's measured costs get the best recorded as their reference
    (as in the result file and the launcher's summary), and final/J* is still given."""
    exp = make_recording(
        rec_dir / "paper_on_robot.mcap", task="discrete_2d", updates=U, n_rollouts=K, seed=3, robot_time=(0.0, 1.01)
    )
    run = an.load_run(exp.path)
    assert run.measured_on_robot and run.optimum is not None
    row = an.summary([run])[0]
    best = min(exp.costs)
    assert row["reference"] == "best recorded" and row["costs_from"] == "robot (measured)"
    assert row["within_1pct_at"] == next(u for u, cst in enumerate(exp.costs) if cst <= 1.01 * best)
    assert row["final_over_optimum"] == pytest.approx(exp.costs[-1] / run.optimum, rel=1e-12)


def test_costs_against_robot_time_and_a_run_without_it_refused(on_robots, discrete, monkeypatch, tmp_path):
    figures = []
    monkeypatch.setattr(an.plots, "_save", lambda fig, path: figures.append(fig) or Path(path))
    run = an.load_run(on_robots.path)
    an.plot_costs([run], tmp_path / "c.png", x="robot_time")
    (ax,) = [a for a in figures[0].axes if a.get_visible()]
    line = ax.get_lines()[0]
    np.testing.assert_allclose(line.get_xdata(), [r["robot_time"] for r in an.per_update_table(run)], rtol=1e-12)
    assert "robot time" in ax.get_xlabel()
    with pytest.raises(ValueError, match=r"x='robot_time' needs robot time .*discrete.mcap"):
        an.plot_costs([run, an.load_run(discrete.path)], tmp_path / "d.png", x="robot_time")


def test_script_plots_against_robot_time_and_refuses_a_recording_without_it(on_robots, discrete, tmp_path):
    p = _script(str(on_robots.path), "--out", str(tmp_path / "o1"), "--x", "robot_time")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "o1" / "costs.png").is_file() and "best recorded" in p.stdout
    p = _script(str(on_robots.path), str(discrete.path), "--out", str(tmp_path / "o2"), "--x", "robot_time")
    assert p.returncode == 2
    assert "--x robot_time needs robot time, and discrete.mcap recorded none" in p.stderr
    assert not (tmp_path / "o2").exists()  # refused before anything is written


def test_the_joint_path_plot_of_a_robot_run_shows_executed_beside_planned(tmp_path, monkeypatch):
    """scripts/plot_joint_path.py with a result whose recording (beside it) holds executed trajectories."""
    import importlib.util

    root = Path(__file__).resolve().parent.parent

    from matplotlib.figure import Figure

    exp = make_recording(tmp_path / "robot.mcap", updates=2, n_rollouts=4, executed=True, run_id="rb")
    run = an.load_run(exp.path)
    task = run.task
    (tmp_path / "robot.json").write_text(
        json.dumps({"runs": [{"final_theta": [0.0] * task.n_params, "costs": [2, 1], "variant": "x", "updates": 2}]})
    )
    spec = importlib.util.spec_from_file_location("plot_joint_path", root / "scripts" / "plot_joint_path.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    figures = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: figures.append(fig))
    task_file = tmp_path / "task.yaml"
    task_file.write_text((root / "config" / "discrete_2d.yaml").read_text())
    out = tmp_path / "p.png"
    assert script.main(["--task", str(task_file), "--result", str(tmp_path / "robot.json"), "--out", str(out)]) == 0
    lines = {ln.get_label(): ln for ln in figures[0].axes[0].get_lines()}
    executed = run.executed_trajectory(int(run.iterations[-1]))
    np.testing.assert_array_equal(lines["executed on the robot"].get_xdata()[1:], executed.positions[:, 0])
    assert "learned, planned (x, 2 updates)" in lines
    assert script.main(["--task", str(task_file), "--recording", str(tmp_path / "no.mcap"), "--out", str(out)]) == 2
