"""PI²-CMA (Stulp & Sigaud 2012): PI² with exploration noise constant within a rollout, and
covariance matrix adaptation from the per-step probabilities, averaged over time.

    θ_{k,i} = θ + ε_k                                     (rollout 0 noiseless)
    P_{k,i} from S_{k,i} (see ``learner``)
    θ ← θ + δθ          PI²'s projected, kernel- and time-weighted δθ (see ``pi2``)
    Σ_i = Σ_k P_{k,i} ε_k ε_kᵀ                            (per step)
    Σ_new[a, b] = Σ_i √(w_{i,a} w_{i,b}) Σ_i[a, b]         (time average)

with w_{i,a} = (N − i) ψ_{a,i} / Σ_l (N − l) ψ_{a,l}, the weights of the mean's time average.
Reading: the ICML paper averages both mean and covariance over time; averaging the covariance
with the plain (N − i) weights while the mean uses the kernel-weighted ones made the covariance
grow in directions the mean does not follow (measured on the discrete tasks: exploration ×60,
cost stalled at 5–30 J*, or diverged).  With the same weights for both, the update is consistent
(with equal probabilities the diagonal of Σ is kept exactly).  Steps whose K costs-to-go are all
equal keep their share of Σ and move nothing.  Eigenvalues are bounded below by
max(``eigenvalue_floor``, ``eigenvalue_floor_relative``·λ_max), as in PI^BB-CMA, after the
blend (1 − c)·Σ + c·Σ_new with ``covariance_learning_rate`` c (1 by default: Σ_new as above).
"""

from __future__ import annotations

import numpy as np

from .learner import (
    DEFAULT_RELATIVE_FLOOR,
    blend_covariance,
    cost_to_go,
    floor_eigenvalues,
    probabilities,
    resolve_floor,
    resolve_learning_rate,
    resolve_relative_floor,
)
from .pi2 import Pi2

__all__ = ["Pi2Cma"]


class Pi2Cma(Pi2):
    variant = "pi2-cma"
    per_step_noise = False

    def __init__(
        self,
        *,
        eigenvalue_floor: float | None = None,
        eigenvalue_floor_relative: float | None = DEFAULT_RELATIVE_FLOOR,
        covariance_learning_rate: float = 1.0,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        self.eigenvalue_floor = resolve_floor(eigenvalue_floor, self.lambda_init)
        self.eigenvalue_floor_relative = resolve_relative_floor(eigenvalue_floor_relative)
        self.covariance_learning_rate = resolve_learning_rate(covariance_learning_rate)

    def _update(self, eps: np.ndarray, costs: np.ndarray) -> None:
        p, informative = probabilities(cost_to_go(costs), self.h)  # (K, N), (N,)
        if not informative.any():
            return
        self.mean = self.mean + self._mean_step(p, informative, eps)
        # Σ_i D_i Σ_i D_i with D_i = diag(√w_i): positive semi-definite by construction
        tw = np.sqrt(self._time_weights.reshape(self.n_steps, -1))  # (N, P)
        Pi = p * informative  # uninformative steps keep Σ
        # Σ_i Σ_k P_{k,i} (D_i ε_k)(D_i ε_k)ᵀ  =  Σ_k Σ_i P_{k,i} (tw_i ⊙ ε_k)(tw_i ⊙ ε_k)ᵀ
        scaled = np.sqrt(Pi)[:, :, None] * tw[None] * eps[:, None, :]  # (K, N, P)
        X = scaled.reshape(-1, self.n_params)
        cov = X.T @ X
        keep = (tw[~informative, :, None] * tw[~informative, None, :]).sum(axis=0)
        cov = blend_covariance(self.covariance, cov + keep * self.covariance, self.covariance_learning_rate)
        self.covariance = floor_eigenvalues(cov, self.eigenvalue_floor, self.eigenvalue_floor_relative)
