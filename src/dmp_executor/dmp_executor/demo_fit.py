"""A DMP fitted to a demonstration: θ by least squares on the forcing term (as dmpbbo and
movement_primitives do), the starting policy PI² then refines.

The demonstration y(t), resampled with its velocity ẏ and acceleration ÿ at the DMP's sample
times t_i = (i + 1)·T/N (:func:`dmp_executor.demonstration.resample_demonstration`), gives the forcing the
transformation system needs at every step,

    f_target(t_i) = τ² ÿ − α_y (β (g − y) − τ ẏ),

and θ_j is the least-squares solution of s_j · B θ_j = f_target,j with B (N, D) the normalised
kernels b_d(t_i) of the DMP (discrete: x·ψ/Σψ with s_j = g_j − y0_j; rhythmic: von Mises kernels
of φ = 2π t / period with s_j = r_j).  A demonstration made by such a DMP is fitted back to its θ
exactly (to rounding) when its derivatives are recorded.

Discrete: y0 = the position at t = 0 (the first sample, or ``start``), g = the last position (or
``goal``), T = the demonstration's length, τ = T.  Rhythmic: the baseline g = the mean position (or
``baseline``), the period given or the dominant period of the positions (the largest peak of
their spectrum), T = the demonstration's length; the DMP starts at rest at g, so the first part
of the movement is a transient, counted in the error.

The fit error is the difference between the DMP run with the fitted θ (the fast path, exactly
what executors run) and the demonstration at the t_i, per joint: RMS and maximum, relative to
the joint's amplitude (max − min of the demonstration).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .demonstration import DemoError, Demonstration, resample_demonstration
from .discrete_dmp import DEFAULT_FORCING_SCALING, DiscreteDmp
from .rhythmic_dmp import RhythmicDmp
from .transformation_system import TransformationSystem

__all__ = ["DemoFit", "fit_discrete", "fit_rhythmic", "fit_theta", "dominant_period", "fit_to_task"]


@dataclass
class DemoFit:
    """The fitted DMP, θ (P,), the task fields that rebuild the DMP, and the fit error per joint."""

    kind: str
    dmp: TransformationSystem
    theta: np.ndarray
    fields: dict[str, Any]
    target: np.ndarray  # the demonstration at the t_i, (N, J)
    reproduced: np.ndarray  # the DMP with θ at the t_i, (N, J)
    amplitude: np.ndarray  # max − min of the demonstration per joint, (J,)
    source: str = ""
    joint_names: tuple[str, ...] = field(default_factory=tuple)

    @property
    def rms_error(self) -> np.ndarray:
        """RMS of (DMP − demonstration) over the t_i, per joint, relative to the joint's amplitude."""
        e = self.reproduced - self.target
        return np.sqrt(np.mean(e * e, axis=0)) / self.amplitude

    @property
    def max_error(self) -> np.ndarray:
        """Largest |DMP − demonstration| over the t_i, per joint, relative to the joint's amplitude."""
        return np.max(np.abs(self.reproduced - self.target), axis=0) / self.amplitude

    def report(self) -> str:
        """One line per joint: RMS and maximum error, relative and absolute."""
        lines = [
            f"fit of {self.kind} DMP, D = {self.dmp.n_kernels}, N = {self.dmp.n_steps}, "
            f"T = {self.dmp.duration:g} s, to {self.source}:"
        ]
        for j, name in enumerate(self.joint_names):
            lines.append(
                f"  {name}: RMS {self.rms_error[j]:.3e}, max {self.max_error[j]:.3e} of its amplitude "
                f"{self.amplitude[j]:.4g} (max {self.max_error[j] * self.amplitude[j]:.3e})"
            )
        return "\n".join(lines)


METHODS = ("forcing", "trajectory")


