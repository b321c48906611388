"""The figures of an analysis: costs and exploration against the update (after the paper's Figures
1-2), and a run's learned movement against its task.  matplotlib's Agg canvas, no pyplot."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle
from matplotlib.ticker import MaxNLocator

from pi2_learner.convergence import convergence
from pi2_learner.variants import VARIANTS

from .recordings import RecordedRun, _as_run

#: Line styles after the paper's Figures 1-2: PI² dashed, PI²-CMA solid, PI^BB dotted, PI^BB-CMA
#: solid (thicker, its own colour); the CMA-ES baseline dash-dotted.  The labels are the variants'
#: own (:data:`pi2_learner.variants.VARIANTS`, :func:`variant_label`).
VARIANT_STYLES: dict[str, dict[str, Any]] = {
    "pi2": {"linestyle": "--", "color": "#1f77b4", "linewidth": 1.4},
    "pi2-cma": {"linestyle": "-", "color": "#2ca02c", "linewidth": 1.4},
    "pibb": {"linestyle": ":", "color": "#ff7f0e", "linewidth": 2.0},
    "pibb-cma": {"linestyle": "-", "color": "#d62728", "linewidth": 2.6},
    "cma-es": {"linestyle": "-.", "color": "#7f7f7f", "linewidth": 1.4},
}
_OTHER_STYLE = {"linestyle": "-", "color": "#9467bd", "linewidth": 1.2}
#: plot_costs' x axes: the update, the rollouts executed (u·K + 1), the robot time (s) until c_u
X_AXES = ("update", "rollouts", "robot_time")
_VARIANT_ORDER = list(VARIANTS)


def variant_label(variant: str) -> str:
    """The variant's label in a plot (matplotlib mathtext); an unknown variant's name as it is."""
    v = VARIANTS.get(variant)
    return v.math_label if v is not None else variant


def _figure(n_panels: int, *, width: float = 6.4, height: float = 4.2, ncols: int | None = None):

    ncols = ncols or min(2, max(n_panels, 1))
    nrows = max(1, math.ceil(n_panels / ncols))
    fig = Figure(figsize=(width * ncols, height * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def _by_task(runs: Sequence[RecordedRun]) -> dict[str, list[RecordedRun]]:
    groups: dict[str, list[RecordedRun]] = {}
    for r in runs:
        groups.setdefault(r.task.name, []).append(r)
    for g in groups.values():
        g.sort(
            key=lambda r: (
                _VARIANT_ORDER.index(r.variant) if r.variant in _VARIANT_ORDER else 99,
                str(r.seed),
                r.path.name,
            )
        )
    return groups


def _label(r: RecordedRun, group: Sequence[RecordedRun]) -> str:
    label = variant_label(r.variant)
    same_variant = [o for o in group if o.variant == r.variant]
    same_seed = [o for o in same_variant if o.seed == r.seed]
    if len(same_seed) > 1:  # the same task, variant and seed: told apart by run id, else by file
        ids = [o.run_id for o in same_seed]
        which = f"run {r.run_id}" if r.run_id and ids.count(r.run_id) == 1 else r.file
        label += f" (seed {r.seed}, {which})" if r.seed is not None else f" ({which})"
    elif len(same_variant) > 1:
        label += f" (seed {r.seed})" if r.seed is not None else f" ({r.file})"
    if not r.complete:
        label += f" [incomplete: {r.updates_done}/{r.updates_planned}]"
    return label


def _save(fig, path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110, format="png")
    return p


def _positive(y: np.ndarray) -> np.ndarray:
    return np.where(y > 0, y, np.nan)  # a log axis cannot show 0 or less


def _style(run: RecordedRun) -> dict:
    """The matplotlib line style of a run's variant (the paper's, where it has one)."""
    return {**_OTHER_STYLE, **VARIANT_STYLES.get(run.variant, {})}


def plot_costs(
    runs: Iterable[RecordedRun | str | os.PathLike[str]],
    path: str | os.PathLike[str],
    *,
    title: str | None = "Noiseless (iteration) cost",
    optimum: bool = True,
    x: str = "update",
) -> Path:
    """Cost against update (log y), one line per run, one panel per task; variants styled as in the
    paper; a dot marks each run's convergence update, a thin grey line the exact optimum J*.
    ``x="rollouts"``: against the rollouts executed (u·K + 1, what a robot pays), so that runs of
    different K compare; ``x="robot_time"``: against the robot time those rollouts took (s on the
    robots' clocks, ``RecordedRun.robot_time``), for runs on robots only."""
    if x not in X_AXES:
        raise ValueError(f"x must be one of {', '.join(X_AXES)}, got {x!r}")
    rs = [_as_run(r) for r in runs]
    if x == "rollouts":
        missing = [r.file for r in rs if not r.n_rollouts]
        if missing:
            raise ValueError(f"x='rollouts' needs each run's K (n_rollouts in its configuration); not in {missing}")
    if x == "robot_time":
        missing = without_robot_time(rs)
        if missing:
            raise ValueError(f"x='robot_time' needs robot time (a run on robots); none recorded in {missing}")
    groups = _by_task(rs)
    fig, axes = _figure(len(groups))
    for ax, (task, group) in zip(axes, groups.items()):
        for r in group:
            style = _style(r)
            if not r.costs.size:
                continue
            conv = convergence(r.costs).update
            label = _label(r, group) + (f", conv. {int(r.iterations[conv])}" if conv is not None else "")
            xs = _x_values(r, x)
            ax.plot(xs, _positive(r.costs), label=label, **style)
            if conv is not None:
                ax.plot(
                    [xs[conv]],
                    [r.costs[conv]],
                    marker="o",
                    markersize=5,
                    color=style["color"],
                    linestyle="none",
                )
        if optimum and group:
            opt = group[0].optimum
            if opt is not None and opt > 0:
                ax.axhline(opt, color="0.55", linewidth=0.8, zorder=0, label=f"J* = {opt:.6g}")
        shown = [r for r in group if r.costs.size]
        _update_axis(ax, task, "noiseless cost J (task cost units, log scale)", shown)
        if x == "rollouts":
            ax.set_xlabel("rollouts executed (u·K + 1)")
            if shown:
                ax.set_xlim(0, max(int(r.iterations[-1]) * r.n_rollouts + 1 for r in shown))
        elif x == "robot_time":
            ax.set_xlabel("robot time (s on the robots' clocks: resets and movements)")
            if shown:
                ax.set_xlim(0, max(float(_x_values(r, x)[-1]) for r in shown) or 1.0)
        ax.grid(True, which="minor", alpha=0.1)
        ax.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def without_robot_time(runs: Iterable[RecordedRun]) -> list[str]:
    """The files of the runs that recorded no robot time (``--x robot_time`` refuses them)."""
    return [r.file for r in runs if r.robot_time is None]


def _x_values(r: RecordedRun, x: str) -> np.ndarray:
    """The x of each recorded iteration: the update, u·K + 1, or the robot time until its cost."""
    if x == "rollouts":
        return r.iterations * r.n_rollouts + 1
    if x == "robot_time":
        curve = r.robot_time.curve(int(r.iterations[-1]) + 1)
        return np.array([curve[int(u)] for u in r.iterations])
    return r.iterations


def _update_axis(ax, task: str, ylabel: str, shown: list[RecordedRun]) -> None:
    """A log-scale panel against the update number, x from 0 to the last update shown."""
    ax.set_yscale("log")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("update u (number of updates of θ)")
    ax.set_ylabel(ylabel)
    ax.set_title(task)
    ax.grid(True, which="major", alpha=0.3)
    if shown:
        ax.set_xlim(0, max(int(r.iterations[-1]) for r in shown) or 1)


def plot_exploration(
    runs: Iterable[RecordedRun | str | os.PathLike[str]],
    path: str | os.PathLike[str],
    *,
    title: str | None = "Exploration magnitude λ = trace(Σ)/P",
) -> Path:
    """Exploration magnitude against update (log y), one line per run, one panel per task."""
    rs = [_as_run(r) for r in runs]
    groups = _by_task(rs)
    fig, axes = _figure(len(groups))
    for ax, (task, group) in zip(axes, groups.items()):
        for r in group:
            style = _style(r)
            if r.exploration.size:
                ax.plot(r.iterations, _positive(r.exploration), label=_label(r, group), **style)
        shown = [r for r in group if r.exploration.size]
        _update_axis(ax, task, "exploration λ = trace(Σ)/P (θ units², log scale)", shown)
        if shown:
            ax.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def _cost_marks(ax, task, t: np.ndarray, positions: np.ndarray, j: int) -> None:
    """Joint ``j``'s marks of the paper's costs: eq. (1)'s via-point and goal, or eq. (2)'s limits
    q_min/q_max (dashed) and the phase-0/π sample times."""
    if hasattr(task.cost, "via_index"):  # eq. (1)
        cst = task.cost
        ax.plot(
            [cst.via_time],
            [cst.via_point[j]],
            marker="X",
            markersize=10,
            color="black",
            linestyle="none",
            label=f"via-point (t_v = {cst.via_time:g} s, q_v = {cst.via_point[j]:g})",
        )
        ax.plot(
            [t[-1]],
            [task.dmp.goal[j]],
            marker="s",
            markersize=6,
            markerfacecolor="none",
            color="0.3",
            linestyle="none",
            label=f"goal g = {task.dmp.goal[j]:g}",
            clip_on=False,
            zorder=5,
        )
    elif hasattr(task.cost, "max_steps"):  # eq. (2)
        cst = task.cost
        ax.axhline(cst.q_max[j], color="#d62728", linestyle="--", linewidth=1.0, label="q_max = g + A/2")
        ax.axhline(cst.q_min[j], color="#1f77b4", linestyle="--", linewidth=1.0, label="q_min = g − A/2")
        ax.axhline(cst.baseline[j], color="0.7", linestyle=":", linewidth=0.8, label="baseline g")
        for i in cst.max_steps:
            ax.axvline(t[i], color="#d62728", alpha=0.15, linewidth=1.0)
        for i in cst.min_steps:
            ax.axvline(t[i], color="#1f77b4", alpha=0.15, linewidth=1.0)
        ax.plot(
            t[cst.max_steps],
            positions[cst.max_steps, j],
            marker="^",
            color="#d62728",
            linestyle="none",
            label="phase 0 samples",
        )
        ax.plot(
            t[cst.min_steps],
            positions[cst.min_steps, j],
            marker="v",
            color="#1f77b4",
            linestyle="none",
            label="phase π samples",
        )


def plot_trajectory(
    run: RecordedRun | str | os.PathLike[str],
    path: str | os.PathLike[str],
    iteration: int | None = None,
    *,
    initial: bool = True,
) -> Path:
    """The learned trajectory of ``iteration`` (default: the last) per joint against time; with the
    via-point (t_v, q_v) for discrete tasks, or the limits q_min/q_max (dashed) and the phase-0/π
    sample times for rhythmic ones.  ``initial``: also the trajectory of iteration 0 (grey).  A run
    measured on a robot also shows what the robot did with it (executed, black) beside the plan."""
    r = _as_run(run)
    traj = r.learned_trajectory(iteration)
    executed = r.executed_trajectory(traj.iteration)
    first = None
    if initial and traj.iteration != 0:
        try:
            first = r.learned_trajectory(0)
        except LookupError:
            first = None
    task = r.task
    names = traj.joint_names
    fig, axes = _figure(len(names), width=7.5, height=2.6, ncols=1)
    report = task.constraint_report(traj.positions)
    cost = dict(zip(r.iterations.tolist(), r.costs.tolist())).get(traj.iteration)
    # the cost's own report, whatever the cost (the paper's: the via-point distance, or the amplitude limits)
    info = ", ".join(f"{k.replace('_', ' ')} {v:.3g}" for k, v in report.items()) or f"cost {task.cost_name}"
    head = f"{task.name} — {variant_label(r.variant)}, run {r.run_id}, iteration {traj.iteration}" + (
        "" if r.complete else " [incomplete run]"
    )
    sub = info + (f"; cost {cost:.6g} = {cost / r.optimum:.6f} J*" if cost is not None and r.optimum else "")
    fig.suptitle(f"{head}\n{sub}", fontsize="medium")
    t = traj.times
    color = VARIANT_STYLES.get(r.variant, _OTHER_STYLE)["color"]
    for j, ax in enumerate(axes):
        if first is not None:
            ax.plot(
                first.times,
                first.positions[:, j],
                color="0.6",
                linestyle="--",
                linewidth=1.0,
                label="initial (iteration 0)",
            )
        planned = "learned, planned" if executed is not None else "learned"
        ax.plot(t, traj.positions[:, j], color=color, linewidth=2.0, label=f"{planned} (iteration {traj.iteration})")
        if executed is not None:
            ax.plot(
                executed.times,
                executed.positions[:, j],
                color="black",
                linewidth=1.0,
                label=f"executed on the robot (iteration {traj.iteration})",
            )
        _cost_marks(ax, task, t, traj.positions, j)
        ax.set_ylabel(f"{names[j]} position q (m or rad)")
        ax.grid(True, alpha=0.3)
        ax.set_xlim(0.0, float(t[-1]))
        ax.legend(fontsize="x-small", loc="best", ncols=2)  # every panel: the via-point/limits are per joint
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def has_hand_path(run: RecordedRun | str | os.PathLike[str]) -> bool:
    """The run's task has task-space terms (a hand on a robot model) whose path can be drawn."""
    return getattr(_as_run(run).task.cost, "task_space", None) is not None


def _region_outline(ax, region, axes_ij: tuple[int, int]) -> None:
    """The forbidden region's outline in the projection on axes (i, j): a circle or a rectangle,
    and dashed its margin."""

    shape, center, size, margin = region
    i, j = axes_ij
    style = dict(facecolor="#d62728", alpha=0.25, edgecolor="#d62728", label=f"forbidden {shape}")
    if shape == "sphere":
        ax.add_patch(Circle((center[i], center[j]), size, **style))
        if margin > 0:
            ax.add_patch(Circle((center[i], center[j]), size + margin, fill=False, ls="--", ec="#d62728", lw=0.8))
    else:
        lo = (center[i] - size[i], center[j] - size[j])
        ax.add_patch(Rectangle(lo, 2 * size[i], 2 * size[j], **style))
        if margin > 0:
            lo_m = (lo[0] - margin, lo[1] - margin)
            ax.add_patch(
                Rectangle(lo_m, 2 * (size[i] + margin), 2 * (size[j] + margin), fill=False, ls="--", ec="#d62728")
            )


def plot_hand_path(
    run: RecordedRun | str | os.PathLike[str],
    path: str | os.PathLike[str],
    iteration: int | None = None,
    *,
    initial: bool = True,
) -> Path:
    """The hand's path in Cartesian space (the task's ``hand_frame``, by the robot model's forward
    kinematics of the joint positions): the learned (planned) movement of ``iteration`` (default:
    the last), what the robot did with it where the run was measured on a robot (executed), and
    iteration 0 (grey) — seen from above (x–y) and from the side (x–z), with the hand's goal, its
    via-point and the forbidden region; a third panel gives the region's clearance against time.
    ValueError when the task has no task-space terms."""
    r = _as_run(run)
    terms = getattr(r.task.cost, "task_space", None)
    if terms is None:
        raise ValueError(f"{r.file}: task {r.task.name!r} has no task-space terms (no hand to draw)")
    traj = r.learned_trajectory(iteration)
    paths = []
    if initial and traj.iteration != 0:
        try:
            paths.append(("initial (iteration 0)", r.learned_trajectory(0), dict(color="0.6", ls="--", lw=1.0)))
        except LookupError:
            pass
    color = VARIANT_STYLES.get(r.variant, _OTHER_STYLE)["color"]
    paths.append((f"planned (iteration {traj.iteration})", traj, dict(color=color, lw=2.0)))
    executed = r.executed_trajectory(traj.iteration)
    if executed is not None:
        paths.append((f"executed on the robot (iteration {traj.iteration})", executed, dict(color="black", lw=1.0)))
    fig, axes = _figure(3, width=5.2, height=4.4, ncols=3)
    names = "xyz"
    report = terms.report(traj.positions, r.task.dmp.times)
    head = (
        f"{r.task.name} — hand '{terms.frames[0]}' — {VARIANT_STYLES.get(r.variant, {}).get('label', r.variant)}, "
        f"run {r.run_id}, iteration {traj.iteration}" + ("" if r.complete else " [incomplete run]")
    )
    sub = ", ".join(f"{k.replace('_', ' ')} {v:.3g}" for k, v in report.items())
    fig.suptitle(f"{head}\n{sub}", fontsize="medium")
    for ax, (i, j) in zip(axes[:2], ((0, 1), (0, 2))):
        if terms.region is not None:
            _region_outline(ax, terms.region, (i, j))
        for label, tr, style in paths:
            hand = terms.hand_path(tr.positions)
            ax.plot(hand[:, i], hand[:, j], label=label, **style)
            ax.plot(hand[0, i], hand[0, j], marker="o", color=style["color"], markersize=4, linestyle="none")
        if terms.via is not None:
            step, point = terms.via
            ax.plot(
                point[i], point[j], marker="X", markersize=10, color="black", linestyle="none",
                label=f"via-point (t_v = {r.task.dmp.times[step]:g} s)",
            )  # fmt: skip
        if terms.goal is not None:
            ax.plot(
                terms.goal[i], terms.goal[j], marker="s", markersize=8, markerfacecolor="none", color="0.2",
                linestyle="none", label="hand goal",
            )  # fmt: skip
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{names[i]} (m, world frame)")
        ax.set_ylabel(f"{names[j]} (m)")
        ax.set_title("from above" if j == 1 else "from the side")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize="x-small", loc="best")
    ax = axes[2]
    if terms.region is not None:
        for label, tr, style in paths:
            ax.plot(tr.times, terms.distances(tr.positions).min(axis=-1), label=label, **style)
        ax.axhline(0.0, color="#d62728", linewidth=1.0, label="the region's surface")
        if terms.region[3] > 0:
            ax.axhline(terms.region[3], color="#d62728", linestyle="--", linewidth=0.8, label="margin")
        ax.set_ylabel("clearance (m): min signed distance of the points")
    else:
        for label, tr, style in paths:
            hand = terms.hand_path(tr.positions)
            ax.plot(tr.times, np.sqrt(((np.gradient(hand, tr.times, axis=0)) ** 2).sum(-1)), label=label, **style)
        ax.set_ylabel("hand speed (m/s)")
    ax.set_xlabel("time (s)")
    ax.set_title("clearance from the region" if terms.region is not None else "hand speed")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="x-small", loc="best")
    return _save(fig, path)
