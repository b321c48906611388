"""PI^BB-CMA's quadratic model step (``quadratic_model``): the fit and the trust-region step against
closed forms, the learner's update against an independent computation, off = the paper's update bit
for bit, a step that makes the mean worse taken back, a resume, the option refused by the variants
that do not take it, and through ROS the same costs as in process."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pipeline_helpers import through_ros_and_in_process

from pi2_learner.learner import blend_covariance, floor_eigenvalues, probabilities
from pi2_learner.pibb_cma import MODEL_FIT_MIN, MODEL_ROWS
from pi2_learner.quadratic_model import fit_quadratic, model_step, n_coefficients
from pi2_learner.variants import check_options, make_learner

ROOT = Path(__file__).resolve().parent.parent
P, N = 4, 3
_R = np.random.default_rng(7)
_A = (lambda a: a @ a.T + 0.5 * np.eye(P))(_R.standard_normal((P, P)))
_X0 = _R.standard_normal(P)


def _quadratic(theta: np.ndarray) -> np.ndarray:
    d = theta - _X0
    return 0.5 * np.einsum("kp,pq,kq->k", d, _A, d) + 2.0


def test_the_fit_recovers_a_quadratic_and_the_step_is_newtons():
    Z = _R.standard_normal((n_coefficients(P) + 3, P))
    fit = fit_quadratic(Z, _quadratic(Z))
    np.testing.assert_allclose(fit.A, _A, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fit.b, -_A @ _X0, rtol=1e-9, atol=1e-9)
    assert fit.rms < 1e-9
    np.testing.assert_allclose(model_step(fit, 1e9), _X0, rtol=1e-9, atol=1e-9)  # inside: −A⁻¹b
    assert fit_quadratic(Z[: n_coefficients(P) - 1], _quadratic(Z[: n_coefficients(P) - 1])) is None


@pytest.mark.parametrize("indefinite", [False, True])
def test_the_trust_region_step_solves_the_subproblem(indefinite):
    """On the boundary: (A + μI) z = −b with μ ≥ max(0, −λ_min), ‖z‖ = ρ (Moré & Sorensen), and no
    point of the ball has a lower model value (checked on random points)."""
    A = _A - (3.0 * np.linalg.eigvalsh(_A)[-1] * np.outer(*[np.eye(P)[0]] * 2) if indefinite else 0.0)
    b = np.array([1.0, -2.0, 0.5, 3.0])
    fit = fit_quadratic(*_points_of(A, b))
    rho = 0.3
    z = model_step(fit, rho)
    assert np.linalg.norm(z) == pytest.approx(rho, rel=1e-9)
    mu = -np.mean((fit.A @ z + fit.b) / z)
    np.testing.assert_allclose(fit.A @ z + mu * z, -fit.b, rtol=1e-6, atol=1e-8)
    assert mu >= max(0.0, -np.linalg.eigvalsh(fit.A)[0]) - 1e-9

    def model(x):
        return fit.b @ x + 0.5 * x @ fit.A @ x

    ball = _R.standard_normal((2000, P))
    ball *= rho * _R.random((2000, 1)) ** (1 / P) / np.linalg.norm(ball, axis=1, keepdims=True)
    assert model(z) <= min(model(x) for x in ball) + 1e-12


def _points_of(A, b):
    Z = _R.standard_normal((n_coefficients(P) + 5, P))
    return Z, 1.0 + Z @ b + 0.5 * np.einsum("kp,pq,kq->k", Z, A, Z)


def _learner(on: bool, seed: int = 3, **kw):
    opts = {"quadratic_model": True} if on else {}
    return make_learner("pibb-cma", n_params=P, n_steps=N, n_rollouts=6, lambda_init=1.0, seed=seed, **opts, **kw)


def _costs(samples):
    return np.repeat(_quadratic(samples)[:, None] / N, N, axis=1)


def test_the_update_against_an_independent_computation():
    """Each update: PI^BB-CMA's mean and Σ (recomputed here from the published equations), then,
    once 1.2·(1 + P + P(P+1)/2) rollouts are known, the mean at the exact minimum of the quadratic
    (the cost is exactly quadratic: so is the model)."""
    learner = _learner(True)
    ref_mean, ref_cov = learner.mean.copy(), learner.covariance.copy()
    told = 0
    need = int(np.ceil(MODEL_FIT_MIN * n_coefficients(P)))
    for _ in range(8):
        s = learner.ask()
        c = _costs(s)
        learner.tell(s, c)
        told += len(s)
        eps = s - ref_mean
        p, _ = probabilities(c.sum(axis=1), learner.h)
        ref_mean = ref_mean + p @ eps
        ref_cov = floor_eigenvalues(
            blend_covariance(ref_cov, (eps * p[:, None]).T @ eps, 1.0),
            learner.eigenvalue_floor,
            learner.eigenvalue_floor_relative,
        )
        np.testing.assert_allclose(learner.covariance, ref_cov, rtol=1e-12, atol=0)
        if told < need:
            np.testing.assert_array_equal(learner.mean, ref_mean)  # no model yet: PI^BB-CMA's mean
        else:  # the minimum: the data reach beyond it, so the trust region does not cut the step
            np.testing.assert_allclose(learner.mean, _X0, rtol=1e-8, atol=1e-8)
            return
    raise AssertionError("the model never stepped to the minimum")


def test_a_step_that_makes_the_mean_worse_is_taken_back():
    """The mean's rollout after a model step costs more than every rollout of the iteration before:
    mean and Σ return to where the step started (the update that rollout's iteration would make is
    not made), the trust region halves, the next iteration is PI^BB-CMA's own from there (no model
    step), and the rejected iteration is not the reference the next step is judged by."""
    learner = _learner(True)
    while not learner._model_stepped:
        s = learner.ask()
        learner.tell(s, _costs(s))
    start_mean, start_cov, reference = learner._step_from.copy(), learner._cov_from.copy(), learner._last_best
    rows_before = len(learner._model_cost)
    s = learner.ask()
    np.testing.assert_array_equal(s[0], learner.mean)  # row 0: the stepped mean
    worse = _costs(s)
    worse[0] = (reference + 1.0) / N  # the stepped mean: worse than every rollout before
    worse[1:] *= 100.0  # the rollouts around it: no lower reference
    learner.tell(s, worse)
    np.testing.assert_array_equal(learner.mean, start_mean)
    np.testing.assert_array_equal(learner.covariance, start_cov)
    assert learner._radius == 0.5 and not learner._model_stepped
    assert learner._last_best == reference
    assert len(learner._model_cost) == min(rows_before + len(s), int(MODEL_ROWS * n_coefficients(P)))  # the data kept
    s = learner.ask()
    np.testing.assert_array_equal(s[0], start_mean)
    eps, c = s - start_mean, _costs(s)
    p, _ = probabilities(c.sum(axis=1), learner.h)
    learner.tell(s, c)
    assert learner._model_stepped  # a new step, from PI^BB-CMA's update of this iteration
    np.testing.assert_array_equal(learner._step_from, start_mean + p @ eps)


def test_off_is_the_paper_update_bit_for_bit():
    a, b = _learner(False), make_learner("pibb-cma", n_params=P, n_steps=N, n_rollouts=6, lambda_init=1.0, seed=3)
    for _ in range(40):
        sa, sb = a.ask(), b.ask()
        np.testing.assert_array_equal(sa, sb)
        a.tell(sa, _costs(sa))
        b.tell(sb, _costs(sb))
    assert "model_rows" not in a.state_dict()


def test_a_resume_continues_exactly():
    a = _learner(True)
    for _ in range(5):
        s = a.ask()
        a.tell(s, _costs(s))
    b = _learner(True, seed=99)
    b.load_state_dict(json.loads(json.dumps(a.state_dict())))
    for _ in range(10):
        sa, sb = a.ask(), b.ask()
        np.testing.assert_array_equal(sa, sb)
        a.tell(sa, _costs(sa))
        b.tell(sb, _costs(sb))
    np.testing.assert_array_equal(a.mean, b.mean)


@pytest.mark.parametrize("variant", ["pi2", "pi2-cma", "pibb", "cma-es", "lq-cma-es"])
def test_the_other_variants_refuse_the_option(variant):
    with pytest.raises(
        ValueError, match=rf"option 'quadratic_model' is an option of pibb-cma only, not of variant '{variant}'"
    ):
        check_options(variant, {"quadratic_model": True})


def test_the_option_is_a_boolean():
    with pytest.raises(ValueError, match="quadratic_model must be true or false, got 1"):
        _learner(False, quadratic_model=1)


@pytest.mark.ros
def test_pipeline_costs_equal_the_in_process_runner(ros_env, tmp_path):
    """15 updates of K = 20 on discrete_2d: the model steps from update 12 on (P = 20)."""
    options = {"n_rollouts": 20, "quadratic_model": True}
    ros, ref = through_ros_and_in_process(
        "pibb-cma", options, env=ros_env, result=tmp_path / "result.json", updates=15, seed=3
    )
    assert ros["costs"] == ref.costs and ros["final_theta"] == ref.final_theta  # bit for bit
    assert ref.costs[-1] < 1.01 * min(ref.costs[:12])  # and the model did its step