def fit_theta(
    dmp: TransformationSystem,
    y: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    *,
    regularisation: float = 0.0,
    method: str = "forcing",
) -> np.ndarray:
    """θ (P,) of ``dmp`` by least squares per DOF (``regularisation`` λ ≥ 0 adds λ‖θ_j‖², ridge).

    ``forcing``: the forcing s_j·Bθ_j matches τ²ÿ − α_y(β(g − y) − τẏ) at the t_i (dmpbbo's way).
    ``trajectory``: the DMP's positions y_free + s_j·Φθ_j (the trajectory is affine in θ, see
    transformation_system) match y at the t_i; it needs no derivatives and accounts for the DMP's
    start at rest (the rhythmic transient)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    D = dmp.n_kernels
    if method == "forcing":
        tau, B = dmp.tau, dmp.kernels(dmp.times)  # (N, D)
        f = tau * tau * a - dmp.alpha_y * (dmp.beta * (dmp.goal - y) - tau * v)  # (N, J)
        o = dmp.goal_forcing(dmp.times)  # the θ-free part of the forcing (pastor2009), if any
        if o is not None:
            f = f - (dmp.goal - dmp.start) * o[:, None]
        rows = [(dmp.scale[j] * B, f[:, j]) for j in range(dmp.n_dofs)]
    else:
        free, Phi = dmp.free_motion[0], dmp.response[0]  # (N, J), (N, D)
        rows = [(dmp.scale[j] * Phi, y[:, j] - free[:, j]) for j in range(dmp.n_dofs)]
    parts = []
    for A, b in rows:
        if regularisation > 0:
            A = np.vstack([A, np.sqrt(regularisation) * np.eye(D)])
            b = np.concatenate([b, np.zeros(D)])
        parts.append(np.linalg.lstsq(A, b, rcond=None)[0])
    return np.concatenate(parts)


def _origin(demo: Demonstration, time_origin: float | None) -> float:
    """t = 0 of the movement: given, else the demonstration's own (0 for time_from_start), else its first sample."""
    if time_origin is not None:
        return float(time_origin)
    return float(demo.times[0] if demo.time_origin is None else demo.time_origin)


def _relative(demo: Demonstration, t0: float) -> Demonstration:
    return Demonstration(
        demo.times - t0, demo.positions, demo.joint_names, demo.source, demo.velocities, demo.accelerations, 0.0
    )


def _with_start(demo: Demonstration, start: np.ndarray) -> Demonstration:
    """``demo`` with the start position as a sample at t = 0, at rest (a discrete DMP starts at rest;
    its acceleration there repeats the first recorded one, used only where times are resampled)."""
    pad = lambda a, first: None if a is None else np.vstack([first, a])  # noqa: E731
    return Demonstration(
        np.concatenate([[0.0], demo.times]),
        np.vstack([start[None], demo.positions]),
        demo.joint_names,
        demo.source,
        pad(demo.velocities, np.zeros((1, demo.n_joints))),
        pad(demo.accelerations, None if demo.accelerations is None else demo.accelerations[:1]),
        0.0,
    )


def _amplitude(demo: Demonstration) -> np.ndarray:
    q = demo.positions
    amp = q.max(axis=0) - q.min(axis=0)
    still = [demo.joint_names[j] for j in np.flatnonzero(amp <= 0)]
    if still:
        raise DemoError(f"demonstration ({demo.source}): joint(s) {', '.join(still)} do not move")
    return amp


def _finish(kind, dmp, demo, fields, regularisation, amplitude, window, method) -> DemoFit:
    y, v, a = resample_demonstration(demo, dmp.times, window=window)
    theta = fit_theta(dmp, y, v, a, regularisation=regularisation, method=method)
    reproduced = dmp.rollouts(theta).positions[0]
    return DemoFit(
        kind=kind,
        dmp=dmp,
        theta=theta,
        fields=fields,
        target=y,
        reproduced=reproduced,
        amplitude=amplitude,
        source=demo.source,
        joint_names=demo.joint_names,
    )


