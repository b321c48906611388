"""Discrete (point-attractor) DMP, Ijspeert et al. 2013, with the paper's constants.

    τ ẋ = −α_x x,  x(0) = 1                      (canonical system, α_x = 25/3)
    τ ż = α_y (β (g − y) − z) + f,  τ ẏ = z       (α_y = 25, β = 25/4: critically damped)
    f_j = x (g_j − y0_j) Σ_d ψ_d θ_{j,d} / Σ_d ψ_d,   ψ_d = exp(−h_d (x − c_d)²)

The D centres c_d = exp(−α_x t_d / τ) are equally spaced in time, t_d = d·T/(D − 1), with widths
h_d = 1 / (c_{d+1} − c_d)² (the last one repeats its neighbour's).

Forcing scaling (``forcing_scaling``, :data:`FORCING_SCALINGS`):

* ``ijspeert2013`` (the default, the paper's): f_j as above, scaled by g_j − y0_j (Ijspeert,
  Nakanishi, Hoffmann, Pastor, Schaal 2013, eq. 2.3).  Each DOF needs g_j ≠ y0_j: a DOF that does
  not move cannot be shaped.
* ``pastor2009``: Pastor, Hoffmann, Asfour, Schaal 2009, eqs. 1-2 (also Hoffmann, Pastor, Park,
  Schaal 2009, eq. 4), with K = α_y β and D = α_y:
  τ v̇ = K (g − y) − D v − K (g − y0) x + K f(x),  f_j(x) = x Σ_d ψ_d θ_{j,d} / Σ_d ψ_d  (unscaled).
  In this module's form: s_j = α_y β for every DOF and the θ-free term o(x) = −α_y β x per unit of
  g − y0.  θ is then in units of position (a joint with g_j = y0_j moves by θ and returns), and
  θ_j = (g_j − y0_j)(1 + θ^paper_j / (α_y β)) gives the paper's movement of θ^paper exactly
  (x = Σ_d x ψ_d/Σψ, so the θ-free term is a constant θ).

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

__all__ = ["DiscreteDmp", "FORCING_SCALINGS", "DEFAULT_FORCING_SCALING"]

#: the forcing scalings a discrete DMP takes, each with the publication it is (see the module docstring)
FORCING_SCALINGS = {
    "ijspeert2013": "f scaled by g − y0 (Ijspeert et al. 2013, the paper's)",
    "pastor2009": "K f unscaled, minus K (g − y0) x (Pastor et al. 2009; Hoffmann et al. 2009)",
}
DEFAULT_FORCING_SCALING = "ijspeert2013"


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
        forcing_scaling: str = DEFAULT_FORCING_SCALING,
    ) -> None:
        if forcing_scaling not in FORCING_SCALINGS:
            raise ValueError(f"forcing_scaling must be one of {', '.join(FORCING_SCALINGS)}; got {forcing_scaling!r}")
        self.forcing_scaling = forcing_scaling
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
        if same.size and forcing_scaling == "ijspeert2013":
            raise ValueError(
                f"goal must differ from start in every DOF (the forcing is scaled by goal - start; "
                f"forcing_scaling pastor2009 is not); "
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

    def scale_for(self, goal: np.ndarray) -> np.ndarray:
        """g − y0 (ijspeert2013), or K = α_y β in every DOF (pastor2009)."""
        if self.forcing_scaling == "ijspeert2013":
            return goal - self.start
        return np.full(np.shape(goal), self.alpha_y * self.beta)

    def goal_forcing(self, t: np.ndarray) -> np.ndarray | None:
        """pastor2009: o(t) = −α_y β x(t), the term −K (g − y0) x per unit of g − y0; else None."""
        if self.forcing_scaling == "ijspeert2013":
            return None
        return -(self.alpha_y * self.beta) * self.phase(t)
