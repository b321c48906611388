"""PI^BB-CMA (André, Santos, Costa): PI^BB's update of the mean, with PI²-CMA's covariance
matrix adaptation in place of the decay.

    θ_new = θ + Σ_k P_k ε_k
    Σ_new = Σ_k P_k ε_k ε_kᵀ            (ε_k = θ_k − θ, around the old mean)
    eigenvalues of Σ_new bounded below by max(a, r·λ_max) so that exploration cannot collapse in
    some directions while it stays large in others: r = ``eigenvalue_floor_relative`` (0.01, as in
    Stulp & Sigaud's PI²-CMA) relative to the largest eigenvalue, a = ``eigenvalue_floor`` an
    absolute guard (1e-9·λ_init); see ``learner.DEFAULT_RELATIVE_FLOOR`` for the measurement.

With ``covariance_learning_rate`` c < 1 (1 by default: the equations above), the bounded matrix is
(1 − c)·Σ + c·Σ_new: with few rollouts per update (K ≈ 10 for P = 20-30) Σ_new alone has rank < P
and its estimate is noisy; bench/bench_rollouts.py measures the gain.
"""

from __future__ import annotations

import numpy as np

from .learner import (
    DEFAULT_RELATIVE_FLOOR,
    Learner,
    blend_covariance,
    floor_eigenvalues,
    probabilities,
    resolve_floor,
    resolve_learning_rate,
    resolve_relative_floor,
)

__all__ = ["PiBbCma"]


class PiBbCma(Learner):
    variant = "pibb-cma"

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
        p, informative = probabilities(costs.sum(axis=1), self.h)
        if not informative:
            return
        self.mean = self.mean + p @ eps
        new = blend_covariance(self.covariance, (eps * p[:, None]).T @ eps, self.covariance_learning_rate)
        self.covariance = floor_eigenvalues(new, self.eigenvalue_floor, self.eigenvalue_floor_relative)
