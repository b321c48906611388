"""The exact optimum J* (optimum.py): a true minimiser of the noiseless cost of a constant θ,
checked by perturbation, finite differences, an independent least-squares solve, and against
what the learners reach."""

from __future__ import annotations

import core_helpers as H
import numpy as np
import pytest

from dmp_executor.optimum import exact_optimum


def _cost(task, theta):
    return H.total_cost(task, np.atleast_2d(theta))


@pytest.fixture(scope="module")
def optima():
    return {name: exact_optimum(H.cached_task(name)) for name in H.TASK_NAMES}


@pytest.mark.parametrize("name", H.TASK_NAMES)
def test_optimum_cost_is_the_tasks_own_cost_of_theta_star(name, optima):
    task, opt = H.cached_task(name), optima[name]
    assert opt.theta.shape == (task.n_params,)
    assert opt.cost == pytest.approx(float(_cost(task, opt.theta)[0]), rel=1e-12)
    assert opt.cost < float(_cost(task, np.zeros(task.n_params))[0])
    assert 1 <= opt.active_set_iterations < 100  # the active-set iteration converged


@pytest.mark.parametrize("name", H.TASK_NAMES)
def test_no_perturbation_lowers_the_cost(name, optima):
    """Random directions at several scales (and every coordinate axis) around θ*."""
    task, opt = H.cached_task(name), optima[name]
    rng = np.random.default_rng(0)
    P = task.n_params
    dirs = rng.normal(size=(200, P))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs = np.concatenate([dirs, np.eye(P), -np.eye(P)])
    for scale in (1e-3, 1e-1, 1.0, 10.0, 100.0):
        c = _cost(task, opt.theta + scale * dirs)
        excess = (c - opt.cost) / opt.cost
        assert excess.min() > -1e-12, f"scale {scale}: a perturbation is lower by {-excess.min():.3g}"
        if scale >= 1.0:
            assert excess.min() > 0


@pytest.mark.parametrize("name", H.DISCRETE_TASKS)
def test_gradient_vanishes_at_the_optimum(name, optima):
    """Central differences along every axis: the first-order (odd) part of C(θ* ± h e_p) is
    negligible against the second-order (even) part (exact for the quadratic discrete cost).  The
    rhythmic cost is only C¹ — its second derivative jumps where a limit becomes active — so
    there the odd part need not vanish against the even one; see the active-set test instead."""
    task, opt = H.cached_task(name), optima[name]
    P = task.n_params
    h = 1e-2 * max(1.0, float(np.abs(opt.theta).max()))
    E = np.eye(P)
    cp, cm = _cost(task, opt.theta + h * E), _cost(task, opt.theta - h * E)
    odd = 0.5 * (cp - cm)  # ≈ h ∂C/∂θ_p
    even = 0.5 * (cp + cm) - opt.cost  # ≈ h²/2 ∂²C/∂θ_p²
    assert np.all(even > 0)
    ratio = np.abs(odd) / even
    assert ratio.max() < 1e-5, f"relative gradient {ratio.max():.3g} (axis {ratio.argmax()})"
    # and it is not small by accident: away from θ* the same measure is large
    off = opt.theta + 0.05 * h * np.random.default_rng(1).normal(size=P)
    cp, cm = _cost(task, off + h * E), _cost(task, off - h * E)
    c0 = _cost(task, off)[0]
    assert (np.abs(0.5 * (cp - cm)) / (0.5 * (cp + cm) - c0)).max() > 1e-3


def _affine_map(task):
    """Positions and accelerations as affine functions of θ, from the reference integrator:
    x(θ) = x0 + A θ, columns from unit inputs (the fast path is not used)."""
    P = task.n_params
    r = task.dmp.integrate(np.vstack([np.zeros(P), np.eye(P)]))
    q0, a0 = r.positions[0], r.accelerations[0]
    Aq = (r.positions[1:] - q0).transpose(1, 2, 0)  # (N, J, P)
    Aa = (r.accelerations[1:] - a0).transpose(1, 2, 0)
    return q0, a0, Aq, Aa


