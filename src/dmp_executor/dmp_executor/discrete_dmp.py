"""Discrete (point-attractor) DMP, Ijspeert et al. 2013, with the paper's constants.

    τ ẋ = −α_x x,  x(0) = 1                      (canonical system, α_x = 25/3)
    τ ż = α_y (β (g − y) − z) + f,  τ ẏ = z       (α_y = 25, β = 25/4: critically damped)
    f_j = x (g_j − y0_j) Σ_d ψ_d θ_{j,d} / Σ_d ψ_d,   ψ_d = exp(−h_d (x − c_d)²)

The D centres c_d = exp(−α_x t_d / τ) are equally spaced in time, t_d = d·T/(D − 1), with widths
h_d = 1 / (c_{d+1} − c_d)² (the last one repeats its neighbour's).  Each DOF needs g_j ≠ y0_j:
the forcing is scaled by g − y0, so a DOF that does not move cannot be shaped.

Width convention.  Neither the paper nor Ijspeert et al. 2013 fixes h_d, and the codes in use
differ (1/Δc² here; 1/(0.55 Δc)² and widths set from an overlap height in other DMP codes).
We use h_d = 1/Δc_d² with Δc_d = c_{d+1} − c_d: kernel d has fallen to exp(−1/4) ≈ 0.78 of its
peak halfway to its neighbour, so the D kernels overlap smoothly over the whole movement.
The choice changes the optimum and every figure measured with it: at the paper's D = 10,
J* of the discrete tasks is 12 % higher with h halved and 6–8 % lower with 1/(0.55 Δc)²
(narrower kernels are more flexible); all results in README.md are with 1/Δc².  The tests pin it
(test/test_dmp_definition.py computes centres, widths, kernels and a forcing term from this
definition).
"""

from __future__ import annotations

import numpy as np

from .transformation_system import TransformationSystem

__all__ = ["DiscreteDmp"]


class DiscreteDmp(TransformationSystem):
    """A J-DOF discrete DMP from ``start`` y0 to ``goal`` g (both length J)."""

    def __init__(
        self,
        *,
        start,
        goal,
        n_kernels: int = 10,
        n_steps: int = 100,
        duration: float = 1.0,
        tau: float = 1.0,
        alpha_x: float = 25.0 / 3.0,
        alpha_y: float = 25.0,
        beta: float = 25.0 / 4.0,
        substeps: int = 10,
    ) -> None:
        n_dofs = np.asarray(start, dtype=float).size
        super().__init__(
            n_dofs=n_dofs,
            n_kernels=n_kernels,
            n_steps=n_steps,
            duration=duration,
            tau=tau,
            alpha_y=alpha_y,
            beta=beta,
            goal=goal,
            start=start,
            substeps=substeps,
        )
        if float(alpha_x) <= 0 or not np.isfinite(alpha_x):
            raise ValueError(f"alpha_x must be a finite number > 0, got {alpha_x!r}")
        self.alpha_x = float(alpha_x)
        same = np.flatnonzero(self.goal == self.start)
        if same.size:
            raise ValueError(
                f"goal must differ from start in every DOF (the forcing is scaled by goal - start); "
                f"DOF(s) {same.tolist()} have goal == start == {self.goal[same].tolist()}"
            )
        td = np.linspace(0.0, self.duration, self.n_kernels)
        self.centers = np.exp(-self.alpha_x * td / self.tau)
        if self.n_kernels > 1:
            w = 1.0 / np.diff(self.centers) ** 2
            self.widths = np.append(w, w[-1])
        else:
            self.widths = np.ones(1)

    def phase(self, t):
        """x(t) = exp(−α_x t / τ)."""
        return np.exp(-self.alpha_x * np.asarray(t, dtype=float) / self.tau)

    def kernels(self, t):
        x = self.phase(t)[..., None]
        psi = np.exp(-self.widths * (x - self.centers) ** 2)
        return x * psi / psi.sum(axis=-1, keepdims=True)

    @property
    def scale(self) -> np.ndarray:
        return self.goal - self.start
