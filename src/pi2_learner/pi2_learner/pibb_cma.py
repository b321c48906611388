"""PI^BB-CMA (André, Santos, Costa): PI^BB's update of the mean, with PI²-CMA's covariance
matrix adaptation in place of the decay.

    θ_new = θ + Σ_k P_k ε_k
    Σ_new = Σ_k P_k ε_k ε_kᵀ            (ε_k = θ_k − θ, around the old mean)
    eigenvalues of Σ_new floored at ``eigenvalue_floor`` so that exploration cannot collapse
    (default 1e-3·λ_init: with λ_init = 100 it keeps the
    exploration at λ ≥ 0.1, well below what the paper's tasks need to get within 0.1 % of J*).
"""
from __future__ import annotations

import numpy as np

from .learner import Learner, floor_eigenvalues, probabilities, resolve_floor, resolve_relative_floor

__all__ = ["PiBbCma"]


class PiBbCma(Learner):
    variant = "pibb-cma"

    def __init__(self, *, eigenvalue_floor: float | None = None, eigenvalue_floor_relative: float | None = None,
                 **kwargs) -> None:
        super().__init__(**kwargs)
        self.eigenvalue_floor = resolve_floor(eigenvalue_floor, self.lambda_init)
        self.eigenvalue_floor_relative = resolve_relative_floor(eigenvalue_floor_relative)

    def _update(self, eps: np.ndarray, costs: np.ndarray) -> None:
        p, informative = probabilities(costs.sum(axis=1), self.h)
        if not informative:
            return
        self.mean = self.mean + p @ eps
        self.covariance = floor_eigenvalues((eps * p[:, None]).T @ eps, self.eigenvalue_floor, self.eigenvalue_floor_relative)
