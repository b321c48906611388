"""PI^BB-CMA's trajectory model (``trajectory_model``): the DMP's states affine in θ, the per-step fit
against the task's exact cost (a closed form: the paper's discrete costs are quadratic in θ), the
learner's update against an independent computation, the rollouts it needs, a resume, the option's
refusals, and through ROS the same costs as in process."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pipeline_helpers import through_ros_and_in_process

from dmp_executor.optimum import exact_optimum
from dmp_executor.task import load_task
from pi2_learner.learner import blend_covariance, floor_eigenvalues, probabilities
from pi2_learner.learning_run import LearningRun, learner_for_task
from pi2_learner.pibb_cma import MODEL_RADIUS, TRAJECTORY_ROWS
from pi2_learner.quadratic_model import QuadraticFit, model_step
from pi2_learner.trajectory_model import StateMap, fit_trajectory_model, n_step_coefficients
from pi2_learner.variants import check_options, make_learner

ROOT = Path(__file__).resolve().parent.parent
_R = np.random.default_rng(11)


def _task(name: str):
    return load_task(ROOT / "config" / f"{name}.yaml")


def _total(task, theta: np.ndarray) -> np.ndarray:
    return task.evaluate(theta)[1].sum(axis=1)


def _exact_quadratic(task, mean: np.ndarray, chol: np.ndarray) -> QuadraticFit:
    """J(m + Lz) = c + bᵀz + ½zᵀAz of a cost quadratic in θ, from its values at z = 0, ±e_i, e_i + e_j."""
    P = len(mean)
    e = np.eye(P)
    c = float(_total(task, mean[None])[0])
    plus, minus = _total(task, mean + e @ chol.T), _total(task, mean - e @ chol.T)
    b = 0.5 * (plus - minus)
    iu = np.triu_indices(P, 1)
    both = _total(task, mean + (e[iu[0]] + e[iu[1]]) @ chol.T)
    A = np.diag(plus + minus - 2 * c)
    A[iu] = both - plus[iu[0]] - plus[iu[1]] + c
    A[iu[::-1]] = A[iu]
    return QuadraticFit(c, b, A, 0.0, 0.0)


def _spd(P: int, scale: float) -> np.ndarray:
    a = _R.standard_normal((P, P))
    return scale * (a @ a.T / P + 0.5 * np.eye(P))


@pytest.mark.parametrize("name", ["discrete_2d", "rhythmic_3d"])
def test_the_state_map_gives_the_dmps_states(name):
    task = _task(name)
    smap = StateMap.of_rollouts(task.dmp.rollouts, task.n_theta)
    assert smap.gain.shape == (task.n_steps, 3 * len(task.joint_names), task.n_theta)
    theta = 10.0 * _R.standard_normal((5, task.n_theta))
    r = task.dmp.rollouts(theta)
    want = np.concatenate([r.positions, r.velocities, r.accelerations], axis=2)
    got = smap.offset + np.einsum("tfp,kp->ktf", smap.gain, theta)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


@pytest.mark.parametrize("name", ["discrete_2d", "discrete_3d"])
def test_the_fit_is_the_exact_cost_of_a_discrete_task(name):
    """The via-point cost is quadratic in each step's state plus ½R_e θᵀθ: the per-step fit, mapped to
    z, is J's own quadratic (computed here by differences of the task's cost)."""
    task = _task(name)
    smap = StateMap.of_rollouts(task.dmp.rollouts, task.n_theta)
    mean = _R.standard_normal(task.n_theta)
    chol = np.linalg.cholesky(_spd(task.n_theta, 100.0))
    theta = mean + (_R.standard_normal((2 * n_step_coefficients(smap.n_features), task.n_theta))) @ chol.T
    costs = task.evaluate(theta)[1]
    fit = fit_trajectory_model(theta, costs, mean, chol, smap)
    exact = _exact_quadratic(task, mean, chol)
    assert fit.c == pytest.approx(exact.c, rel=1e-7)
    np.testing.assert_allclose(fit.b, exact.b, rtol=1e-6, atol=1e-7 * np.abs(exact.b).max())
    np.testing.assert_allclose(fit.A, exact.A, rtol=1e-6, atol=1e-7 * np.abs(exact.A).max())
    assert fit.rms < 1e-6 * fit.spread
    # its unconstrained minimum is the task's optimum θ*, J*
    z = model_step(fit, 1e12)
    assert float(_total(task, (mean + chol @ z)[None])[0]) == pytest.approx(exact_optimum(task).cost, rel=1e-7)
    few = n_step_coefficients(smap.n_features) - 1
    assert fit_trajectory_model(theta[:few], costs[:few], mean, chol, smap) is None


def test_the_update_against_an_independent_computation():
    """K = 60 on discrete_2d: the first update is PI^BB-CMA's (recomputed here), then the mean moves
    to the minimum, within the trust region, of J's exact quadratic in the updated Σ's coordinates."""
    task = _task("discrete_2d")
    learner = learner_for_task(task, "pibb-cma", n_rollouts=60, lambda_init=100.0, seed=5, trajectory_model=True)
    assert learner.per_step_costs  # the run records and replays its per-step costs
    m0, cov0 = learner.mean.copy(), learner.covariance.copy()
    s = learner.ask()
    c = task.evaluate(s)[1]
    learner.tell(s, c)
    eps = s - m0
    p, _ = probabilities(c.sum(axis=1), learner.h)
    mean = m0 + p @ eps
    cov = floor_eigenvalues(
        blend_covariance(cov0, (eps * p[:, None]).T @ eps, learner.covariance_learning_rate),
        learner.eigenvalue_floor,
        learner.eigenvalue_floor_relative,
    )
    np.testing.assert_allclose(learner.covariance, cov, rtol=1e-12, atol=0)
    L = np.linalg.cholesky(cov)
    span = np.sqrt((np.linalg.solve(L, (s - mean).T) ** 2).sum(axis=0).max())
    z = model_step(_exact_quadratic(task, mean, L), max(MODEL_RADIUS * np.sqrt(task.n_theta), span))
    np.testing.assert_allclose(learner.mean, mean + L @ z, rtol=1e-6, atol=1e-6 * np.abs(mean + L @ z).max())


def _rollouts_to_1pct(name: str, seed: int, cap: int = 1200) -> int | None:
    task = _task(name)
    opt = exact_optimum(task).cost
    run = LearningRun(
        task,
        "pibb-cma",
        updates=cap // 20,
        options={
            "n_rollouts": 20,
            "covariance_learning_rate": 0.3,
            "h": 30.0,
            "trajectory_model": True,
            "lambda_init": 100.0,
            "seed": seed,
        },
    )
    while not run.done:
        s = run.next_samples()
        c = task.evaluate(s)[1]
        if c[0].sum() <= 1.01 * opt:
            return run.completed_updates * 20 + 1
        run.tell(c)
    return None


def test_it_needs_fewer_rollouts_than_the_full_quadratic():
    """The full quadratic in θ needs 1.2·231 rollouts before its first step on discrete_2d (P = 20);
    one step's quadratic has 29 coefficients, so the model is there after two updates."""
    got = _rollouts_to_1pct("discrete_2d", seed=1)
    assert got is not None and got < 1.2 * (1 + 20 + 210)


