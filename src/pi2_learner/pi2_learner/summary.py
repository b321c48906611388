"""The summary table of runs, from result dicts (``RunResult`` as JSON, in-process or ROS)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from .convergence import REFERENCE_OPTIMUM, convergence, first_within, reference, rollouts_at
from .learning_run import format_duration

__all__ = ["summary_table"]


def _fmt(x) -> str:
    return "-" if x is None else str(x)


def _duration(seconds: float | None) -> str:
    return "-" if seconds is None else format_duration(seconds)


def summary_table(runs: Iterable[Mapping], optima: Mapping[str, float] | None = None) -> str:
    """One line per run: initial/final cost, final/J*, constraint, convergence updates, the updates
    within 5 % and 1 % of the reference (``ref``: J* where known and no robot measured the costs, else
    ``best``, the best cost the run recorded), the rollouts executed until 1 % (u·K + 1: what a robot
    pays), time; a run on robots (a result with ``robot_time``) adds the robot time, in all and until 1 %."""
    runs = list(runs)
    robots = any(r.get("robot_time") is not None for r in runs)
    lines = [
        f"{'task':12} {'variant':9} {'seed':>4} {'initial':>11} {'final':>11} {'final/J*':>10} "
        f"{'constraint':>26} {'conv':>5} {'ref':>4} {'≤5%':>5} {'≤1%':>5} {'rollouts':>8} {'time':>7}"
        + (f" {'robot time':>14} {'robot ≤1%':>14}" if robots else "")
    ]
    for r in runs:
        c = r["costs"]
        opt = r.get("optimum") or (optima or {}).get(r["task"])
        con = r.get("constraints", {})
        if "via_point_distance" in con:
            text = f"via dist {con['via_point_distance']:.4f}"
        elif "extremum_error" in con:
            text = f"limits +{con['limit_violation']:.3f} ext {con['extremum_error']:.3f}"
        elif con:  # a plug-in cost's own report: its first entry
            k, v = next(iter(con.items()))
            text = f"{k} {v:.4g}"
        else:
            text = "-"
        conv = convergence(c).update
        ratio = f"{c[-1] / opt:10.6f}" if opt else f"{'-':>10}"
        ref, ref_name = reference(c, opt, measured_on_robot=r.get("robot_time") is not None)
        w5 = first_within(c, ref, 0.05)
        w1 = first_within(c, ref, 0.01)
        k = r.get("n_rollouts")
        n1 = rollouts_at(w1, k) if k else None
        line = (
            f"{r['task']:12} {r['variant']:9} {_fmt(r.get('seed')):>4} {c[0]:11.4g} {c[-1]:11.5g} "
            f"{ratio} {text:>26} {_fmt(conv):>5} {'J*' if ref_name == REFERENCE_OPTIMUM else 'best':>4} "
            f"{_fmt(w5):>5} {_fmt(w1):>5} {_fmt(n1):>8} {r.get('wall_time', 0):6.1f}s"
        )
        if robots:
            total, curve = r.get("robot_time"), r.get("cumulative_robot_time")
            until = curve[w1] if curve and w1 is not None and w1 < len(curve) else None
            line += f" {_duration(total):>14} {_duration(until):>14}"
        lines.append(line)
    return "\n".join(lines)
