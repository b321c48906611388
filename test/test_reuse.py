"""Reuse of earlier rollouts (``reuse`` = R, the PI² variants): R = 0 is the paper's update; the kept
rollouts are the R best of the last update's K + R, their noise is re-expressed against the current
mean and they are weighted as if they had just been executed (checked against an independent
computation); the reuse buffer survives a checkpoint; cma-es refuses the option; the recording's
``reused_rollouts`` message round-trips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pi2_analysis as an
from dmp_executor.optimum import known_optimum
from dmp_executor.task import load_task
from pi2_learner.convergence import rollouts_at, rollouts_axis
from pi2_learner.experiment import run_experiment
from pi2_learner.learner import floor_eigenvalues
from pi2_learner.learning_run import LearningRun
from pi2_learner.variants import check_options, make_learner
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.report_msgs import decode_reused_rollouts, encode_reused_rollouts

ROOT = Path(__file__).resolve().parent.parent
PI2_FAMILY = ("pi2", "pi2-cma", "pibb", "pibb-cma")


@pytest.fixture(scope="module")
def task():
    return load_task(ROOT / "config" / "discrete_2d.yaml")


def _learner(task, variant, k, r, seed=5, lam=100.0):
    opts = {"n_rollouts": k, "lambda_init": lam, "seed": seed}
    if r is not None:
        opts["reuse"] = r
    return make_learner(variant, n_params=task.n_params, n_steps=task.n_steps, basis=task.dmp.basis(), **opts)


@pytest.mark.parametrize("variant", PI2_FAMILY)
def test_reuse_zero_is_the_update_without_the_option(task, variant):
    """R = 0 (given) and no option: the same means, covariances and random stream, bit for bit."""
    a, b = _learner(task, variant, 6, None), _learner(task, variant, 6, 0)
    for _ in range(5):
        sa, sb = a.ask(), b.ask()
        assert np.array_equal(sa, sb)
        _, costs = task.evaluate(sa)
        a.tell(sa, costs)
        b.tell(sb, costs)
        assert np.array_equal(a.mean, b.mean) and np.array_equal(a.covariance, b.covariance)
    assert "kept" not in b.state_dict()  # a checkpoint without reuse is as before


@pytest.mark.parametrize("variant", PI2_FAMILY)
def test_an_update_with_reuse_is_the_papers_update_of_the_k_new_and_the_r_kept(task, variant):
    """The update from K new + R kept equals the R = 0 update of a learner with K + R rollouts told
    those K + R samples (the kept ones as if just executed) from the same mean and covariance; the
    kept ones are the R lowest totals of the previous update's K + R, with their origins."""
    k, r = 6, 3
    lr = _learner(task, variant, k, r)
    ref = _learner(task, variant, k + r, 0)
    pool_s, pool_c, pool_o = np.zeros((0,) + lr.sample_shape[1:]), np.zeros((0, task.n_steps)), []
    for u in range(4):
        s = lr.ask()
        _, c = task.evaluate(s)
        # the buffer before this update, computed independently: the R lowest totals of the pool
        order = sorted(range(len(pool_c)), key=lambda i: (pool_c[i].sum(), i))[:r]
        kept_s, kept_c, kept_o = lr.kept
        assert np.array_equal(kept_s, pool_s[order]) and np.array_equal(kept_c, pool_c[order])
        assert kept_o.tolist() == [pool_o[i] for i in order]
        all_s, all_c = np.concatenate([s, pool_s[order]]), np.concatenate([c, pool_c[order]])
        ref.covariance = lr.covariance.copy()
        ref.mean = lr.mean.copy()
        ref.n_rollouts = len(all_s)  # this update's K + R' (R' < R before the buffer fills)
        lr.tell(s, c)
        ref.tell(all_s, all_c)
        assert np.array_equal(lr.mean, ref.mean), u
        assert np.array_equal(lr.covariance, ref.covariance), u
        assert lr.reused_origins.tolist() == [pool_o[i] for i in order]
        pool_s, pool_c = all_s, all_c
        pool_o = [[u, i] for i in range(k)] + [pool_o[i] for i in order]
    assert len(lr.kept[0]) == r


