"""The in-process experiment runner (pi2_learner/experiment.py): the cost curve's bookkeeping,
reproducibility, the constraints report, the optimum, and the JSON results file."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
from pathlib import Path

import core_helpers as H
import numpy as np
import pytest

from dmp_executor.optimum import exact_optimum
from pi2_learner.experiment import RunResult, run_experiment, write_results

U, K = 8, 10


def _run(name="discrete_2d", variant="pibb-cma", seed=0, **kw):
    kw.setdefault("updates", U)
    kw.setdefault("n_rollouts", K)
    kw.setdefault("lambda_init", 100.0)
    return run_experiment(H.cached_task(name), variant, seed=seed, **kw)


def _initial_cost_by_hand(name):
    """θ = 0 through the reference integrator and the loop-by-loop cost of the paper."""
    task = H.cached_task(name)
    r = task.dmp.integrate(np.zeros((1, task.n_params)))
    p = H.TASK_PARAMS[name]
    if task.kind == "discrete":
        c = H.reference_via_point_cost(
            r.positions,
            r.accelerations,
            np.zeros(task.n_params),
            via_index=task.cost.via_index,
            via_point=p["task.via_point"],
        )
    else:
        g, A = np.asarray(p["task.baseline"]), np.asarray(p["task.amplitude"])
        c = H.reference_amplitude_cost(
            r.positions,
            r.accelerations,
            np.zeros(task.n_params),
            q_max=g + A / 2,
            q_min=g - A / 2,
            max_steps=task.cost.max_steps,
            min_steps=task.cost.min_steps,
        )
    return float(c.sum())


@pytest.mark.parametrize("variant", H.VARIANT_NAMES)
@pytest.mark.parametrize("name", ["discrete_3d", "rhythmic_2d"])
def test_cost_curve_bookkeeping(name, variant):
    res = _run(name, variant)
    task = H.cached_task(name)
    assert isinstance(res, RunResult)
    assert (res.task, res.variant, res.seed, res.updates, res.n_rollouts, res.lambda_init) == (
        name,
        variant,
        0,
        U,
        K,
        100.0,
    )
    assert len(res.costs) == U + 1 and len(res.exploration) == U + 1 and len(res.best_rollout_cost) == U
    assert res.costs[0] == pytest.approx(_initial_cost_by_hand(name), rel=1e-9)
    # costs[U] is the final mean evaluated alone
    assert len(res.final_theta) == task.n_params
    final = float(H.total_cost(task, np.asarray(res.final_theta)[None])[0])
    assert res.costs[-1] == final
    # the noiseless rollout is one of the K: the best rollout is never worse than it
    assert all(b <= c for b, c in zip(res.best_rollout_cost, res.costs[:-1]))
    assert res.exploration[0] == pytest.approx(100.0, rel=1e-4)  # pycma tilts C by ≤ 1e-4
    # the runner's loop is the plain ask/evaluate/tell loop
    ref = H.learning_loop(task, variant, updates=U, n_rollouts=K, lambda_init=100.0, seed=0)
    np.testing.assert_array_equal(res.costs, ref["costs"])
    np.testing.assert_array_equal(res.final_theta, ref["mean"])
    # the optimum, and the constraints of the final movement
    assert res.optimum == pytest.approx(exact_optimum(task).cost, rel=1e-12)
    assert res.optimum <= min(res.costs)
    report = task.constraint_report(task.dmp.rollouts(np.asarray(res.final_theta)).positions[0])
    assert res.constraints == report
    keys = {"via_point_distance"} if task.kind == "discrete" else {"limit_violation", "extremum_error"}
    assert set(res.constraints) == keys and all(np.isfinite(v) and v >= 0 for v in res.constraints.values())
    assert {"converged_at", "decrease_95_at", "settled_1pct_at", "within_5pct_at", "within_1pct_at"} <= set(
        res.convergence
    )


def test_seeds_reproduce_and_differ():
    a, b, c = _run(seed=5), _run(seed=5), _run(seed=6)
    assert a.costs == b.costs and a.final_theta == b.final_theta
    assert a.best_rollout_cost == b.best_rollout_cost
    assert a.costs[0] == c.costs[0]  # the same initial mean
    assert a.costs[1:] != c.costs[1:]


def test_without_optimum():
    res = _run(with_optimum=False)
    assert res.optimum is None
    # no J*: "within 1 %" of the best noiseless cost the run recorded, and the result says so
    conv = res.convergence
    assert conv["reference"] == "best recorded" and conv["reference_cost"] == min(res.costs)
    best = min(res.costs)
    for tol, key in ((0.05, "within_5pct_at"), (0.01, "within_1pct_at")):
        assert conv[key] == next(u for u, c in enumerate(res.costs) if c <= (1 + tol) * best)
        assert conv[key.replace("within", "rollouts_to").replace("_at", "")] == conv[key] * res.n_rollouts + 1
    assert conv["robot_time_to_1pct"] is None and res.robot_time is None  # in process: no robot
    with_j = _run(with_optimum=True).convergence
    assert with_j["reference"] == "J*" and with_j["reference_cost"] == _run(with_optimum=True).optimum
    s = res.summary()
    assert "optimum" not in s and s["final_cost"] == res.costs[-1] and s["initial_cost"] == res.costs[0]


def test_summary_fields():
    res = _run("rhythmic_3d", "pibb")
    s = res.summary()
    for k in (
        "task",
        "variant",
        "seed",
        "updates",
        "initial_cost",
        "final_cost",
        "limit_violation",
        "extremum_error",
        "converged_at",
        "optimum",
        "final_over_optimum",
    ):
        assert k in s
    assert s["final_over_optimum"] == pytest.approx(res.costs[-1] / res.optimum)
    assert s["final_over_optimum"] >= 1.0


def test_progress_messages():
    lines = []
    _run(progress=lines.append, progress_every=3)
    assert len(lines) == len([u for u in range(U) if u % 3 == 0 or u == U - 1])
    assert lines[-1].startswith(f"discrete_2d pibb-cma seed=0 update {U}/{U}")


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_bad_update_count(bad):
    with pytest.raises(ValueError, match=r"updates must be an integer >= 1"):
        _run(updates=bad)


def test_bad_variant_propagates_the_learners_message():
    with pytest.raises(ValueError, match=r"variant must be one of pi2, pi2-cma, pibb, pibb-cma, cma-es"):
        _run(variant="pi-bb")


def test_write_results_round_trip(tmp_path):
    runs = [_run("discrete_2d", "pi2-cma"), _run("rhythmic_2d", "cma-es", with_optimum=False)]
    path = write_results(runs, tmp_path / "deep" / "results.json")
    assert path.exists()
    with open(path) as fh:
        doc = json.load(fh)
    assert list(doc) == ["runs"] and len(doc["runs"]) == 2
    fields = {f.name for f in dataclasses.fields(RunResult)}
    assert fields == {
        "task",
        "variant",
        "seed",
        "updates",
        "n_rollouts",
        "lambda_init",
        "costs",
        "exploration",
        "best_rollout_cost",
        "final_theta",
        "constraints",
        "optimum",
        "wall_time",
        "convergence",
        "robot_time",
        "robot_time_by_robot",
        "solved_pose",
        "cumulative_robot_time",
        "measured_constraints",
        "not_sent",
        "final_goal",
    }
    for rec, run in zip(doc["runs"], runs):
        assert set(rec) == fields
        assert rec["costs"] == run.costs and rec["final_theta"] == run.final_theta
        assert rec["constraints"] == run.constraints and rec["optimum"] == run.optimum
        assert rec["convergence"] == run.convergence
        assert rec["wall_time"] > 0
        assert RunResult(**rec).summary() == run.summary()  # a reader can rebuild the records
    assert doc["runs"][1]["optimum"] is None
    assert all(rec["robot_time"] is None and rec["cumulative_robot_time"] is None for rec in doc["runs"])


SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


@pytest.mark.parametrize("script", ["run_experiment.py", "run_pipeline.py"])
def test_the_help_says_what_the_robot_preset_sets(script):
    from pi2_learner.presets import PRESETS

    p = subprocess.run([sys.executable, str(SCRIPTS / script), "--help"], capture_output=True, text=True, timeout=60)
    text = " ".join(p.stdout.split())
    assert p.returncode == 0 and "reuse" not in text
    words = (str(v).lower() if isinstance(v, bool) else f"{v:g}" for v in PRESETS["robot"].values())
    assert "robot: " + ", ".join(f"{k}={w}" for k, w in zip(PRESETS["robot"], words)) in text


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_of_run_experiment_prints_one_line_and_no_traceback(sig, tmp_path):
    out = tmp_path / "o.json"
    cmd = [sys.executable, str(SCRIPTS / "run_experiment.py"), "--task", "discrete_2d", "--updates", "100000"]
    p = subprocess.Popen(cmd + ["--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "update 1/100000" in p.stdout.readline()  # running: its first progress line
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + sig and "Traceback" not in err
    assert err.strip() == f"interrupted (signal {int(sig)}): no result written" and not out.exists()
