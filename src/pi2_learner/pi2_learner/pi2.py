"""Vanilla PI² (Theodorou, Buchli, Schaal 2010): exploration noise drawn at every time step,
probabilities per step, the update projected onto the basis of each step, and constant
exploration Σ = λ_init·I.

    θ_{k,i} = θ + ε_{k,i},  ε_{k,i} ~ N(0, Σ)            (rollout 0 noiseless)
    P_{k,i} from S_{k,i} (see ``learner``)
    δθ_i = Σ_k P_{k,i} M_i ε_{k,i},   M_i = R⁻¹ g_i g_iᵀ / (g_iᵀ R⁻¹ g_i)   per DOF, R = R_e·I
    [δθ]_{j,d} = Σ_i w_{j,d,i} [δθ_i]_{j,d} / Σ_i w_{j,d,i},   w_{j,d,i} = (N − i) |g_{i,j,d}|
    θ ← θ + δθ

g_i (J, D) is the forcing basis at step i (the DMP's ``basis()``: the normalised kernels, gated
by the phase for a discrete DMP, times the DOF's scale; the scale cancels in M_i and in the
time average).  The time weights are Theodorou et al.'s (N − i) times the activation of basis
function d at step i, read as the coefficient of θ_{j,d} in the forcing, |g_{i,j,d}| =
x_i ψ_{d,i} / Σ_e ψ_{e,i} (discrete; without x_i for rhythmic), not the raw Gaussian ψ_{d,i}:
the two differ by a factor common to all kernels of a step (x_i / Σ_e ψ_{e,i}), which the raw
reading ignores although the step's update δθ_i is only as large as the forcing it can move.
The code keeps |g| (the two readings compared: bench/results/pi2_time_weights.md).  With R a
multiple of the identity, M_i is the orthogonal projection onto g_i.  Steps whose costs-to-go
are all equal contribute δθ_i = 0.
"""

from __future__ import annotations

import numpy as np

from .learner import Learner, cost_to_go, probabilities

__all__ = ["Pi2"]


class Pi2(Learner):
    variant = "pi2"
    per_step_noise = True
    needs_basis = True
    per_step_costs = True

    def __init__(self, *, basis, **kwargs) -> None:
        super().__init__(**kwargs)
        g = np.asarray(basis, dtype=float)
        if g.ndim != 3 or g.shape[0] != self.n_steps or g.shape[1] * g.shape[2] != self.n_params:
            raise ValueError(
                f"basis must have shape (N, J, D) with N = {self.n_steps} and J·D = {self.n_params}, got {g.shape}"
            )
        self.basis = g
        self.n_dofs, self.n_kernels = g.shape[1], g.shape[2]
        norm = np.sqrt(np.einsum("ijd,ijd->ij", g, g))
        self._unit = g / np.where(norm > 0, norm, 1.0)[..., None]  # ĝ_i = g_i/|g_i| per DOF
        tw = np.arange(self.n_steps, 0, -1, dtype=float)[:, None, None] * np.abs(g)  # (N − i) ψ
        total = tw.sum(axis=0)
        self._time_weights = tw / np.where(total > 0, total, 1.0)  # (N, J, D), sums to 1 over i

    def _mean_step(self, p: np.ndarray, informative: np.ndarray, eps: np.ndarray) -> np.ndarray:
        """δθ (P,) from per-step probabilities p (K, N) and noise (K, N, P) or (K, P)."""
        K, N = p.shape
        shape = (K, N, self.n_dofs, self.n_kernels) if eps.ndim == 3 else (K, self.n_dofs, self.n_kernels)
        e = eps.reshape(shape)
        if eps.ndim == 3:  # M_i ε_{k,i} = ĝ_i (ĝ_iᵀ ε_{k,i}) per DOF
            proj = np.einsum("ijd,kijd->kij", self._unit, e)[..., None] * self._unit
        else:
            proj = np.einsum("ijd,kjd->kij", self._unit, e)[..., None] * self._unit
        step = np.einsum("ki,kijd->ijd", p, proj) * informative[:, None, None]  # δθ_i
        return (self._time_weights * step).sum(axis=0).reshape(-1)

    def _update(self, eps: np.ndarray, costs: np.ndarray) -> None:
        p, informative = probabilities(cost_to_go(costs), self.h)  # (K, N), (N,)
        self.mean = self.mean + self._mean_step(p, informative, eps)