def test_pibb_cma_with_reuse_against_the_closed_form(task):
    """PI^BB-CMA, second update with R = 2: ε of the kept rollouts is θ_kept − θ_1, the weights are
    exp(−h (J − min J)/(max J − min J)) normalised over the K + R totals, θ_2 = θ_1 + Σ P ε and
    Σ_2 = Σ P ε εᵀ (bounded below as without reuse)."""
    k, r, h = 5, 2, 10.0
    lr = _learner(task, "pibb-cma", k, r, seed=11)
    s0 = lr.ask()
    _, c0 = task.evaluate(s0)
    lr.tell(s0, c0)
    best = np.argsort(c0.sum(axis=1), kind="stable")[:r]
    theta1 = lr.mean.copy()
    s1 = lr.ask()
    _, c1 = task.evaluate(s1)
    theta_all = np.vstack([s1, s0[best]])
    totals = np.concatenate([c1.sum(axis=1), c0[best].sum(axis=1)])
    eps = theta_all - theta1
    w = np.exp(-h * (totals - totals.min()) / (totals.max() - totals.min()))
    p = w / w.sum()
    lr.tell(s1, c1)
    np.testing.assert_allclose(lr.mean, theta1 + p @ eps, rtol=1e-12, atol=1e-12)
    cov = floor_eigenvalues((eps * p[:, None]).T @ eps, lr.eigenvalue_floor, lr.eigenvalue_floor_relative)
    np.testing.assert_allclose(lr.covariance, cov, rtol=1e-10, atol=1e-12 * np.abs(cov).max())
    assert lr.reused_origins.tolist() == [[0, int(i)] for i in best]
    np.testing.assert_array_equal(lr.reused_totals, c0[best].sum(axis=1))


@pytest.mark.parametrize("variant", ["pibb-cma", "pi2"])
def test_a_run_with_reuse_resumed_from_its_checkpoint_gives_the_same_costs(task, variant, tmp_path):
    opts = {"n_rollouts": 8, "lambda_init": 100.0, "seed": 2, "reuse": 4}
    ref = run_experiment(task, variant, updates=12, with_optimum=False, **opts)
    first = LearningRun(task, variant, updates=12, options=opts)
    while first.completed_updates < 7:
        _, c = task.evaluate(first.next_samples())
        first.tell(c)
    first.save_checkpoint(tmp_path / "ck.json")
    second = LearningRun(task, variant, updates=12, options=opts)
    second.resume(tmp_path / "ck.json")
    while not second.done:
        _, c = task.evaluate(second.next_samples())
        second.tell(c)
    assert second.costs == ref.costs and second.exploration == ref.exploration  # bit for bit
    assert second.config["reuse"] == 4


def test_reuse_changes_the_run_and_records_what_it_reused(task):
    opts = {"n_rollouts": 6, "lambda_init": 100.0, "seed": 3}
    plain = run_experiment(task, "pibb-cma", updates=10, with_optimum=False, **opts)
    run = LearningRun(task, "pibb-cma", updates=10, options={**opts, "reuse": 3})
    steps = []
    while not run.done:
        _, c = task.evaluate(run.next_samples())
        steps.append(run.tell(c))
    assert run.costs[:2] == plain.costs[:2]  # the first update has nothing to reuse
    assert run.costs != plain.costs
    assert steps[0].reused_origins is None and steps[-1].final and steps[-1].reused_origins is None
    for st in steps[1:-1]:
        assert st.reused_origins.shape == (3, 2) and np.all(st.reused_origins[:, 0] < st.iteration)
        assert st.reused_costs.shape == (3,)


def test_reuse_is_refused_for_cma_es_and_must_be_a_whole_number(task):
    with pytest.raises(ValueError, match=r"option 'reuse' is an option of pi2, pi2-cma, pibb, pibb-cma only.*cma-es"):
        check_options("cma-es", {"reuse": 2})
    with pytest.raises(ValueError, match="reuse"):
        _learner(task, "pibb-cma", 6, -1)
    with pytest.raises(ValueError, match="reuse"):
        _learner(task, "pibb-cma", 6, 1.5)


def test_rollouts_are_counted_u_times_k_plus_the_evaluation():
    assert rollouts_at(None, 10) is None
    assert rollouts_at(0, 10) == 1 and rollouts_at(7, 13) == 92
    assert rollouts_axis(4, 5).tolist() == [1, 6, 11, 16]


