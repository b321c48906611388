"""The learners (pi2, pi2-cma, pibb, pibb-cma, cma-es, lq-cma-es) behind the ask/tell contract:
sampling, the update rules against independent re-implementations of the published equations
(Theodorou et al. 2010; Stulp & Sigaud 2012; André, Santos, Costa), exploration schedules,
reproducibility, learning on the four tasks, argument validation (convergence.py: test_convergence.py)."""

from __future__ import annotations

import math

import core_helpers as H
import numpy as np
import pytest

from dmp_executor import DiscreteDmp
from pi2_learner import VARIANTS, make_learner
from pi2_learner.experiment import learner_for_task
from pi2_learner.learner import DEFAULT_FLOOR, DEFAULT_RELATIVE_FLOOR, cost_to_go, floor_eigenvalues, probabilities

ALL = H.VARIANT_NAMES


def test_the_variants_are_registered():
    assert set(VARIANTS) == set(ALL)


def _small_dmp():
    return DiscreteDmp(start=[0.0, 1.0], goal=[1.0, -1.0], n_kernels=4, n_steps=20, duration=1.0)


def _make(variant, *, K=8, lam=4.0, seed=0, dmp=None, **kw):
    dmp = dmp or _small_dmp()
    return make_learner(
        variant,
        n_params=dmp.n_params,
        n_steps=dmp.n_steps,
        n_rollouts=K,
        lambda_init=lam,
        seed=seed,
        basis=dmp.basis(),
        **kw,
    )


def _quadratic_costs(samples, n_steps, target=3.0):
    """A smooth per-step cost (K, N) of the samples: the distance to a target, spread over steps."""
    s = np.asarray(samples)
    if s.ndim == 3:
        per = ((s - target) ** 2).sum(-1)  # (K, N)
    else:
        per = np.repeat(((s - target) ** 2).sum(-1)[:, None], n_steps, axis=1)
    return per / n_steps + 0.01 * np.arange(n_steps)[None]


# ---------------------------------------------------------------------------------------------
# ask()
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ALL)
def test_ask_shape_and_noiseless_sample_zero(variant):
    dmp = _small_dmp()
    theta0 = np.linspace(-1, 1, dmp.n_params)
    learner = _make(variant, K=8, theta_init=theta0)
    np.testing.assert_array_equal(learner.mean, theta0)
    s = learner.ask()
    want = (8, dmp.n_steps, dmp.n_params) if variant == "pi2" else (8, dmp.n_params)
    assert s.shape == want == learner.sample_shape
    if variant == "pi2":
        np.testing.assert_array_equal(s[0], np.broadcast_to(learner.mean, s[0].shape))
    else:
        np.testing.assert_array_equal(s[0], learner.mean)
    np.testing.assert_array_equal(learner.mean, theta0)  # asking does not move the mean
    # the other samples are noisy, and different from each other
    rest = s[1:].reshape(7, -1)
    assert np.all(np.abs(rest - np.broadcast_to(s[0].reshape(-1), rest.shape)).max(axis=1) > 0)
    assert len({r.tobytes() for r in rest}) == 7


@pytest.mark.parametrize("variant", ALL)
def test_initial_exploration_is_lambda_init_times_identity(variant):
    learner = _make(variant, lam=7.0)
    # pycma tilts its initial C by exp(1e-4·i/P) "to prevent equal eigenvalues" (cma/sampler.py)
    rtol = 1e-4 if variant in ("cma-es", "lq-cma-es") else 1e-14
    np.testing.assert_allclose(learner.covariance, 7.0 * np.eye(learner.n_params), rtol=rtol, atol=0)
    assert learner.exploration == pytest.approx(7.0, rel=rtol)


@pytest.mark.parametrize("variant", ["pi2-cma", "pibb", "pibb-cma", "pi2"])
def test_samples_follow_the_covariance(variant):
    """The empirical covariance of many noise draws matches Σ (λ_init·I here)."""
    dmp = _small_dmp()
    learner = _make(variant, K=4000, lam=9.0, dmp=dmp)
    s = learner.ask()
    eps = (s[1:] - learner.mean).reshape(-1, dmp.n_params)
    cov = eps.T @ eps / eps.shape[0]
    # standard error of a variance estimate: σ²·sqrt(2/n)
    assert np.max(np.abs(cov - 9.0 * np.eye(dmp.n_params))) < 9.0 * 6 * math.sqrt(2 / eps.shape[0])