@pytest.mark.parametrize("name", H.DISCRETE_TASKS)
def test_discrete_optimum_matches_an_independent_least_squares_solve(name, optima):
    """Eq. (1) for a constant θ is Σ_i 0.5 Q_e |q̈_i|² + 0.5 R_e N |θ|² + 10¹⁰ |q(t_v) − q_v|²:
    one joint least-squares problem over all J·D weights (no per-DOF split)."""
    task, opt = H.cached_task(name), optima[name]
    N, P = task.n_steps, task.n_params
    q0, a0, Aq, Aa = _affine_map(task)
    v = task.cost.via_index
    qv = np.asarray(H.TASK_PARAMS[name]["task.via_point"])
    rows = [np.sqrt(0.5 * 1000.0) * Aa.reshape(-1, P), np.sqrt(0.5 * 1.0 * N) * np.eye(P), np.sqrt(1e10) * Aq[v]]
    rhs = [-np.sqrt(0.5 * 1000.0) * a0.reshape(-1), np.zeros(P), np.sqrt(1e10) * (qv - q0[v])]
    theta = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    c_ref = float(_cost(task, theta)[0])
    assert opt.cost <= c_ref * (1 + 1e-9)
    assert opt.cost == pytest.approx(c_ref, rel=1e-8)
    np.testing.assert_allclose(opt.theta, theta, rtol=1e-6, atol=1e-6 * np.abs(theta).max())


@pytest.mark.parametrize("name", H.RHYTHMIC_TASKS)
def test_rhythmic_optimum_solves_its_own_active_set(name, optima):
    """Optimality of the piecewise-quadratic eq. (2): with the set of penalised steps fixed at what
    θ* produces (phase-0/π steps, plus the steps beyond the limits), θ* is the least-squares
    solution of that quadratic — solved here jointly over all DOFs from the reference integrator."""
    task, opt = H.cached_task(name), optima[name]
    cost = task.cost
    N, P, J = task.n_steps, task.n_params, task.dmp.n_dofs
    q0, a0, Aq, Aa = _affine_map(task)
    q = q0 + Aq @ opt.theta  # (N, J)
    rows = [np.sqrt(500.0) * Aa.reshape(-1, P), np.sqrt(0.5 * N) * np.eye(P)]
    rhs = [-np.sqrt(500.0) * a0.reshape(-1), np.zeros(P)]
    at_max = np.isin(np.arange(N), cost.max_steps)
    at_min = np.isin(np.arange(N), cost.min_steps)
    for j in range(J):
        for steps, target in (
            (at_max | (q[:, j] > cost.q_max[j]), cost.q_max[j]),
            (at_min | (q[:, j] < cost.q_min[j]), cost.q_min[j]),
        ):
            idx = np.flatnonzero(steps)
            rows.append(np.sqrt(1e10) * Aq[idx, j, :])
            rhs.append(np.sqrt(1e10) * (target - q0[idx, j]))
    theta = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    np.testing.assert_allclose(opt.theta, theta, rtol=1e-6, atol=1e-6 * np.abs(theta).max())
    assert opt.cost <= float(_cost(task, theta)[0]) * (1 + 1e-9)
    # what the optimum achieves (a property of the task: the movement starts at rest on its
    # baseline, so the first extrema are missed by ~0.1; the limits are crossed only slightly)
    A = np.asarray(H.TASK_PARAMS[name]["task.amplitude"])
    pos = task.dmp.rollouts(opt.theta).positions
    assert cost.limit_violation(pos)[0] < 0.1 * A.min()
    assert cost.extremum_error(pos)[0] < 0.5 * A.min()


@pytest.mark.parametrize("name", H.TASK_NAMES)
def test_optimum_is_no_larger_than_what_any_learner_reaches(name, optima):
    J = optima[name].cost
    for variant in H.VARIANT_NAMES:
        run = H.short_run(name, variant)
        final = float(_cost(H.cached_task(name), run["mean"])[0])
        assert final == pytest.approx(run["costs"][-1], rel=1e-12)
        assert J <= final * (1 + 1e-12), f"{variant} on {name}: final {final:.6g} < J* {J:.6g}"
        assert J <= np.min(run["costs"]) * (1 + 1e-12)
