"""A model of the cost built from its per-time-step costs and the DMP's linearity in θ: one quadratic
per time step in the movement's state at that step, summed and mapped back to θ.  Pure numpy.

The DMP's state at step t, s_t = (q_t, q̇_t, q̈_t) ∈ R^F (F = 3J), is affine in θ:

    s_t(θ) = h_t + G_t θ                        (:class:`StateMap`, from P + 1 rollouts of the DMP)

Each step's cost r_t is fitted by least squares, over the rollouts kept (θ_k, r_{k,t}), as a
quadratic in u = s_t(θ) − s_t(m) = G_t (θ − m) whose second-order terms stay within the blocks of
positions, velocities and accelerations (no product of a position and an acceleration), plus a term
in ‖θ‖² (the control cost ½R_e θᵀθ of the paper's costs is one):

    r_t ≈ c_t + b_tᵀu + ½ uᵀA_t u + w_t (‖θ‖² − ‖m‖²)      A_t block-diagonal: 2 + 3J + 3·J(J+1)/2 coefficients

so that in z = L⁻¹(θ − m) (Σ = L Lᵀ) the total J = Σ_t r_t is the quadratic

    J(z) ≈ Σ c_t + (Σ_t (G_t L)ᵀb_t + 2W Lᵀm)ᵀ z + ½ zᵀ (Σ_t (G_t L)ᵀA_t (G_t L) + 2W LᵀL) z,   W = Σ w_t

which :func:`~.quadratic_model.model_step` minimises in a trust region.  A full quadratic in θ has
1 + P + P(P+1)/2 coefficients (231 for P = 20); one step's has 17 (J = 2), 29 (J = 3) or 107
(J = 7), so the model is there after one or two updates.  Where a step's cost is a sum of
quadratics in its positions, velocities and accelerations (the paper's discrete tasks) the model is
exact; a squared hinge (the rhythmic limits), or a cost of the hand's pose, is fitted locally, by
the rollouts around the mean.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .quadratic_model import QuadraticFit

__all__ = ["StateMap", "n_step_coefficients", "fit_trajectory_model"]


def _pairs(n_features: int) -> tuple[np.ndarray, np.ndarray]:
    """The (i ≤ j) products of one step's quadratic: within the blocks q, q̇, q̈ of J values each."""
    i, j = np.triu_indices(n_features)
    same = (i // (n_features // 3)) == (j // (n_features // 3))
    return i[same], j[same]


def n_step_coefficients(n_features: int) -> int:
    """2 + F + 3·J(J+1)/2 (F = 3J): one step's quadratic in its state values, and the ‖θ‖² term."""
    return 2 + n_features + len(_pairs(n_features)[0])


def _states(r) -> np.ndarray:
    return np.concatenate([r.positions, r.velocities, r.accelerations], axis=2)


@dataclass(frozen=True)
class StateMap:
    """s_t(θ) = offset[t] + gain[t] @ θ: the DMP's positions, velocities and accelerations at its N
    steps (offset (N, F), gain (N, F, P), F = 3J), at one goal.  ``rollouts(θ (K, P), goals (K, J) or
    None)``, where given, is the DMP's own (positions, velocities, accelerations (K, N, J)): the map
    at another goal (:meth:`at_goal`) and the states of rollouts with goals of their own (:meth:`states`)."""

    offset: np.ndarray
    gain: np.ndarray
    rollouts: Callable | None = None

    @classmethod
    def of_rollouts(cls, rollouts: Callable, n_params: int, goal: np.ndarray | None = None) -> StateMap:
        """The map of a DMP whose ``rollouts`` are affine in θ (at ``goal``; None: the DMP's own): from
        θ = 0 and the P unit vectors."""
        theta = np.vstack([np.zeros(n_params), np.eye(n_params)])
        goals = None if goal is None else np.repeat(np.asarray(goal, dtype=float).reshape(1, -1), len(theta), axis=0)
        s = _states(rollouts(theta, goals))  # (P + 1, N, F)
        return cls(offset=s[0], gain=np.transpose(s[1:] - s[0], (1, 2, 0)), rollouts=rollouts)

    def at_goal(self, goal: np.ndarray) -> StateMap:
        """The map at ``goal`` (J,)."""
        return StateMap.of_rollouts(self.rollouts, self.gain.shape[2], goal)

    def states(self, theta: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The states (M, N, F) of rollouts θ (M, P), each with its goal (M, J)."""
        return _states(self.rollouts(theta, goals))

    @property
    def n_features(self) -> int:
        return self.gain.shape[1]

    @property
    def n_steps(self) -> int:
        return self.gain.shape[0]


def _step_features(u: np.ndarray, sq: np.ndarray, pairs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """[1, u, u_i u_j ((i, j) in ``pairs``), ‖θ‖² − ‖m‖²] per row."""
    return np.hstack([np.ones((len(u), 1)), u, u[:, pairs[0]] * u[:, pairs[1]], sq[:, None]])


def fit_trajectory_model(
    theta: np.ndarray,
    step_costs: np.ndarray,
    mean: np.ndarray,
    chol: np.ndarray,
    state_map: StateMap,
    states: np.ndarray | None = None,
) -> QuadraticFit | None:
    """The model of J (the module docstring) in z = L⁻¹(θ − m), L = ``chol``, fitted to the rollouts
    θ (M, P) and their per-step costs (M, N); None with fewer rows than one step's coefficients.
    ``states`` (M, N, F): the rollouts' own states where they differ from the map's (a goal of their
    own), u = s − s(m); None: u = G (θ − m)."""
    F = state_map.n_features
    if len(theta) < n_step_coefficients(F):
        return None
    d = theta - mean
    if states is None:
        u_all = np.einsum("tfp,mp->mtf", state_map.gain, d)  # (M, N, F)
    else:
        u_all = states - (state_map.offset + state_map.gain @ mean)
    sq = (theta**2).sum(axis=1) - float(mean @ mean)
    iu = _pairs(F)
    P = len(mean)
    c, b, A, w, resid = 0.0, np.zeros(P), np.zeros((P, P)), 0.0, np.zeros(len(theta))
    for t in range(state_map.n_steps):
        feats = _step_features(u_all[:, t], sq, iu)
        scale = np.abs(feats).max(axis=0)
        scale[scale == 0] = 1.0
        coef, *_ = np.linalg.lstsq(feats / scale, step_costs[:, t], rcond=None)
        coef = coef / scale
        resid += feats @ coef - step_costs[:, t]
        upper = np.zeros((F, F))
        upper[iu] = coef[1 + F : -1]
        gl = state_map.gain[t] @ chol  # (F, P): u = gl z
        c += float(coef[0])
        b += gl.T @ coef[1 : 1 + F]
        A += gl.T @ (upper + upper.T) @ gl
        w += float(coef[-1])
    b += 2.0 * w * (chol.T @ mean)  # w(‖m + Lz‖² − ‖m‖²) = w(2mᵀLz + zᵀLᵀLz)
    A += 2.0 * w * (chol.T @ chol)
    totals = step_costs.sum(axis=1)
    return QuadraticFit(c, b, 0.5 * (A + A.T), float(np.sqrt(np.mean(resid**2))), float(np.std(totals)))