def test_the_window_and_a_resume():
    task = _task("rhythmic_2d")
    kw = {"n_rollouts": 20, "lambda_init": 100.0, "trajectory_model": True}
    a = learner_for_task(task, "pibb-cma", seed=4, **kw)
    cap = int(TRAJECTORY_ROWS * n_step_coefficients(3 * len(task.joint_names)))
    for _ in range(cap // 20 + 3):
        s = a.ask()
        a.tell(s, task.evaluate(s)[1])
    assert len(a._model_theta) == len(a._model_steps) == cap  # the most recent rows, per-step costs beside
    b = learner_for_task(task, "pibb-cma", seed=99, **kw)
    b.load_state_dict(json.loads(json.dumps(a.state_dict())))
    for _ in range(5):
        sa, sb = a.ask(), b.ask()
        np.testing.assert_array_equal(sa, sb)
        c = task.evaluate(sa)[1]
        a.tell(sa, c)
        b.tell(sb, c)
    np.testing.assert_array_equal(a.mean, b.mean)


@pytest.mark.parametrize("variant", ["pi2", "pi2-cma", "pibb", "cma-es", "lq-cma-es"])
def test_the_other_variants_refuse_the_option(variant):
    with pytest.raises(
        ValueError, match=rf"option 'trajectory_model' is an option of pibb-cma only, not of variant '{variant}'"
    ):
        check_options(variant, {"trajectory_model": True})


def test_refusals():
    task = _task("discrete_2d")
    kw = {"n_rollouts": 20, "lambda_init": 100.0}
    with pytest.raises(ValueError, match="trajectory_model must be true or false, got 1"):
        learner_for_task(task, "pibb-cma", trajectory_model=1, **kw)
    with pytest.raises(ValueError, match="quadratic_model and trajectory_model exclude each other"):
        learner_for_task(task, "pibb-cma", trajectory_model=True, quadratic_model=True, **kw)
    with pytest.raises(ValueError, match="trajectory_model needs state_map"):
        make_learner("pibb-cma", n_params=task.n_theta, n_steps=task.n_steps, trajectory_model=True, **kw)


def test_with_a_learned_goal_the_model_takes_each_rollouts_goal():
    """task.learn_goal: the map is the DMP's at the goal's mean, the fit takes each rollout's states at
    its own goal (so the model is still exact on a cost quadratic in the states), and the run learns."""
    task = load_task(ROOT / "config" / "hold_and_learn_goal_2d.yaml")
    opts = {"n_rollouts": 10, "lambda_init": 100.0, "seed": 2}
    runs = {
        on: LearningRun(task, "pibb-cma", updates=40, options={**opts, "trajectory_model": on}) for on in (False, True)
    }
    for run in runs.values():
        while not run.done:
            run.tell(task.evaluate(run.next_samples())[1])
    learner = runs[True].learner
    assert learner._model_goals.shape == (len(learner._model_theta), 2)
    assert runs[True].costs[-1] < 0.5 * runs[False].costs[-1]
    goal = runs[True].goal_learner.mean
    learner.set_goals(np.repeat(goal[None], 10, axis=0), goal)
    at_goal = task.dmp.rollouts(np.zeros((1, task.n_theta)), goal[None])
    np.testing.assert_allclose(learner.state_map.offset[:, :2], at_goal.positions[0], rtol=0, atol=1e-9)
    b = learner_for_task(task, "pibb-cma", trajectory_model=True, seed=9, n_rollouts=10, lambda_init=100.0)
    b.load_state_dict(json.loads(json.dumps(learner.state_dict())))
    np.testing.assert_array_equal(b._model_goals, learner._model_goals)


@pytest.mark.ros
def test_pipeline_costs_equal_the_in_process_runner(ros_env, tmp_path):
    """6 updates of K = 20 on discrete_2d: the model steps from update 2 on."""
    options = {"n_rollouts": 20, "trajectory_model": True}
    ros, ref = through_ros_and_in_process(
        "pibb-cma", options, env=ros_env, result=tmp_path / "result.json", updates=6, seed=3
    )
    assert ros["costs"] == ref.costs and ros["final_theta"] == ref.final_theta  # bit for bit
    assert ref.costs[-1] < 0.01 * ref.costs[0]  # and the model did its steps