def test_the_result_gives_rollouts_beside_updates(task):
    res = run_experiment(task, "pibb-cma", seed=1, updates=60, n_rollouts=10, lambda_init=100.0, with_optimum=False)
    from dmp_executor.optimum import exact_optimum

    opt = exact_optimum(task).cost
    run = LearningRun(task, "pibb-cma", updates=60, options={"seed": 1, "n_rollouts": 10, "lambda_init": 100.0})
    while not run.done:
        _, c = task.evaluate(run.next_samples())
        run.tell(c)
    conv = run.result(optimum=opt).convergence
    assert conv["rollouts_executed"] == 60 * 10 + 1
    w = conv["within_5pct_at"]
    assert conv["rollouts_to_5pct"] == (None if w is None else w * 10 + 1)
    assert run.costs == res.costs


def test_reused_rollouts_message_round_trips_and_refuses_bad_origins():
    origins = np.array([[3, 0], [1, 7]], dtype=np.int64)
    msg = decode_reused_rollouts(encode_reused_rollouts(run="r1", iteration=4, origins=origins, costs=[1.5, 2.0]))
    assert (msg.run, msg.iteration) == ("r1", 4)
    assert msg.origins.tolist() == origins.tolist() and msg.costs.tolist() == [1.5, 2.0]
    with pytest.raises(MessageError, match="not earlier"):
        encode_reused_rollouts(run="r1", iteration=3, origins=origins, costs=[1.0, 2.0])
    with pytest.raises(MessageError, match="2 origins"):
        encode_reused_rollouts(run="r1", iteration=4, origins=origins, costs=[1.0])
    with pytest.raises(MessageError):
        encode_reused_rollouts(run="r1", iteration=4, origins=np.zeros((0, 2), dtype=np.int64), costs=[])


@pytest.mark.ros
def test_a_run_with_reuse_through_ros_equals_the_in_process_run_and_records_what_it_reused(ros_env, tmp_path):
    """--preset robot with reuse (K new rollouts, R = 5 kept) with 2 executors: the in-process run's
    costs bit for bit; the recording's reused_rollouts say, per update, the origins the in-process
    learner reused."""
    import json
    import sys

    from conftest import run_launcher

    from pi2_learner.presets import PRESETS
    from pi2_msgs_py.report_msgs import decode_reused_rollouts
    from pi2_recording.reader import iter_raw

    preset = {**PRESETS["robot"], "reuse": 5}
    res, bag = tmp_path / "r.json", tmp_path / "r.mcap"
    cmd = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py"), "--task", "discrete_2d", "--updates", "12"]
    cmd += ["--seed", "3", "--executors", "2", "--preset", "robot", "-p", "reuse:=5"]
    cmd += ["--record", str(bag), "--result", str(res)]
    p = run_launcher(cmd, ros_env, 180)
    assert p.returncode == 0, p.stdout + p.stderr
    ros = json.loads(res.read_text())["runs"][0]
    task = load_task(ROOT / "config" / "discrete_2d.yaml")
    run = LearningRun(task, "pibb-cma", updates=12, options={"seed": 3, "lambda_init": 100.0, **preset})
    reused = {}
    while not run.done:
        _, c = task.evaluate(run.next_samples())
        step = run.tell(c)
        if step.reused_origins is not None:
            reused[step.iteration] = (step.reused_origins.tolist(), step.reused_costs.tolist())
    assert ros["costs"] == run.costs and ros["exploration"] == run.exploration  # bit for bit
    assert ros["n_rollouts"] == preset["n_rollouts"]
    # kinematic executors: the learner node measures "within 1 %" against J*, like the in-process run
    mine = run.result(optimum=known_optimum(task)).convergence
    assert ros["optimum"] == known_optimum(task) and ros["convergence"]["reference"] == "J*"
    assert {k: ros["convergence"][k] for k in mine} == mine
    recorded = {}
    for _topic, _type, _t, data in iter_raw(bag, topics=["/reused_rollouts"]):
        msg = decode_reused_rollouts(data)
        recorded[msg.iteration] = (msg.origins.tolist(), msg.costs.tolist())
    assert recorded == reused and len(recorded) == 11  # every update but the first
    # the analysis counts rollouts: u·K + 1 per update, and plots against them
    rec = an.load_run(bag)
    k = preset["n_rollouts"]
    assert [row["rollouts"] for row in an.per_update_table(rec)] == [u * k + 1 for u in range(13)]
    row = an.summary([rec])[0]
    w = row["within_1pct_at"]
    assert row["rollouts_to_1pct"] == (None if w is None else w * k + 1)
    assert an.plot_costs([rec], tmp_path / "c.png", x="rollouts").stat().st_size > 0


