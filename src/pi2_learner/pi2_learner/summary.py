"""The summary table of runs, from result dicts (``RunResult`` as JSON, in-process or ROS)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from .convergence import convergence, first_within, rollouts_at

__all__ = ["summary_table"]


def _fmt(x) -> str:
    return "-" if x is None else str(x)


def summary_table(runs: Iterable[Mapping], optima: Mapping[str, float] | None = None) -> str:
    """One line per run: initial/final cost, final/J*, constraint, convergence updates, the rollouts
    executed to 1 % of J* (u·K + 1: what a robot pays), time."""
    lines = [
        f"{'task':12} {'variant':9} {'seed':>4} {'initial':>11} {'final':>11} {'final/J*':>10} "
        f"{'constraint':>26} {'conv':>5} {'≤5%J*':>6} {'≤1%J*':>6} {'rollouts':>8} {'time':>7}"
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
        w5 = first_within(c, opt, 0.05) if opt else None
        w1 = first_within(c, opt, 0.01) if opt else None
        k = r.get("n_rollouts")
        n1 = rollouts_at(w1, k) if k else None
        lines.append(
            f"{r['task']:12} {r['variant']:9} {_fmt(r.get('seed')):>4} {c[0]:11.4g} {c[-1]:11.5g} "
            f"{ratio} {text:>26} {_fmt(conv):>5} {_fmt(w5):>6} {_fmt(w1):>6} {_fmt(n1):>8} "
            f"{r.get('wall_time', 0):6.1f}s"
        )
    return "\n".join(lines)