@pytest.mark.parametrize("variant", ALL)
@pytest.mark.parametrize("task_name", ["discrete_3d", "rhythmic_2d"])
def test_noiseless_rollout_cost_equals_evaluating_the_mean_alone(variant, task_name):
    task = H.cached_task(task_name)
    learner = learner_for_task(task, variant, n_rollouts=6, lambda_init=100.0, seed=1)
    for _ in range(3):  # also after the mean has moved
        s = learner.ask()
        _, c = task.evaluate(s)
        alone = task.evaluate(learner.mean[None])[1]
        if variant == "pi2":  # per-step path versus the constant path: equal to rounding
            np.testing.assert_allclose(c[0], alone[0], rtol=1e-9)
        else:
            np.testing.assert_array_equal(c[0], alone[0])
        learner.tell(s, c)


# ---------------------------------------------------------------------------------------------
# tell(): the update rules
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ALL)
def test_all_equal_costs_leave_the_mean_unchanged(variant):
    """learner.py: 'Where all K costs are equal they carry no information: ... leaves the mean
    unchanged'.  (pycma recombines the samples anyway — see the report.)"""
    learner = _make(variant, K=8)
    for _u in range(3):
        s = learner.ask()
        learner.tell(s, _quadratic_costs(s, learner.n_steps))  # move away from 0 first
    mean = learner.mean.copy()
    cov = learner.covariance.copy()
    s = learner.ask()
    if variant in ("cma-es", "lq-cma-es"):  # pycma's ask() may refresh its decomposition of C: compare from there
        cov = learner.covariance.copy()
        generation = learner.es.countiter
    learner.tell(s, np.full((8, learner.n_steps), 5.0))
    assert np.array_equal(learner.mean, mean), (
        f"{variant}: equal costs moved the mean by {np.max(np.abs(learner.mean - mean)):.3g}"
    )
    if variant == "pibb":  # its schedule, not the costs, sets the exploration: Σ ← γ Σ regardless
        np.testing.assert_allclose(learner.covariance, learner.decay * cov, rtol=1e-15, atol=0)
    else:  # the others adapt Σ from the costs: with no information, Σ stays
        np.testing.assert_array_equal(learner.covariance, cov)
    if variant in ("cma-es", "lq-cma-es"):
        assert learner.es.countiter == generation  # the adapter skipped pycma's tell


def _ref_probabilities(S, h):
    S = np.asarray(S, float)
    lo, hi = S.min(axis=0), S.max(axis=0)
    out = np.empty_like(S)
    for col in range(S.shape[1] if S.ndim == 2 else 1):
        s = S[:, col] if S.ndim == 2 else S
        if hi.flat[col] == lo.flat[col]:
            p = np.full(s.shape, 1.0 / s.size)
        else:
            e = np.array([math.exp(-h * (v - lo.flat[col]) / (hi.flat[col] - lo.flat[col])) for v in s])
            p = e / e.sum()
        if S.ndim == 2:
            out[:, col] = p
        else:
            out[:] = p
    return out


def _random_batch(learner, rng):
    s = learner.ask()
    c = rng.gamma(2.0, 1.0, (learner.n_rollouts, learner.n_steps))
    return s, c


