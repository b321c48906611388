"""Post-analysis of run recordings (pi2_analysis, scripts/analyse_runs.py), robot time and the
reference without J*: the per-update and summary columns of the robot time a run took, the best
recorded cost as the reference of a run without J* or measured on a robot, and costs drawn against
robot time (refused, before anything is written, for a recording without it).

Recordings are synthetic but exact (test/tools/make_recording.py; the shared ones come from
analysis_helpers.py).
"""

from __future__ import annotations

import sys
from pathlib import Path

import analysis_helpers
import numpy as np
import pytest
from analysis_helpers import REPO, K, U
from analysis_helpers import script as _script

import pi2_analysis as an

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
from make_recording import make_recording  # noqa: E402

# the shared recordings (module fixtures), bound here for pytest to find
rec_dir, discrete = analysis_helpers.rec_dir, analysis_helpers.discrete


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