def fit_discrete(
    demo: Demonstration,
    *,
    n_kernels: int = 10,
    n_steps: int = 100,
    start=None,
    goal=None,
    duration: float | None = None,
    tau: float | None = None,
    substeps: int = 10,
    time_origin: float | None = None,
    regularisation: float = 0.0,
    window: int = 7,
    method: str = "forcing",
    forcing_scaling: str = DEFAULT_FORCING_SCALING,
) -> DemoFit:
    """A discrete DMP fitted to ``demo`` (``forcing_scaling``: see ``discrete_dmp``; pastor2009 takes
    joints that end where they start).  Times count from ``time_origin`` (default: the
    demonstration's, 0 for a JointTrajectory's time_from_start, else its first sample).  ``start``
    is needed when the demonstration has no sample at the origin; ``duration`` (default: to the
    last sample) and ``tau`` (default: the duration) fix the DMP's time axis."""
    t0 = _origin(demo, time_origin)
    rel = _relative(demo, t0)
    if rel.times[0] < -1e-9:
        raise DemoError(f"demonstration ({demo.source}): samples before the time origin {t0:g} s")
    at_zero = abs(rel.times[0]) <= 1e-9
    if start is None:
        if not at_zero:
            raise DemoError(
                f"demonstration ({demo.source}) starts at t = {rel.times[0]:g} s, not at 0: "
                f"its start position is unknown; give it (start, or a task to fit like)"
            )
        start = rel.positions[0]
    start = np.asarray(start, dtype=float)
    goal = rel.positions[-1] if goal is None else np.asarray(goal, dtype=float)
    if start.shape != (demo.n_joints,) or goal.shape != (demo.n_joints,):
        raise DemoError(f"start and goal must have {demo.n_joints} values (the demonstration's joints)")
    T = float(rel.times[-1] if duration is None else duration)
    if T <= 0:
        raise DemoError(f"demonstration ({demo.source}): no duration (last sample at {rel.times[-1]:g} s)")
    same = [demo.joint_names[j] for j in np.flatnonzero(goal == start)]
    if same and forcing_scaling == DEFAULT_FORCING_SCALING:
        raise DemoError(
            f"demonstration ({demo.source}): joint(s) {', '.join(same)} end where they start; a "
            f"discrete DMP scales its forcing by goal − start and cannot shape them "
            f"(forcing_scaling pastor2009 can)"
        )
    tau = T if tau is None else float(tau)
    try:
        dmp = DiscreteDmp(
            start=start,
            goal=goal,
            n_kernels=n_kernels,
            n_steps=n_steps,
            duration=T,
            tau=tau,
            substeps=substeps,
            forcing_scaling=forcing_scaling,
        )
    except ValueError as exc:
        raise DemoError(str(exc)) from None
    fields = {
        "kind": "discrete",
        "joint_names": list(demo.joint_names),
        "start": start.tolist(),
        "goal": goal.tolist(),
        "duration": T,
        "tau": tau,
        "n_kernels": int(n_kernels),
        "n_steps": int(n_steps),
    }
    if forcing_scaling != DEFAULT_FORCING_SCALING:
        fields["forcing_scaling"] = forcing_scaling
    if not at_zero:  # the start is not a sample: interpolate from it too
        rel = _with_start(rel, start)
    return _finish("discrete", dmp, rel, fields, regularisation, _amplitude(rel), window, method)


def dominant_period(demo: Demonstration) -> float:
    """The period of the largest peak of the positions' spectrum (mean removed, summed over joints,
    after resampling to a uniform grid); DemoError if the demonstration holds less than 1.5 periods."""
    t = demo.times
    n = max(256, 4 * t.size)
    grid = np.linspace(t[0], t[-1], n)
    q = np.stack([np.interp(grid, t, demo.positions[:, j]) for j in range(demo.n_joints)], axis=1)
    q = q - q.mean(axis=0)
    power = (np.abs(np.fft.rfft(q * np.hanning(n)[:, None], n=8 * n, axis=0)) ** 2).sum(axis=1)
    freqs = np.fft.rfftfreq(8 * n, d=grid[1] - grid[0])
    k = int(np.argmax(power[1:])) + 1
    shift = 0.0
    if k + 1 < power.size:  # the peak between bins: a parabola through log power at k − 1, k, k + 1
        lo, mid, hi = np.log(power[k - 1 : k + 2] + 1e-300)
        shift = 0.5 * (lo - hi) / (lo - 2 * mid + hi) if lo - 2 * mid + hi < 0 else 0.0
    period = 1.0 / (freqs[k] + shift * (freqs[1] - freqs[0]))
    if period > (t[-1] - t[0]) / 1.5:
        raise DemoError(
            f"demonstration ({demo.source}): no clear period (the dominant one, {period:g} s, is not "
            f"1.5 times within its {t[-1] - t[0]:g} s); give the period"
        )
    return float(period)


