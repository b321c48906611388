"""PI^BB (Stulp & Sigaud 2012): black-box PI² — one total cost per rollout, constant exploration
within a rollout, reward-weighted averaging, and an exponential decay of the exploration.

    J_k = S_{k,1} = Σ_i C_{k,i}
    P_k = exp(−h (J_k − min J)/(max J − min J)) / Σ
    θ ← θ + Σ_k P_k ε_k                 (= Σ_k P_k θ_k)
    Σ ← γ Σ                             (γ = ``decay``, 0.99 by default)
"""

from __future__ import annotations

import numpy as np

from .learner import Learner, probabilities

__all__ = ["PiBb"]


class PiBb(Learner):
    variant = "pibb"

    def __init__(self, *, decay: float = 0.99, **kwargs) -> None:
        super().__init__(**kwargs)
        if not 0.0 < float(decay) <= 1.0:
            raise ValueError(f"decay must be in (0, 1], got {decay!r}")
        self.decay = float(decay)

    def _weights(self, costs: np.ndarray) -> np.ndarray | None:
        """P_k from the total costs, or None when all costs are equal."""
        p, informative = probabilities(costs.sum(axis=1), self.h)
        return p if informative else None

    def _update(self, eps: np.ndarray, costs: np.ndarray) -> None:
        p = self._weights(costs)
        if p is not None:
            self.mean = self.mean + p @ eps
        self.covariance = self.decay * self.covariance
