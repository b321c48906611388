"""Sampling a JointTrajectory between its points, as ros2_controllers' joint_trajectory_controller
does (pure numpy).

The trajectory's first segment starts at t = 0 from the state the controller was in when the
trajectory began (q₀, q̇₀, q̈₀) and ends at the first point; every later segment joins two points.
A segment between (p₀, v₀, a₀) at 0 and (p₁, v₁, a₁) at T is

* a quintic (C² Hermite) when the points give positions, velocities and accelerations,
* a cubic (C¹ Hermite) when they give positions and velocities,
* a straight line when they give positions only,

evaluated with its first and second derivative.  After the last point the controller holds the
last point's position at rest (q̇ = q̈ = 0); before t = 0 it holds q₀.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sample_trajectory"]


def sample_trajectory(
    t: np.ndarray,
    start: tuple[np.ndarray, np.ndarray, np.ndarray],
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray | None = None,
    accelerations: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reference (q, q̇, q̈) at times ``t`` (S,) since the start; each (S, J).

    start: (q₀, q̇₀, q̈₀), J values each; times (N,) strictly increasing and > 0; positions (N, J);
    velocities and accelerations (N, J) or None.  Accelerations without velocities are ignored
    (the controller then interpolates linearly), as joint_trajectory_controller does.
    """
    t = np.asarray(t, dtype=float)
    q0, v0, a0 = (np.asarray(x, dtype=float) for x in start)
    tk = np.concatenate([[0.0], np.asarray(times, dtype=float)])
    p = np.vstack([q0, positions])
    mode = "linear" if velocities is None else ("cubic" if accelerations is None else "quintic")
    v = np.vstack([v0, velocities]) if velocities is not None else None
    a = np.vstack([a0, accelerations]) if mode == "quintic" else None
    seg = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    T = (tk[seg + 1] - tk[seg])[:, None]
    u = np.clip(t - tk[seg], 0.0, None)[:, None]
    P0, P1 = p[seg], p[seg + 1]
    if mode == "linear":
        c = [P0, (P1 - P0) / T]
    elif mode == "cubic":
        V0, V1 = v[seg], v[seg + 1]
        c = [P0, V0, (3 * (P1 - P0) - (2 * V0 + V1) * T) / T**2, (2 * (P0 - P1) + (V0 + V1) * T) / T**3]
    else:
        V0, V1, A0, A1 = v[seg], v[seg + 1], a[seg], a[seg + 1]
        c = [
            P0,
            V0,
            A0 / 2,
            (20 * (P1 - P0) - (8 * V1 + 12 * V0) * T - (3 * A0 - A1) * T**2) / (2 * T**3),
            (30 * (P0 - P1) + (14 * V1 + 16 * V0) * T + (3 * A0 - 2 * A1) * T**2) / (2 * T**4),
            (12 * (P1 - P0) - 6 * (V1 + V0) * T + (A1 - A0) * T**2) / (2 * T**5),
        ]
    q = np.zeros_like(P0)
    qd = np.zeros_like(P0)
    qdd = np.zeros_like(P0)
    for n in range(len(c) - 1, -1, -1):  # Horner, with the derivatives
        qdd = qdd * u + 2 * qd
        qd = qd * u + q
        q = q * u + c[n]
    after = t >= tk[-1]
    before = t < 0
    q[after], qd[after], qdd[after] = p[-1], 0.0, 0.0
    q[before], qd[before], qdd[before] = q0, 0.0, 0.0
    return q, qd, qdd