@pytest.mark.parametrize("variant", ["pibb-cma", "pi2-cma"])
def test_covariance_learning_rate_blends_the_old_and_the_new_covariance(task, variant):
    """c = 1 (given) is the update without the option bit for bit; c < 1 gives (1 − c)·Σ + c·Σ_new,
    Σ_new the c = 1 update from the same state (before the eigenvalue bound, which neither hits here
    with r = 0 and a tiny absolute floor)."""
    kw = {"n_rollouts": 8, "lambda_init": 100.0, "seed": 4, "eigenvalue_floor_relative": 0.0}
    kw["eigenvalue_floor"] = 1e-200

    def make(**more):
        return make_learner(variant, n_params=task.n_params, n_steps=task.n_steps, basis=task.dmp.basis(), **kw, **more)

    plain, one, half = make(), make(covariance_learning_rate=1.0), make(covariance_learning_rate=0.5)
    s = plain.ask()
    assert np.array_equal(s, one.ask()) and np.array_equal(s, half.ask())
    _, c = task.evaluate(s)
    old = half.covariance.copy()
    for lr in (plain, one, half):
        lr.tell(s, c)
    assert np.array_equal(plain.covariance, one.covariance) and np.array_equal(plain.mean, half.mean)
    np.testing.assert_allclose(half.covariance, 0.5 * old + 0.5 * plain.covariance, rtol=1e-12)


def test_covariance_learning_rate_is_the_cma_variants_and_in_0_1(task):
    for variant in ("pibb", "pi2", "cma-es"):
        with pytest.raises(ValueError, match="'covariance_learning_rate' is an option of pi2-cma, pibb-cma only"):
            check_options(variant, {"covariance_learning_rate": 0.3})
    for bad in (0.0, 1.5, "x"):
        with pytest.raises(ValueError, match=r"covariance_learning_rate must be a number in \(0, 1\]"):
            make_learner("pibb-cma", n_params=task.n_params, lambda_init=1.0, covariance_learning_rate=bad)


def test_the_robot_preset_is_refused_for_a_variant_that_cannot_take_it(tmp_path, capsys):
    """cma-es takes no covariance learning rate, pi2-cma no trajectory_model: both entry points refuse
    --preset robot before running anything (exit 2), naming the option."""
    import subprocess
    import sys

    from pi2_learner.presets import preset_options

    for variant in ("cma-es", "pibb", "pi2"):
        refused = rf"--preset robot: option 'covariance_learning_rate' is an option of .* not of variant '{variant}'"
        with pytest.raises(ValueError, match=refused):
            preset_options("robot", variant)
    with pytest.raises(ValueError, match="--preset must be one of robot"):
        preset_options("lab", "pibb-cma")
    refused = r"--preset robot: option 'trajectory_model' is an option of pibb-cma only, not of variant 'pi2-cma'"
    with pytest.raises(ValueError, match=refused):  # the model step is PI^BB-CMA's
        preset_options("robot", "pi2-cma")
    assert set(preset_options("robot", "pibb-cma")) >= {"n_rollouts", "trajectory_model"}
    for script, extra in (("run_experiment.py", ["--out", str(tmp_path / "x.json")]), ("run_pipeline.py", [])):
        cmd = [sys.executable, str(ROOT / "scripts" / script), "--variant", "cma-es", "--preset", "robot", *extra]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert p.returncode == 2, p.stdout + p.stderr
        assert "option 'covariance_learning_rate'" in p.stderr and "'cma-es'" in p.stderr
    assert not (tmp_path / "x.json").exists()


