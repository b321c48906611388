"""Sampling from a full, non-diagonal Σ: the mean and covariance of many draws, from the definition.

θ_k = θ + ε_k with ε_k ~ N(0, Σ) (learner.py): the noise ε = samples − mean has mean 0 and
covariance E[ε εᵀ] = Σ.  With n independent draws the sample covariance S = εᵀε / n (the mean is
known, 0) has, per entry, the standard error

    se(S_ij) = √((Σ_ii Σ_jj + Σ_ij²) / n)      (Gaussian fourth moments; Σ_ii √(2/n) on the diagonal)

and the sample mean se(ε̄_i) = √(Σ_ii / n).  The checks allow 5 standard errors per entry, with a
fixed seed.  A factor of Σ used the wrong way round (ε = z L with Σ = L Lᵀ gives cov Lᵀ L ≠ Σ once
Σ is not diagonal) is off by many standard errors.
"""

from __future__ import annotations

import numpy as np
import pytest

from pi2_learner import make_learner
from pi2_learner.learner import Learner

P = 6  # parameters: a DMP of 2 DOFs × 3 kernels
N_STEPS = 10
N_DRAWS = 20_000
Z = 5.0  # standard errors allowed per entry


def _full_sigma(seed: int = 7, scale: float = 3.0) -> np.ndarray:
    """A well-conditioned but strongly correlated Σ (|ρ| up to ~0.9)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(P, P))
    sigma = scale * (A @ A.T / P + 0.05 * np.eye(P))
    corr = sigma / np.sqrt(np.outer(np.diag(sigma), np.diag(sigma)))
    assert np.abs(corr - np.eye(P)).max() > 0.5  # really non-diagonal
    return sigma


def _assert_distributed_as(eps: np.ndarray, sigma: np.ndarray) -> None:
    """eps (n, P) are draws of N(0, Σ): mean and every covariance entry within Z standard errors."""
    eps = eps.reshape(-1, sigma.shape[0])
    n = eps.shape[0]
    d = np.diag(sigma)
    mean_se = np.sqrt(d / n)
    assert np.all(np.abs(eps.mean(axis=0)) <= Z * mean_se), (eps.mean(axis=0), mean_se)
    S = eps.T @ eps / n
    se = np.sqrt((np.outer(d, d) + sigma**2) / n)
    bad = np.abs(S - sigma) > Z * se
    assert not bad.any(), f"sample covariance off by {np.max(np.abs(S - sigma) / se):.1f} standard errors"


def test_the_check_itself_rejects_the_transposed_factor():
    """The tolerance is tight enough: draws z Lᵀ pass, z L (covariance Lᵀ L) fail."""
    sigma = _full_sigma()
    L = np.linalg.cholesky(sigma)
    z = np.random.default_rng(0).standard_normal((N_DRAWS, P))
    _assert_distributed_as(z @ L.T, sigma)
    with pytest.raises(AssertionError, match="standard errors"):
        _assert_distributed_as(z @ L, sigma)


def _learner(variant: str, n_rollouts: int, seed: int = 1):
    rng = np.random.default_rng(99)
    basis = np.abs(rng.normal(size=(N_STEPS, 2, 3)))  # any (N, J, D) basis: sampling does not use it
    return make_learner(
        variant,
        n_params=P,
        n_steps=N_STEPS,
        n_rollouts=n_rollouts,
        lambda_init=2.0,
        seed=seed,
        basis=basis,
        theta_init=np.linspace(-3.0, 2.0, P),
    )


def test_the_shared_gaussian_helper_draws_from_a_full_sigma():
    learner = _learner("pibb-cma", n_rollouts=4)
    sigma = _full_sigma()
    learner.covariance = sigma
    _assert_distributed_as(Learner._gaussian(learner, (N_DRAWS,)), sigma)


def test_the_shared_gaussian_helper_draws_from_a_singular_sigma():
    """Σ positive semi-definite of rank 3 < P (a covariance update from K − 1 < P samples): the draws
    lie in Σ's range and still have covariance Σ."""
    rng = np.random.default_rng(5)
    B = rng.normal(size=(P, 3))
    sigma = B @ B.T
    learner = _learner("pibb-cma", n_rollouts=4)
    learner.covariance = sigma
    eps = Learner._gaussian(learner, (N_DRAWS,))
    assert np.all(np.isfinite(eps))
    null = np.linalg.svd(B.T)[2][3:]  # an orthonormal basis of Σ's null space
    assert np.abs(eps @ null.T).max() < 1e-6 * np.abs(eps).max()
    _assert_distributed_as(eps, sigma + 1e-12 * np.eye(P))


@pytest.mark.parametrize("variant", ["pi2", "pi2-cma", "pibb", "pibb-cma"])
def test_ask_draws_its_noise_from_the_learners_full_sigma(variant):
    """Σ set to a known full matrix; the noise of one ask (samples − mean, rollout 0 excluded)."""
    per_step = variant == "pi2"
    K = N_DRAWS // N_STEPS + 1 if per_step else N_DRAWS + 1
    learner = _learner(variant, n_rollouts=K)
    sigma = _full_sigma()
    learner.covariance = sigma
    samples = learner.ask()
    eps = samples - (learner.mean if not per_step else learner.mean[None, None])
    np.testing.assert_array_equal(eps[0], 0.0)  # rollout 0: the mean itself
    _assert_distributed_as(eps[1:], sigma)


def test_cma_es_asks_with_the_covariance_it_reports():
    """cma-es keeps Σ = σ²C in pycma; after updates on a rotated, ill-conditioned quadratic C is full,
    and the noise of ask has the covariance ``learner.covariance`` says."""
    rng = np.random.default_rng(3)
    Q = np.linalg.qr(rng.normal(size=(P, P)))[0]
    H = Q @ np.diag(np.logspace(0, 3, P)) @ Q.T
    learner = _learner("cma-es", n_rollouts=64)
    for _ in range(30):
        s = learner.ask()
        d = s - 1.0
        costs = np.repeat(np.einsum("kp,pq,kq->k", d, H, d)[:, None], N_STEPS, axis=1)
        learner.tell(s, costs)
    # the same strategy, now asked for many samples: pycma's state with a population of N_DRAWS
    sigma = learner.covariance
    corr = sigma / np.sqrt(np.outer(np.diag(sigma), np.diag(sigma)))
    assert np.abs(corr - np.eye(P)).max() > 0.3  # C has become non-diagonal
    draws = []
    while sum(len(x) for x in draws) < N_DRAWS // 4:
        s = learner.ask()
        draws.append(s[1:] - learner.mean)
        np.testing.assert_allclose(learner.covariance, sigma, rtol=0, atol=1e-12 * np.abs(sigma).max())
    _assert_distributed_as(np.vstack(draws), sigma)
