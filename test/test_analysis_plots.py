"""Post-analysis of run recordings (pi2_analysis), its plots: costs, exploration and trajectories as
PNG files that decode, their axes (log scales, the paper's line styles, J*, the limits and the
via-point drawn), the hand's path of a task with task-space terms on a robot model, and
scripts/plot_joint_path.py drawing a robot run's executed trajectory beside the planned one.

Recordings are synthetic but exact (test/tools/make_recording.py; the shared ones come from
analysis_helpers.py).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import analysis_helpers
import numpy as np
import pytest
from analysis_helpers import check_png as _check_png

import pi2_analysis as an

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
from make_recording import make_recording  # noqa: E402

# the shared recordings (module fixtures), bound here for pytest to find
rec_dir, discrete, rhythmic, interrupted = (
    analysis_helpers.rec_dir,
    analysis_helpers.discrete,
    analysis_helpers.rhythmic,
    analysis_helpers.interrupted,
)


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
# the joints' path of a robot run (scripts/plot_joint_path.py)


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
