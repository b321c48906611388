#!/usr/bin/env python3
"""Covariance-bound bench: which eigenvalue bounds of the CMA variants (pi2-cma, pibb-cma) to use by default.

    .venv/bin/python bench/bench_covariance_bound.py                 # the grid below, 4 tasks x seeds 1-3
    .venv/bin/python bench/bench_covariance_bound.py --updates 300 --seeds 1 --tasks discrete_2d

The CMA variants bound the eigenvalues of Σ from below by max(a, r·λ_max): an absolute floor a
(``eigenvalue_floor``, here as a fraction of λ_init) and a bound r relative to the largest eigenvalue
(``eigenvalue_floor_relative``; Stulp & Sigaud's PI²-CMA code bounds relative to the largest eigenvalue,
0.01 by default, optionally with an absolute bound too).  For every (r, a) of the grid, task and seed the
in-process runner runs U updates with K = 100 and λ_init = 100; CMA-ES (pycma) is the baseline.  Per
cell: the median over seeds of the first update within 1 % of J*, its ratio to CMA-ES's, and the worst
final c_U/J* − 1.  Writes bench/results/covariance_bound.{md,json}.  It measures; it asserts nothing.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # 30x30 matrices: BLAS threads only cost; set before numpy
os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import multiprocessing as mp  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from bench_common import TASKS, task_and_optimum  # noqa: E402

from pi2_learner.convergence import first_within  # noqa: E402
from pi2_learner.experiment import run_experiment  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
LAMBDA_INIT = 100.0
RELATIVE = (0.0, 1e-3, 1e-2, 1e-1)  # r
ABSOLUTE = (1e-3, 1e-4, 1e-6, 1e-9)  # a / λ_init (1e-3 and 1e-4: the old discrete and rhythmic floors)
GRID = {
    "pibb-cma": [(r, a) for r in RELATIVE for a in ABSOLUTE],
    "pi2-cma": [(r, a) for r in (0.0, 1e-2) for a in (1e-3, 1e-4, 1e-6)],
}


def _run(job):
    task_name, variant, seed, updates, r, a = job
    task, opt = task_and_optimum(task_name)
    kw = {} if variant == "cma-es" else {"eigenvalue_floor": a * LAMBDA_INIT, "eigenvalue_floor_relative": r}
    t0 = time.perf_counter()
    res = run_experiment(task, variant, seed=seed, updates=updates, lambda_init=LAMBDA_INIT, with_optimum=False, **kw)
    return {
        "task": task_name,
        "variant": variant,
        "seed": seed,
        "relative": r,
        "absolute": a,
        "within_1pct_at": first_within(res.costs, opt, 0.01),
        "final_excess": res.costs[-1] / opt - 1.0,
        "final_exploration": res.exploration[-1],
        "time": time.perf_counter() - t0,
    }


def _median_updates(values):
    got = sorted(v for v in values if v is not None)
    return statistics.median_low(got) if len(got) == len(values) else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--tasks", nargs="+", default=TASKS, choices=TASKS)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    jobs = [(t, "cma-es", s, args.updates, None, None) for t in args.tasks for s in args.seeds]
    jobs += [
        (t, v, s, args.updates, r, a)
        for v, cells in GRID.items()
        for (r, a) in cells
        for t in args.tasks
        for s in args.seeds
    ]
    t0 = time.perf_counter()
    with mp.Pool(args.workers) as pool:
        rows = pool.map(_run, jobs, chunksize=1)
    wall = time.perf_counter() - t0
    head = (
        f"{machine_line()}; OPENBLAS_NUM_THREADS=1, {args.workers} worker processes; "
        f"{args.updates} updates, K = 100, λ_init = {LAMBDA_INIT:g}, seeds {args.seeds}; wall time {wall:.0f} s."
    )
    base = {
        t: _median_updates([x["within_1pct_at"] for x in rows if x["task"] == t and x["variant"] == "cma-es"])
        for t in args.tasks
    }
    lines = [
        "# Covariance bound of the CMA variants: eigenvalues ≥ max(a, r·λ_max)",
        "",
        head,
        "",
        "Cells: median over seeds of the first update within 1 % of J* (× CMA-ES's; '-' if a seed never "
        "gets there) / worst final c_U/J* − 1.",
        "",
        "CMA-ES (pycma) within 1 %: " + ", ".join(f"{t} {base[t]}" for t in args.tasks),
        "",
    ]
    for variant, cells in GRID.items():
        lines += [
            f"## {variant}",
            "",
            "| r | a/λ_init | " + " | ".join(args.tasks) + " |",
            "|---:|---:|" + "---:|" * len(args.tasks),
        ]
        for r, a in cells:
            out = []
            for t in args.tasks:
                sel = [
                    x
                    for x in rows
                    if x["variant"] == variant and x["task"] == t and x["relative"] == r and x["absolute"] == a
                ]
                u = _median_updates([x["within_1pct_at"] for x in sel])
                ratio = f" ({u / base[t]:.2f}×)" if u is not None and base[t] else ""
                out.append(f"{u if u is not None else '-'}{ratio} / {max(x['final_excess'] for x in sel):.1e}")
            lines.append(f"| {r:g} | {a:g} | " + " | ".join(out) + " |")
        lines.append("")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "covariance_bound.md").write_text("\n".join(lines) + "\n")
    (RESULTS / "covariance_bound.json").write_text(json.dumps({"header": head, "runs": rows}, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
