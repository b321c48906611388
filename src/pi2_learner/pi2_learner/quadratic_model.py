"""A global quadratic model of the total cost, fitted to the rollouts evaluated so far (the surrogate
of lq-CMA-ES, Hansen 2019, and of MORE, Abdolmaleki et al. 2015), and the step of the mean to its
minimum within a trust region (as in Powell's NEWUOA).  Pure numpy.

In coordinates z = L⁻¹(θ − m) (m the mean, Σ = L Lᵀ the exploration's covariance):

    J(θ) ≈ c + bᵀz + ½ zᵀ A z                 fitted by least squares to (θ_k, J_k), k = 1 … M
    z*   = argmin of the model within ‖z‖ ≤ ρ   (−A⁻¹b where A is positive definite and it is inside)

so the step is measured in the exploration's own units (ρ = ``radius``: a step of ρ standard
deviations).  The model has 1 + P + P(P+1)/2 coefficients; fewer rows than that give no model.
For the paper's tasks the trajectory is affine in θ and the costs are (piecewise) quadratic in
the trajectory, so the model is exact (discrete) or nearly so (rhythmic, a squared hinge).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["QuadraticFit", "n_coefficients", "fit_quadratic", "model_step"]


def n_coefficients(p: int) -> int:
    """1 + P + P(P+1)/2: a full quadratic in P variables."""
    return 1 + p + p * (p + 1) // 2


@dataclass(frozen=True)
class QuadraticFit:
    c: float
    b: np.ndarray  # (P,)
    A: np.ndarray  # (P, P) symmetric Hessian
    rms: float  # root mean square residual of the fit
    spread: float  # standard deviation of the fitted costs


def _features(Z: np.ndarray) -> np.ndarray:
    """[1, z, z_i z_j (i ≤ j)] per row (the off-diagonal products once)."""
    iu = np.triu_indices(Z.shape[1])
    return np.hstack([np.ones((len(Z), 1)), Z, Z[:, iu[0]] * Z[:, iu[1]]])


def fit_quadratic(Z: np.ndarray, y: np.ndarray) -> QuadraticFit | None:
    """The least-squares quadratic through (Z (M, P), y (M,)); None with fewer rows than coefficients."""
    M, P = Z.shape
    if M < n_coefficients(P):
        return None
    F = _features(Z)
    scale = np.abs(F).max(axis=0)
    scale[scale == 0] = 1.0
    coef, *_ = np.linalg.lstsq(F / scale, y, rcond=None)
    coef = coef / scale
    iu = np.triu_indices(P)
    H = np.zeros((P, P))
    H[iu] = coef[1 + P :]
    A = H + H.T  # ½ zᵀAz = Σ_{i≤j} h_ij z_i z_j
    resid = F @ coef - y
    return QuadraticFit(float(coef[0]), coef[1 : 1 + P], A, float(np.sqrt(np.mean(resid**2))), float(np.std(y)))


def model_step(fit: QuadraticFit, radius: float) -> np.ndarray:
    """The model's minimum within ‖z‖ ≤ radius (the trust-region subproblem, Moré & Sorensen):
    z = −(A + μI)⁻¹ b with μ ≥ max(0, −λ_min(A)) the smallest that keeps ‖z‖ ≤ radius (found by
    bisection on the eigendecomposition of A; the "hard case" is not treated)."""
    vals, vecs = np.linalg.eigh(0.5 * (fit.A + fit.A.T))
    g = vecs.T @ fit.b

    def step(mu: float) -> np.ndarray:
        return -(g / (vals + mu))

    lo = max(0.0, -float(vals[0]))
    if vals[0] > 0:
        z = step(0.0)
        if np.linalg.norm(z) <= radius:
            return vecs @ z
    lo = lo * (1 + 1e-12) + 1e-300
    hi = lo + np.linalg.norm(g) / radius + abs(float(vals[-1])) + 1e-300
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if np.linalg.norm(step(mid)) > radius:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return vecs @ step(hi)