def test_pibb_update_matches_stulp_sigaud():
    """θ ← θ + Σ_k P_k ε_k with P_k from the total costs; Σ ← γ Σ."""
    rng = np.random.default_rng(0)
    learner = _make("pibb", K=9, decay=0.9)
    mean, cov = learner.mean.copy(), learner.covariance.copy()
    s, c = _random_batch(learner, rng)
    P = _ref_probabilities(c.sum(1), 10.0)
    learner.tell(s, c)
    np.testing.assert_allclose(learner.mean, mean + P @ (s - mean), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(learner.covariance, 0.9 * cov, rtol=1e-15)


def test_pibb_cma_update_matches_andre_santos_costa():
    """θ_new = θ + Σ_k P_k ε_k,  Σ_new = Σ_k P_k ε_k ε_kᵀ (around the old mean), floored."""
    rng = np.random.default_rng(1)
    learner = _make("pibb-cma", K=30)  # K > P: no flooring needed
    mean = learner.mean.copy()
    s, c = _random_batch(learner, rng)
    eps = s - mean
    P = _ref_probabilities(c.sum(1), 10.0)
    learner.tell(s, c)
    np.testing.assert_allclose(learner.mean, mean + P @ eps, rtol=1e-12, atol=1e-14)
    ref = sum(P[k] * np.outer(eps[k], eps[k]) for k in range(30))
    np.testing.assert_allclose(learner.covariance, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


def _ref_pi2_time_weights(dmp):
    """w_{i,j,d} = (N − i) ψ_{d,i} / Σ_l (N − l) ψ_{d,l} with ψ the DMP's kernel activations."""
    N = dmp.n_steps
    psi = dmp.kernels(dmp.times)  # (N, D)
    w = np.array([[(N - i) * psi[i, d] for d in range(dmp.n_kernels)] for i in range(N)])
    w = w / w.sum(axis=0)
    return np.broadcast_to(w[:, None, :], (N, dmp.n_dofs, dmp.n_kernels))  # (N, J, D)


def _ref_pi2_mean_step(dmp, eps, S, h=10.0):
    """Theodorou et al. 2010, Table 1: δθ_i = Σ_k P_{k,i} M_i ε_{k,i} with
    M_i = R⁻¹ g gᵀ/(gᵀ R⁻¹ g) per DOF, R = R_e·I;
    [δθ]_{j,d} = Σ_i (N − i) ψ_{d,i} [δθ_i]_{j,d} / Σ_i (N − i) ψ_{d,i}.
    eps: (K, N, J, D) (per-step noise) or (K, J, D) (constant noise)."""
    K, N, J, D = eps.shape[0], dmp.n_steps, dmp.n_dofs, dmp.n_kernels
    R = 1.0 * np.eye(D)
    Rinv = np.linalg.inv(R)
    delta = np.zeros((N, J, D))
    for i in range(N):
        if np.all(S[:, i] == S[0, i]):
            continue  # uninformative step: δθ_i = 0
        P = _ref_probabilities(S[:, i], h)
        for j in range(J):
            g = dmp.basis()[i, j]
            M = Rinv @ np.outer(g, g) / (g @ Rinv @ g)
            e = eps[:, i, j] if eps.ndim == 4 else eps[:, j]
            delta[i, j] = sum(P[k] * (M @ e[k]) for k in range(K))
    w = _ref_pi2_time_weights(dmp)
    return (w * delta).sum(axis=0).reshape(-1)


@pytest.mark.parametrize("flat_tail", [False, True])
def test_pi2_cma_update_matches_its_documented_equations(flat_tail):
    """pi2_cma.py (its own reading of Stulp & Sigaud 2012): PI²'s projected, kernel- and
    time-weighted δθ with noise constant per rollout; Σ_i = Σ_k P_{k,i} ε_k ε_kᵀ per step and
    Σ_new[a, b] = Σ_i √(w_{i,a} w_{i,b}) Σ_i[a, b]; uninformative steps keep Σ_i = Σ."""
    rng = np.random.default_rng(2)
    dmp = _small_dmp()
    learner = _make("pi2-cma", K=30, dmp=dmp)
    for _ in range(2):
        learner.tell(*_random_batch(learner, rng))
    mean, cov = learner.mean.copy(), learner.covariance.copy()
    s, c = _random_batch(learner, rng)
    N, P = learner.n_steps, learner.n_params
    if flat_tail:  # the last 8 steps' costs-to-go are the same for every rollout
        c[:, N - 8 :] = 1.0
    eps = s - mean
    S = np.array([[c[k, i:].sum() for i in range(N)] for k in range(30)])
    theta_new = mean + _ref_pi2_mean_step(dmp, eps.reshape(30, dmp.n_dofs, dmp.n_kernels), S)
    w = _ref_pi2_time_weights(dmp).reshape(N, P)
    cov_new = np.zeros((P, P))
    for i in range(N):
        if np.all(S[:, i] == S[0, i]):
            cov_i = cov
        else:
            Pk = _ref_probabilities(S[:, i], 10.0)
            cov_i = sum(Pk[k] * np.outer(eps[k], eps[k]) for k in range(30))
        cov_new += np.sqrt(np.outer(w[i], w[i])) * cov_i
    learner.tell(s, c)
    np.testing.assert_allclose(learner.mean, theta_new, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(learner.covariance, cov_new, rtol=1e-9, atol=1e-12 * np.abs(cov_new).max())


def test_pi2_update_matches_theodorou():
    rng = np.random.default_rng(3)
    dmp = _small_dmp()
    learner = _make("pi2", K=12, dmp=dmp)
    mean = learner.mean.copy()
    s, c = _random_batch(learner, rng)
    c[:, -3:] = 2.0  # some uninformative steps too
    eps = (s - mean).reshape(12, dmp.n_steps, dmp.n_dofs, dmp.n_kernels)
    S = np.array([[c[k, i:].sum() for i in range(dmp.n_steps)] for k in range(12)])  # S_{k,i} = Σ_{l≥i} C_{k,l}
    upd = _ref_pi2_mean_step(dmp, eps, S)
    learner.tell(s, c)
    np.testing.assert_allclose(learner.mean, mean + upd, rtol=1e-10, atol=1e-13)


def test_pi2_noise_orthogonal_to_the_basis_does_not_move_the_mean():
    """PI² projects every step's noise onto g_i: noise ⊥ every g_{i,j} contributes nothing."""
    dmp = _small_dmp()
    learner = _make("pi2", K=10, dmp=dmp)
    rng = np.random.default_rng(4)
    g = dmp.basis()  # (N, J, D)
    eps = rng.normal(0, 3, (10, dmp.n_steps, dmp.n_dofs, dmp.n_kernels))
    gh = g / np.linalg.norm(g, axis=-1, keepdims=True)
    orth = eps - np.einsum("kijd,ijd->kij", eps, gh)[..., None] * gh
    orth[0] = 0.0
    assert np.max(np.abs(np.einsum("kijd,ijd->kij", orth, g))) < 1e-12
    mean = learner.mean.copy()
    learner.ask()
    samples = mean + orth.reshape(10, dmp.n_steps, -1)
    costs = rng.gamma(2.0, 1.0, (10, dmp.n_steps))
    learner.tell(samples, costs)
    np.testing.assert_allclose(learner.mean, mean, atol=1e-12)
    # the parallel component does move it
    par = (eps - orth).reshape(10, dmp.n_steps, -1)
    par[0] = 0.0
    learner.tell(mean + par, costs)
    assert np.max(np.abs(learner.mean - mean)) > 1e-3


@pytest.mark.parametrize("variant", ALL)
def test_update_does_not_depend_on_the_order_of_the_rollouts(variant):
    """tell(samples, costs) pairs each sample with its cost: permuting the rollouts (as an
    executor pool returning them out of order would) must give the same update."""

    def run(perm):
        learner = _make(variant, K=8, seed=5)
        s = learner.ask()
        c = _quadratic_costs(s, learner.n_steps)
        learner.tell(s[perm], c[perm])
        return learner.mean

    perm = np.array([0, 3, 1, 7, 2, 6, 4, 5])
    a, b = run(np.arange(8)), run(perm)
    np.testing.assert_allclose(
        b, a, rtol=1e-12, atol=1e-12, err_msg=f"{variant}: the update depends on the order of the rollouts"
    )


@pytest.mark.parametrize("variant", ["pi2-cma", "pibb-cma"])
@pytest.mark.parametrize("floor", [None, 0.5])
def test_eigenvalue_floor_holds_after_many_updates(variant, floor):
    """K = 5 < P = 8: the weighted sample covariance is rank deficient at every update, so the
    floor is what keeps exploration alive (the absolute floor alone: relative bound 0)."""
    learner = _make(variant, K=5, lam=4.0, eigenvalue_floor=floor, eigenvalue_floor_relative=0.0)
    f = DEFAULT_FLOOR * 4.0 if floor is None else floor  # documented default: DEFAULT_FLOOR·λ_init
    assert learner.eigenvalue_floor == pytest.approx(f)
    floored = False
    for _ in range(60):
        s = learner.ask()
        learner.tell(s, _quadratic_costs(s, learner.n_steps))
        vals = np.linalg.eigvalsh(learner.covariance)
        assert vals.min() >= f * (1 - 1e-9) - 1e-15 * vals.max()
        floored |= bool(np.isclose(vals.min(), f, rtol=1e-6, atol=0.0))
        np.testing.assert_allclose(learner.covariance, learner.covariance.T, rtol=0, atol=1e-12 * vals.max())
    assert floored  # the floor was actually reached


@pytest.mark.parametrize("variant", ["pi2-cma", "pibb-cma"])
@pytest.mark.parametrize("relative", [None, 0.05])
def test_relative_eigenvalue_bound_holds_after_many_updates(variant, relative):
    """With the relative bound r, every update's Σ has λ_min ≥ r·λ_max (the absolute floor far
    below), and the bound is reached: the rank-deficient updates would go below it."""
    learner = _make(variant, K=5, lam=4.0, eigenvalue_floor=1e-12, eigenvalue_floor_relative=relative)
    r = DEFAULT_RELATIVE_FLOOR if relative is None else relative
    assert learner.eigenvalue_floor_relative == r
    reached = False
    for _ in range(60):
        s = learner.ask()
        learner.tell(s, _quadratic_costs(s, learner.n_steps))
        vals = np.linalg.eigvalsh(learner.covariance)
        assert vals.min() >= r * vals.max() * (1 - 1e-9)
        reached |= bool(np.isclose(vals.min(), r * vals.max(), rtol=1e-6, atol=0.0))
    assert reached


@pytest.mark.parametrize("bad", [-0.1, 1.0, float("nan"), "x"])
def test_relative_bound_out_of_range_is_refused(bad):
    with pytest.raises(ValueError, match=r"eigenvalue_floor_relative must be a number in \[0, 1\)"):
        _make("pibb-cma", eigenvalue_floor_relative=bad)


def test_floor_eigenvalues():
    rng = np.random.default_rng(6)
    Q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    vals = np.array([3.0, 1.0, 1e-3, 0.0, -0.5])
    cov = (Q * vals) @ Q.T
    out = floor_eigenvalues(cov, 0.1)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(out)), [0.1, 0.1, 0.1, 1.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(out @ Q[:, 0], 3.0 * Q[:, 0], atol=1e-12)  # eigenvectors kept
    ok = (Q * np.array([3.0, 2.0, 1.0, 0.5, 0.2])) @ Q.T
    np.testing.assert_allclose(floor_eigenvalues(ok, 0.1), ok, atol=1e-15)
    # relative bound: max(0.1, 0.5·3) = 1.5 wins over the absolute floor
    out = floor_eigenvalues(cov, 0.1, 0.5)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(out)), [1.5, 1.5, 1.5, 1.5, 3.0], atol=1e-12)
    np.testing.assert_allclose(out @ Q[:, 0], 3.0 * Q[:, 0], atol=1e-12)
    # absolute floor wins where it is the larger: max(0.1, 0.01·3) = 0.1
    out = floor_eigenvalues(cov, 0.1, 0.01)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(out)), [0.1, 0.1, 0.1, 1.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(floor_eigenvalues(ok, 0.1, 0.05), ok, atol=1e-15)  # within both bounds


@pytest.mark.parametrize("decay", [0.99, 0.8])
def test_pibb_exploration_decays_even_when_all_costs_are_equal(decay):
    """Σ ← γ Σ is PI^BB's schedule, once per update, whatever the costs: equal costs keep the mean
    (they carry no information) but not the exploration."""
    learner = _make("pibb", K=6, lam=5.0, decay=decay)
    rng = np.random.default_rng(7)
    learner.tell(*_random_batch(learner, rng))  # move the mean away from θ_init first
    for u in range(2, 7):
        mean = learner.mean.copy()
        s = learner.ask()
        learner.tell(s, np.full((6, learner.n_steps), 3.0))
        np.testing.assert_array_equal(learner.mean, mean)
        assert learner.exploration == pytest.approx(5.0 * decay**u, rel=1e-12)
        np.testing.assert_allclose(learner.covariance, 5.0 * decay**u * np.eye(learner.n_params), rtol=1e-12)


@pytest.mark.parametrize("decay", [0.99, 0.8])
def test_pibb_exploration_decays_geometrically(decay):
    learner = _make("pibb", K=6, lam=5.0, decay=decay)
    rng = np.random.default_rng(7)
    for u in range(1, 41):
        learner.tell(*_random_batch(learner, rng))
        assert learner.exploration == pytest.approx(5.0 * decay**u, rel=1e-12)
        np.testing.assert_allclose(learner.covariance, 5.0 * decay**u * np.eye(learner.n_params), rtol=1e-12)


def test_pi2_exploration_stays_lambda_init_identity():
    learner = _make("pi2", K=6, lam=5.0)
    rng = np.random.default_rng(8)
    for _ in range(20):
        learner.tell(*_random_batch(learner, rng))
        np.testing.assert_array_equal(learner.covariance, 5.0 * np.eye(learner.n_params))
    assert learner.exploration == 5.0
    # and the samples keep that spread
    s = _make("pi2", K=400, lam=5.0).ask()
    assert np.var(s[1:]) == pytest.approx(5.0, rel=0.05)


def test_cma_es_initial_step_size_is_sqrt_lambda():
    learner = _make("cma-es", lam=9.0)
    assert learner.es.sigma == pytest.approx(3.0, rel=1e-14)
    np.testing.assert_allclose(learner.covariance, 9.0 * np.eye(learner.n_params), rtol=1e-4, atol=0)


def test_setting_cma_es_covariance_is_refused_not_ignored():
    """pycma owns σ and C: a covariance set from outside would be silently dropped, so it is refused."""
    learner = _make("cma-es", lam=9.0)
    before = learner.covariance.copy()
    with pytest.raises(AttributeError, match="pycma"):
        learner.covariance = np.eye(learner.n_params)
    np.testing.assert_array_equal(learner.covariance, before)
    pibb = _make("pibb", lam=9.0)  # the others' Σ is theirs to set
    pibb.covariance = 2.0 * np.eye(pibb.n_params)
    assert pibb.exploration == 2.0


# ---------------------------------------------------------------------------------------------
# probabilities() and cost_to_go()
# ---------------------------------------------------------------------------------------------
def test_cost_to_go_is_the_tail_sum():
    c = np.random.default_rng(9).normal(size=(4, 7))
    S = cost_to_go(c)
    np.testing.assert_allclose(S, [[c[k, i:].sum() for i in range(7)] for k in range(4)], rtol=1e-13)


def test_probabilities_columns_sum_to_one_and_order_by_cost():
    rng = np.random.default_rng(10)
    S = rng.gamma(2.0, 1.0, (12, 6))
    P, informative = probabilities(S, 10.0)
    assert informative.all()
    np.testing.assert_allclose(P.sum(axis=0), 1.0, rtol=1e-14)
    np.testing.assert_array_equal(np.argmax(P, axis=0), np.argmin(S, axis=0))
    np.testing.assert_array_equal(np.argmin(P, axis=0), np.argmax(S, axis=0))
    # monotone: a lower cost never gets a lower weight
    for col in range(6):
        o = np.argsort(S[:, col])
        assert np.all(np.diff(P[o, col]) <= 0)
    np.testing.assert_allclose(P, _ref_probabilities(S, 10.0), rtol=1e-12)


@pytest.mark.parametrize("h", [1.0, 10.0, 30.0])
def test_probabilities_h_scaling(h):
    """log(P_k / P_best) = −h (S_k − min S)/(max S − min S): the worst rollout gets e^{−h} of the
    best's weight, whatever the cost scale (invariant to S → aS + b, a > 0)."""
    S = np.random.default_rng(11).normal(size=(9,))
    P, _ = probabilities(S, h)
    scaled = (S - S.min()) / (S.max() - S.min())
    np.testing.assert_allclose(np.log(P / P.max()), -h * scaled, atol=1e-12)
    assert P.min() / P.max() == pytest.approx(math.exp(-h), rel=1e-12)
    P2, _ = probabilities(1e10 * S + 3e12, h)
    np.testing.assert_allclose(P2, P, rtol=1e-6)


def test_probabilities_uninformative_columns_are_uniform():
    S = np.array([[1.0, 2.0], [1.0, 3.0], [1.0, 5.0]])
    P, informative = probabilities(S, 10.0)
    np.testing.assert_array_equal(informative, [False, True])
    np.testing.assert_allclose(P[:, 0], 1 / 3)
    p1, flag = probabilities(np.array([4.0, 4.0, 4.0, 4.0]), 10.0)
    assert not flag and np.allclose(p1, 0.25)


# ---------------------------------------------------------------------------------------------
# Reproducibility and checkpoints
# ---------------------------------------------------------------------------------------------
def _trace(variant, seed, task_name="discrete_2d", updates=8):
    r = H.learning_loop(
        H.cached_task(task_name),
        variant,
        updates=updates,
        n_rollouts=10,
        lambda_init=100.0,
        seed=seed,
        keep_samples=True,
    )
    return np.stack(r["samples"]), np.stack(r["batch_costs"]), r["mean"]


@pytest.mark.parametrize("variant", ALL)
def test_same_seed_reproduces_bit_for_bit_and_other_seeds_differ(variant):
    s1, c1, m1 = _trace(variant, 123)
    s2, c2, m2 = _trace(variant, 123)
    assert np.array_equal(s1, s2) and np.array_equal(c1, c2) and np.array_equal(m1, m2)
    s3, c3, _ = _trace(variant, 124)
    assert not np.array_equal(s3[0, 1:], s1[0, 1:])
    assert not np.array_equal(c3, c1)


@pytest.mark.parametrize("variant", ALL)
def test_reproducible_despite_other_users_of_numpys_global_random_state(variant):
    def run(interfere):
        learner = _make(variant, K=6, seed=42)
        out = []
        for u in range(5):
            if interfere:
                np.random.seed(1000 + u)
                np.random.standard_normal(17)
            s = learner.ask()
            out.append(s)
            learner.tell(s, _quadratic_costs(s, learner.n_steps))
        return np.stack(out)

    state = np.random.get_state()
    try:
        assert np.array_equal(run(False), run(True))
    finally:
        np.random.set_state(state)


@pytest.mark.parametrize("variant", ["pi2", "pi2-cma", "pibb", "pibb-cma"])
def test_state_dict_continues_exactly(variant):
    import json

    learner = _make(variant, K=6, seed=3)
    for _ in range(3):
        s = learner.ask()
        learner.tell(s, _quadratic_costs(s, learner.n_steps))
    state = json.loads(json.dumps(learner.state_dict()))
    ref = []
    for _ in range(3):
        s = learner.ask()
        ref.append(s)
        learner.tell(s, _quadratic_costs(s, learner.n_steps))
    other = _make(variant, K=6, seed=999)
    other.load_state_dict(state)
    for r in ref:
        s = other.ask()
        np.testing.assert_array_equal(s, r)
        other.tell(s, _quadratic_costs(s, other.n_steps))
    np.testing.assert_array_equal(other.mean, learner.mean)
    with pytest.raises(ValueError, match="variant"):
        _make("pibb" if variant != "pibb" else "pi2-cma").load_state_dict(state)


# ---------------------------------------------------------------------------------------------
# Learning on the four tasks (50 updates, K = 50, λ_init = 100)
# ---------------------------------------------------------------------------------------------
# The factor by which the noiseless cost must fall within the short budget.  Vanilla PI² (constant
# exploration, noise per time step, projected) is by far the slowest: measured ≈ 2×; the others
# ≥ 3× (PI²-CMA, PI^BB-CMA) and ≥ 10× (PI^BB, CMA-ES) over seeds 0–4.
MIN_FACTOR = {"pi2": 1.3, "pi2-cma": 2.0, "pibb": 5.0, "pibb-cma": 2.0, "cma-es": 5.0, "lq-cma-es": 2.0}


@pytest.mark.parametrize("variant", ALL)
@pytest.mark.parametrize("task_name", H.TASK_NAMES)
def test_every_variant_lowers_the_cost_of_every_task(task_name, variant):
    run = H.short_run(task_name, variant)
    c = run["costs"]
    assert len(c) == H.LEARN_UPDATES + 1 and np.all(np.isfinite(c))
    initial = H.total_cost(H.cached_task(task_name), np.zeros((1, H.cached_task(task_name).n_params)))[0]
    assert c[0] == pytest.approx(initial, rel=1e-9)
    factor = c[0] / c[-1]
    assert factor > MIN_FACTOR[variant], f"{variant} on {task_name}: only {factor:.3g}× lower"


# ---------------------------------------------------------------------------------------------
# Bad arguments
# ---------------------------------------------------------------------------------------------
def test_unknown_variant_lists_all_five():
    with pytest.raises(ValueError) as info:
        make_learner("pi3", n_params=4, lambda_init=1.0)
    msg = str(info.value)
    assert "'pi3'" in msg and "variant" in msg
    for name in ALL:
        assert name in msg


@pytest.mark.parametrize("variant", ALL)
@pytest.mark.parametrize("K", [1, 0, -3])
def test_too_few_rollouts(variant, K):
    with pytest.raises(ValueError, match=rf"n_rollouts.*>= 2.*got {K}"):
        _make(variant, K=K)


@pytest.mark.parametrize("variant", ALL)
@pytest.mark.parametrize("K", [2, 3])
def test_the_smallest_allowed_batch_works_or_is_rejected_clearly(variant, K):
    """K >= 2 is documented as allowed for the PI² family; cma-es needs K >= 4 (pycma's population
    of at least 3 besides the noiseless rollout) and must say so up front, naming n_rollouts and the
    bound, rather than fail inside the library on the first update."""
    if variant == "cma-es":
        with pytest.raises(ValueError, match=rf"n_rollouts \(K\) must be an integer >= 4 for cma-es.*got {K}"):
            _make(variant, K=K)
        learner = _make(variant, K=4)  # the bound itself is allowed
    else:
        learner = _make(variant, K=K)
    start = learner.mean.copy()
    for _ in range(3 if variant != "lq-cma-es" else 3 * learner.es.popsize):  # lq: a generation in batches
        s = learner.ask()
        learner.tell(s, _quadratic_costs(s, learner.n_steps))
    assert np.all(np.isfinite(learner.mean)) and np.all(np.isfinite(learner.covariance))
    assert not np.array_equal(learner.mean, start)  # the tiny batches did update


@pytest.mark.parametrize("variant", ALL)
@pytest.mark.parametrize("lam", [0.0, -1.0, float("nan"), float("inf"), "big"])
def test_bad_lambda_init(variant, lam):
    with pytest.raises(ValueError, match=r"lambda_init must be a (finite )?number > 0, got"):
        _make(variant, lam=lam)


@pytest.mark.parametrize("variant", ALL)
def test_theta_init_of_the_wrong_size(variant):
    with pytest.raises(ValueError, match=r"theta_init must have P = J·D = 8 .*got 5"):
        _make(variant, theta_init=np.zeros(5))
    with pytest.raises(ValueError, match="theta_init"):
        _make(variant, theta_init=[np.nan] * 8)


@pytest.mark.parametrize("variant", ALL)
def test_tell_rejects_wrong_shapes_and_nan(variant):
    learner = _make(variant, K=6)
    s = learner.ask()
    c = _quadratic_costs(s, learner.n_steps)
    with pytest.raises(ValueError, match=r"samples must have shape"):
        learner.tell(s[:5], c)
    with pytest.raises(ValueError, match=r"samples must have shape"):
        learner.tell(s[..., :-1], c)
    with pytest.raises(ValueError, match=r"costs must have shape \(K, N\) = \(6, 20\), got \(6, 19\)"):
        learner.tell(s, c[:, :-1])
    with pytest.raises(ValueError, match=r"costs must have shape"):
        learner.tell(s, c.sum(axis=1))
    bad = c.copy()
    bad[2, 3] = np.nan
    with pytest.raises(ValueError, match=r"NaN"):
        learner.tell(s, bad)
    bad[2, 3] = np.inf
    with pytest.raises(ValueError, match=r"inf"):
        learner.tell(s, bad)
    mean = learner.mean.copy()
    learner.tell(s, c)  # a rejected tell does not spoil the learner
    assert learner.updates == 1 and np.all(np.isfinite(learner.mean))
    assert not np.array_equal(mean, learner.mean)


def test_pi2_needs_a_basis_of_the_right_shape():
    with pytest.raises(ValueError, match="basis"):
        make_learner("pi2", n_params=8, n_steps=20, lambda_init=1.0)
    with pytest.raises(ValueError, match=r"basis must have shape \(N, J, D\)"):
        make_learner("pi2", n_params=8, n_steps=20, lambda_init=1.0, basis=np.ones((19, 2, 4)))


def test_other_bad_learner_arguments():
    with pytest.raises(ValueError, match="decay"):
        _make("pibb", decay=1.5)
    with pytest.raises(ValueError, match="decay"):
        _make("pibb", decay=0.0)
    with pytest.raises(ValueError, match="eigenvalue_floor"):
        _make("pibb-cma", eigenvalue_floor=-1.0)
    with pytest.raises(ValueError, match=r"\bh\b"):
        _make("pi2-cma", h=0.0)
