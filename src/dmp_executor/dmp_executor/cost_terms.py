"""Cost terms: the paper's and those users expect, each a small pure function of (K, N, J) arrays
giving (K, N), computed so that every rollout's numbers are independent of the other rollouts in
the batch (elementwise over K, fixed-order sums over the last axis).  Combined by weights in
:mod:`dmp_executor.weighted_terms` (the cost ``terms``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "PaperWeights",
    "PAPER_WEIGHTS",
    "sum_of_squares",
    "control_and_acceleration_cost",
    "theta_per_step",
    "box_hinge",
    "magnitude_hinge",
    "region_hinge",
    "normalised_distance",
    "sphere_distance",
    "box_distance",
    "clearance_hinge",
]


@dataclass(frozen=True)
class PaperWeights:
    """The weights of the paper's eq. (1)/(2): Q_e of the squared acceleration, R_e of θᵀθ, and the
    10^10 of the via-point / amplitude penalties (the task fields ``task.q_e``, ``r_e``, ``penalty``)."""

    q_e: float = 1000.0
    r_e: float = 1.0
    penalty: float = 1e10


PAPER_WEIGHTS = PaperWeights()


def sum_of_squares(x: np.ndarray) -> np.ndarray:
    """Σ over the last axis of x², summed in index order (no pairwise or BLAS reordering)."""
    acc = x[..., 0] * x[..., 0]
    for j in range(1, x.shape[-1]):
        acc = acc + x[..., j] * x[..., j]
    return acc


def theta_per_step(theta: np.ndarray, n_steps: int) -> np.ndarray:
    """θ as (K, N, P): a constant θ of shape (K, P) is repeated over the N steps."""
    theta = np.asarray(theta, dtype=float)
    if theta.ndim == 1:
        theta = theta[None]
    if theta.ndim == 2:
        return np.broadcast_to(theta[:, None, :], (theta.shape[0], n_steps, theta.shape[1]))
    return theta


def control_and_acceleration_cost(
    accelerations: np.ndarray, theta: np.ndarray, *, q_e: float, r_e: float
) -> np.ndarray:
    """0.5·Q_e·q̈_tᵀq̈_t + 0.5·R_e·θ_tᵀθ_t at every step: (K, N) from q̈ (K, N, J) and θ."""
    n_steps = accelerations.shape[1]
    th = theta_per_step(theta, n_steps)
    if th.shape[1] != n_steps:
        raise ValueError(f"theta has {th.shape[1]} steps, the rollouts {n_steps}")
    if th.ndim == 3 and th.strides[1] == 0:  # constant θ: compute θᵀθ once per rollout
        tt = sum_of_squares(th[:, 0, :])[:, None]
    else:
        tt = sum_of_squares(th)
    return 0.5 * q_e * sum_of_squares(accelerations) + 0.5 * r_e * tt


def box_hinge(values: np.ndarray, low: np.ndarray | None, high: np.ndarray | None, margin: float = 0.0) -> np.ndarray:
    """Σ_j max(0, v_j − (high_j − m))² + max(0, (low_j + m) − v_j)²: a squared hinge that starts a
    margin m inside the box [low, high] (either side may be None: unbounded); (K, N, J) → (K, N)."""
    acc = np.zeros(values.shape[:-1])
    for j in range(values.shape[-1]):
        v = values[..., j]
        if high is not None:
            over = np.maximum(v - (high[j] - margin), 0.0)
            acc = acc + over * over
        if low is not None:
            under = np.maximum((low[j] + margin) - v, 0.0)
            acc = acc + under * under
    return acc


def magnitude_hinge(values: np.ndarray, bound: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Σ_j max(0, |v_j| − (bound_j − m))², for the velocity and acceleration limits; (K, N)."""
    return box_hinge(values, -np.asarray(bound, dtype=float), np.asarray(bound, dtype=float), margin)


def normalised_distance(positions: np.ndarray, center: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """d = ‖(q − c) / r‖ per step, (K, N): 1 on the border of the ellipsoid of semi-axes r."""
    return np.sqrt(sum_of_squares((positions - center) / radius))


def region_hinge(positions: np.ndarray, center: np.ndarray, radius: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """max(0, 1 + m − d)² with d = ‖(q − c) / r‖: zero outside the forbidden ellipsoid (grown by
    the relative margin m), growing towards its centre; (K, N)."""
    depth = np.maximum(1.0 + margin - normalised_distance(positions, center, radius), 0.0)
    return depth * depth


def sphere_distance(points: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """Signed distance of points (..., 3) to a sphere: ‖p − c‖ − r (< 0 inside); (...)."""
    return np.sqrt(sum_of_squares(points - center)) - radius


def box_distance(points: np.ndarray, center: np.ndarray, half_size: np.ndarray) -> np.ndarray:
    """Signed distance of points (..., 3) to an axis-aligned box of centre c and half sizes h:
    with e = |p − c| − h, ‖max(e, 0)‖ outside and max_k e_k (< 0) inside; (...)."""
    e = np.abs(points - center) - half_size
    outside = np.sqrt(sum_of_squares(np.maximum(e, 0.0)))
    inside = np.minimum(np.maximum(np.maximum(e[..., 0], e[..., 1]), e[..., 2]), 0.0)
    return outside + inside


def clearance_hinge(distance: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """max(0, m − d)² of a signed distance d: zero beyond the margin m, growing into the region."""
    depth = np.maximum(margin - distance, 0.0)
    return depth * depth