@pytest.mark.ros
def test_the_documented_robot_preset_command_learns_on_the_simulated_arm(ros_env, tmp_path):
    """docs/howto/learn_in_few_rollouts.md's commands as written (runs/ in a temporary directory): the
    preset on one simulated arm, its robot time measured, recorded, in the result file, the summary and the analysis.

    Closed form: the simulated arm publishes joint states every 10 ms on a grid its exact reset keeps,
    so every measured movement takes T + T/N = 1.01 s of its clock exactly; an exact reset takes the
    clock as it finds it, and as fast as it can (real_time_factor 0) the arm's clock runs after a
    movement only while it settles: at most settle_time + max_settle = 0.02 + 2 s (sim_robot's
    ArmSimulator).  So each reset lies in [0, 2.02] s and the run's robot time in
    [n·1.01, n·(1.01 + 2.02)] s for its n = U·K + 1 measured executions (plus any faulted ones)."""
    import csv
    import json
    import math
    import re
    import subprocess
    import sys

    from conftest import run_launcher
    from doc_commands import command

    from pi2_learner.presets import PRESETS
    from pi2_msgs_py.report_msgs import decode_robot_time
    from pi2_recording.reader import iter_raw

    # docs/howto/learn_in_few_rollouts.md, block robot-preset: its two commands, as written
    commands = [line for line in command("robot-preset").splitlines() if line.strip() and not line.startswith("#")]
    assert len(commands) == 2 and "--preset robot --updates 15" in commands[0], commands

    def argv(cmd: str) -> list[str]:  # the scripts are the repository's, runs/ is this test's
        return [
            sys.executable
            if a == "python"
            else str(ROOT / a)
            if a.endswith(".py")
            else str(tmp_path / a)
            if a.startswith("runs/")
            else a
            for a in cmd.split()
        ]

    p = run_launcher(argv(commands[0]), ros_env, 240)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    first, last = (float(x) for x in re.search(r"cost ([0-9.e+]+) -> ([0-9.e+]+)", p.stdout + p.stderr).groups())
    assert last < first
    assert re.search(r"robot time +robot ≤1%", p.stdout), p.stdout[-2000:]  # the summary's columns
    k, updates = PRESETS["robot"]["n_rollouts"], 15
    n = updates * k + 1
    # recorded: one row per execution, before its cost
    bag = tmp_path / "runs" / "robot_preset.mcap"
    rows = [decode_robot_time(d) for _t, _ty, _s, d in iter_raw(bag, topics=["/robot_time"])]
    measured = [r for r in rows if r.measured]
    assert sorted((r.iteration, r.rollout) for r in measured) == [(u, i) for u in range(updates) for i in range(k)] + [
        (updates, 0)
    ]
    assert all(abs(r.movement - 1.01) < 1e-6 for r in measured), sorted({r.movement for r in measured})
    assert all(0.0 <= r.reset <= 2.02 + 1e-9 for r in rows), max(r.reset for r in rows)
    spent = math.fsum(r.seconds for r in rows)
    faulted = math.fsum(r.seconds for r in rows if not r.measured)
    assert n * 1.01 - 1e-6 <= spent <= n * (1.01 + 2.02) + faulted
    # in the result file: the same sum, per robot, cumulative, and until 1 % of the best recorded cost
    res = json.loads((tmp_path / "runs" / "robot_preset.json").read_text())["runs"][0]
    assert res["robot_time"] == pytest.approx(spent, rel=1e-12)
    assert list(res["robot_time_by_robot"].values()) == [pytest.approx(spent, rel=1e-12)]
    curve = res["cumulative_robot_time"]
    assert len(curve) == updates + 1 and curve[-1] == pytest.approx(spent, rel=1e-12)
    conv = res["convergence"]
    assert conv["reference"] == "best recorded" and conv["reference_cost"] == min(res["costs"])
    w1 = conv["within_1pct_at"]
    assert conv["rollouts_to_1pct"] == w1 * k + 1 and conv["robot_time_to_1pct"] == curve[w1]
    # the analysis: the same robot time, and the costs against it
    a = subprocess.run(argv(commands[1]), capture_output=True, text=True, timeout=120)
    assert a.returncode == 0, a.stderr
    out = tmp_path / "runs" / "robot_preset"
    assert (out / "costs.png").stat().st_size > 0
    (row,) = csv.DictReader(open(out / "summary.csv", encoding="utf-8"))
    assert float(row["robot_time"]) == pytest.approx(spent, rel=1e-12) and int(row["rollouts_executed"]) == n
    # one reference rule: the analysis, like the result file, measures a robot's costs against their best
    assert row["reference"] == "best recorded" and int(row["within_1pct_at"]) == w1
    per_update = list(csv.DictReader(open(out / "robot_preset_updates.csv", encoding="utf-8")))
    assert [float(r["robot_time"]) for r in per_update] == pytest.approx(curve, rel=1e-12)
    print(
        f"robot time of {n} rollouts: {spent:.2f} s (movements {n * 1.01:.2f} s), to 1 % of the best: {curve[w1]:.2f} s"
    )