def fit_rhythmic(
    demo: Demonstration,
    *,
    n_kernels: int = 10,
    n_steps: int = 100,
    period: float | None = None,
    baseline=None,
    duration: float | None = None,
    substeps: int = 10,
    time_origin: float | None = None,
    regularisation: float = 0.0,
    window: int = 7,
    method: str = "forcing",
) -> DemoFit:
    """A rhythmic DMP fitted to ``demo`` (φ = 0 at the time origin, default the first sample)."""
    t0 = _origin(demo, time_origin)
    rel = _relative(demo, t0)
    period = dominant_period(rel) if period is None else float(period)
    g = rel.positions.mean(axis=0) if baseline is None else np.asarray(baseline, dtype=float)
    T = float(rel.times[-1] if duration is None else duration)
    amplitude = _amplitude(rel)
    dmp = RhythmicDmp(goal=g, n_kernels=n_kernels, n_steps=n_steps, duration=T, tau=3.0 * period, substeps=substeps)
    fields = {
        "kind": "rhythmic",
        "joint_names": list(demo.joint_names),
        "baseline": g.tolist(),
        "amplitude": amplitude.tolist(),
        "period": period,
        "duration": T,
        "n_kernels": int(n_kernels),
        "n_steps": int(n_steps),
    }
    return _finish("rhythmic", dmp, rel, fields, regularisation, amplitude, window, method)


def fit_to_task(
    demo: Demonstration,
    task_params: Mapping[str, Any],
    *,
    n_kernels: int | None = None,
    time_origin: float | None = None,
    regularisation: float = 0.0,
    window: int = 7,
    method: str = "forcing",
) -> DemoFit:
    """θ fitted on the DMP of an existing task (its start, goal or baseline, times, D unless
    ``n_kernels``): the task stays, the demonstration gives the shape."""
    from .task import Task

    params = dict(task_params)
    if n_kernels is not None:
        params["task.n_kernels"] = int(n_kernels)
    task = Task.from_params(params)
    if tuple(demo.joint_names) != tuple(task.joint_names):
        demo = demo.select(task.joint_names)
    dmp = task.dmp
    rel = _relative(demo, _origin(demo, time_origin))
    if task.kind == "discrete" and abs(rel.times[0]) > 1e-9:
        rel = _with_start(rel, dmp.start)
    fields = {k[5:]: v for k, v in task.to_params().items()}
    fields["n_kernels"] = dmp.n_kernels
    return _finish(task.kind, dmp, rel, fields, regularisation, _amplitude(rel), window, method)


#: the cost of a fitted discrete task that names none: smoothness as in eq. (1) (no θᵀθ term: a fitted θ is
#: large where the phase x is small), the goal
#: at the end; edit it (or fit --like a task file with your cost)
DEFAULT_DISCRETE_COST = {
    "cost": "terms",
    "cost_params.acceleration_weight": 1000.0,
    "cost_params.control_weight": 0.0,
    "cost_params.goal_weight": 1e8,
}


def fitted_task_fields(fit: DemoFit, base: Mapping[str, Any] | None = None, *, name: str | None = None) -> dict:
    """The task fields (without the ``task.`` prefix) of the fitted DMP: ``base``'s (a task's
    ``to_params()``, e.g. its cost) with the fit's DMP fields and the demonstration's source and
    fit error; a discrete task without a base gets :data:`DEFAULT_DISCRETE_COST`, a rhythmic one
    eq. (2) with the demonstration's amplitude."""
    fields: dict[str, Any] = {}
    if base:
        fields.update({(k[5:] if k.startswith("task.") else k): v for k, v in base.items()})
    elif fit.kind == "discrete":
        fields.update(DEFAULT_DISCRETE_COST)
    else:
        fields["cost"] = "amplitude"
    fields.update(fit.fields)
    if name:
        fields["name"] = name
    fields.update(
        demo_source=fit.source,
        demo_rms_error=[float(x) for x in fit.rms_error],
        demo_max_error=[float(x) for x in fit.max_error],
    )
    return fields
