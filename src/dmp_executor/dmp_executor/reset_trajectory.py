"""The smooth movement that brings a robot back to the task's start before each rollout (pure).

A minimum-jerk profile q(s) = q₀ + (q₁ − q₀)(10s³ − 15s⁴ + 6s⁵), s = t/T_r, at rest at both ends.
Its peak speed is 1.875·|q₁ − q₀|/T_r and its peak acceleration (10/√3)·|q₁ − q₀|/T_r², so

    T_r = max(min_duration, max_j 1.875·|Δq_j| / v_j, max_j √((10/√3)·|Δq_j| / a_j)):

no joint is faster than its ``velocity_max`` (the task's velocity limit when it has one) nor
accelerates more than its ``acceleration_max`` (the task's, when it has one).
"""

from __future__ import annotations

import numpy as np

__all__ = ["reset_trajectory", "PEAK_SPEED_FACTOR", "PEAK_ACCELERATION_FACTOR"]

PEAK_SPEED_FACTOR = 1.875  # max of d/ds (10s³ − 15s⁴ + 6s⁵)
PEAK_ACCELERATION_FACTOR = 10.0 / np.sqrt(3.0)  # max of |d²/ds² (10s³ − 15s⁴ + 6s⁵)|, at s = (3 ± √3)/6


def reset_trajectory(
    q_from, q_to, velocity_max, *, acceleration_max=None, min_duration: float = 0.5, dt: float = 0.01
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(times (M,), positions, velocities, accelerations (M, J)) from ``q_from`` to ``q_to``.

    velocity_max, acceleration_max (None: unbounded): a number or J values (> 0); times are dt,
    2·dt, … up to T_r (the last point exactly at T_r, at rest at ``q_to``)."""
    q0, q1 = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    vmax = np.broadcast_to(np.asarray(velocity_max, dtype=float), q0.shape)
    if np.any(vmax <= 0):
        raise ValueError(f"velocity_max must be > 0, got {velocity_max!r}")
    d = q1 - q0
    T = max(float(min_duration), float(np.max(PEAK_SPEED_FACTOR * np.abs(d) / vmax)))
    if acceleration_max is not None:
        amax = np.broadcast_to(np.asarray(acceleration_max, dtype=float), q0.shape)
        if np.any(amax <= 0):
            raise ValueError(f"acceleration_max must be > 0, got {acceleration_max!r}")
        T = max(T, float(np.sqrt(np.max(PEAK_ACCELERATION_FACTOR * np.abs(d) / amax))))
    n = max(2, int(np.ceil(T / dt - 1e-9)))
    times = T * np.arange(1, n + 1) / n
    s = (times / T)[:, None]
    pos = q0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    vel = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    acc = d * (60 * s - 180 * s**2 + 120 * s**3) / T**2
    pos[-1], vel[-1], acc[-1] = q1, 0.0, 0.0
    return times, pos, vel, acc
