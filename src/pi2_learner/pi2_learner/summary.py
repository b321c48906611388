"""The summary table of runs, from result dicts (``RunResult`` as JSON, in-process or ROS)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from .convergence import REFERENCE_OPTIMUM, rollouts_at, sent_convergence
from .learning_run import format_duration

__all__ = ["summary_table"]


def _fmt(x) -> str:
    return "-" if x is None else str(x)


def _duration(seconds: float | None) -> str:
    return "-" if seconds is None else format_duration(seconds)


def _constraint_text(con: Mapping[str, float]) -> str:
    """The task's own figures: the paper's via-point distance or amplitude limits, else every entry of
    the cost's report (its task terms first), a position-limit excursion only where there is one."""
    if "extremum_error" in con:
        return f"limits +{con['limit_violation']:.3f} ext {con['extremum_error']:.3f}"
    if set(con) == {"via_point_distance"}:
        return f"via dist {con['via_point_distance']:.4f}"
    parts = [f"{k} {v:.4g}" for k, v in con.items() if not (k == "limit_violation" and v == 0.0)]
    return ", ".join(parts) or "-"


def summary_table(runs: Iterable[Mapping], optima: Mapping[str, float] | None = None) -> str:
    """One line per run: initial/final cost, final/J*, constraint, convergence updates, the updates
    within 5 % and 1 % of the reference (``ref``: J* where known and no robot measured the costs, else
    ``best``, the best cost the run recorded), the rollouts executed until 1 % (u·K + 1: what a robot
    pays), time; a run on robots (a result with ``robot_time``) adds the robot time, in all and until 1 %.
    Where a robot measured the final movement (``measured_constraints``) the constraint column gives
    those figures ("measured: …", the executed, settled movement), and convergence leaves out the
    updates whose noiseless rollout was never sent (``not_sent``: beyond the limits)."""
    runs = list(runs)
    robots = any(r.get("robot_time") is not None for r in runs)
    texts = []
    for r in runs:
        measured = r.get("measured_constraints")
        texts.append(
            ("measured: " + _constraint_text(measured)) if measured else _constraint_text(r.get("constraints") or {})
        )
    width = max([26] + [len(x) for x in texts])
    lines = [
        f"{'task':12} {'variant':9} {'seed':>4} {'initial':>11} {'final':>11} {'final/J*':>10} "
        f"{'constraint':>{width}} {'conv':>5} {'ref':>4} {'≤5%':>5} {'≤1%':>5} {'rollouts':>8} {'time':>7}"
        + (f" {'robot time':>14} {'robot ≤1%':>14}" if robots else "")
    ]
    for r, text in zip(runs, texts):
        c = r["costs"]
        opt = r.get("optimum") or (optima or {}).get(r["task"])
        sc = sent_convergence(c, r.get("not_sent") or (), opt, measured_on_robot=r.get("robot_time") is not None)
        conv, ref_name, w5, w1 = sc["converged_at"], sc["reference"], sc["within_5pct_at"], sc["within_1pct_at"]
        ratio = f"{c[-1] / opt:10.6f}" if opt else f"{'-':>10}"
        k = r.get("n_rollouts")
        n1 = rollouts_at(w1, k) if k else None
        line = (
            f"{r['task']:12} {r['variant']:9} {_fmt(r.get('seed')):>4} {c[0]:11.4g} {c[-1]:11.5g} "
            f"{ratio} {text:>{width}} {_fmt(conv):>5} {'J*' if ref_name == REFERENCE_OPTIMUM else 'best':>4} "
            f"{_fmt(w5):>5} {_fmt(w1):>5} {_fmt(n1):>8} {r.get('wall_time', 0):6.1f}s"
        )
        if robots:
            total, curve = r.get("robot_time"), r.get("cumulative_robot_time")
            until = curve[w1] if curve and w1 is not None and w1 < len(curve) else None
            line += f" {_duration(total):>14} {_duration(until):>14}"
        lines.append(line)
    return "\n".join(lines)
