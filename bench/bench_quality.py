#!/usr/bin/env python3
"""Quality bench: how close each learner gets to the exact optimum J* of the paper's four tasks.

    .venv/bin/python bench/bench_quality.py                      # the full bench (5 variants x 4 tasks x 3 seeds)
    .venv/bin/python bench/bench_quality.py --updates 100 --seeds 1 --variants pibb-cma cma-es --tasks discrete_3d

Every task's noiseless cost is convex in θ, so ``dmp_executor.optimum.exact_optimum`` gives its exact
minimum J*.  For every task × variant × seed the in-process runner (``pi2_learner.experiment.run_experiment``,
K rollouts, λ_init from the task's config file) runs U updates; per run we keep the final cost c_U / J*, the
first update within 5 %, 1 % and 0.1 % of J*, and the paper's convergence update (``convergence.py``).
Per task and variant the table gives the median and the worst of the seeds for c_U / J* and the median
over seeds of the updates ('-' where the median seed never gets there).

Writes bench/results/quality.md and bench/results/quality.json (per-seed numbers; the cost curves are
reduced to a few checkpoints).  Nothing here asserts anything: it measures and reports.
"""

from __future__ import annotations

import os

# 30x30 matrices and (1 x n) products: BLAS threads only cost, and 2 worker processes share 2 cores.
# Set before numpy is imported (here and in every worker process, which imports this module).
os.environ["OPENBLAS_NUM_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"
os.environ["MKL_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import multiprocessing as mp  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from dmp_executor.optimum import exact_optimum  # noqa: E402
from dmp_executor.paper_tasks import PAPER_TASKS as PAPER_TASK_NAMES  # noqa: E402
from dmp_executor.task import load_task  # noqa: E402
from pi2_learner.convergence import first_within  # noqa: E402
from pi2_learner.experiment import run_experiment  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402
from pi2_learner.variants import (  # noqa: E402
    DEFAULT_LAMBDA_INIT,
    VARIANTS,
    learner_settings,
    variant_options,
)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
PAPER_TASKS = list(PAPER_TASK_NAMES)
ALL_VARIANTS = list(VARIANTS)
TARGET_VARIANT, TARGET_TOL = "pibb-cma", 1e-3  # the issue: pibb-cma within 0.1 % of J* on all tasks
BASELINE_VARIANT = "cma-es"
CHECKPOINTS = (0, 10, 50, 100, 200, 500, 1000)

_TASKS: dict[str, tuple] = {}  # per process: task name -> (Task, learner params of its file, J*)


def _task(name: str):
    if name not in _TASKS:
        path = ROOT / "config" / f"{name}.yaml"
        task = load_task(path)
        params = {"lambda_init": DEFAULT_LAMBDA_INIT, **learner_settings(path)}  # filtered per variant in _run
        params.pop("n_rollouts", None)
        _TASKS[name] = (task, params, exact_optimum(task).cost)
    return _TASKS[name]


def _run(job: tuple[str, str, int, int, int]) -> dict:
    """One run; returns the per-seed numbers (no full curves)."""
    task_name, variant, seed, updates, rollouts = job
    task, params, opt = _task(task_name)
    lam = params["lambda_init"]
    t0 = time.perf_counter()
    r = run_experiment(
        task,
        variant,
        seed=seed,
        updates=updates,
        n_rollouts=rollouts,
        with_optimum=False,
        **variant_options(variant, params),
    )
    total = time.perf_counter() - t0
    c = np.asarray(r.costs)
    best_u = int(np.argmin(c))
    return {
        "task": task_name,
        "variant": variant,
        "seed": seed,
        "updates": updates,
        "n_rollouts": rollouts,
        "lambda_init": lam,
        "eigenvalue_floor": params.get("eigenvalue_floor"),
        "optimum": opt,
        "initial_cost": float(c[0]),
        "final_cost": float(c[-1]),
        "final_over_optimum": float(c[-1] / opt),
        "best_cost": float(c[best_u]),
        "best_cost_update": best_u,
        "best_over_optimum": float(c[best_u] / opt),
        "within_5pct_at": first_within(c, opt, 0.05),
        "within_1pct_at": first_within(c, opt, 0.01),
        "within_0.1pct_at": first_within(c, opt, 0.001),
        "converged_at": r.convergence["converged_at"],
        "decrease_95_at": r.convergence["decrease_95_at"],
        "settled_1pct_at": r.convergence["settled_1pct_at"],
        "cost_over_optimum_at": {str(u): float(c[u] / opt) for u in CHECKPOINTS if u < c.size},
        "final_exploration": float(r.exploration[-1]),
        "constraints": r.constraints,
        "wall_time": total,  # the whole run_experiment call
        "loop_wall_time": r.wall_time,  # its update loop
        "worker_pid": os.getpid(),
    }


def _median_update(values: list[int | None]) -> float:
    """Lower median over seeds with 'never' as +inf (so '-' when the median seed never gets there)."""
    return statistics.median_low([math.inf if v is None else v for v in values])


def _fmt_update(values: list[int | None]) -> str:
    m = _median_update(values)
    reached = sum(v is not None for v in values)
    text = "-" if math.isinf(m) else str(int(m))
    return text if reached == len(values) else f"{text} ({reached}/{len(values)})"


def _aggregate(runs: list[dict], tasks: list[str], variants: list[str]) -> list[dict]:
    rows = []
    for t in tasks:
        for v in variants:
            rs = sorted((r for r in runs if r["task"] == t and r["variant"] == v), key=lambda r: r["seed"])
            if not rs:
                continue
            ratios = [r["final_over_optimum"] for r in rs]
            rows.append(
                {
                    "task": t,
                    "variant": v,
                    "seeds": [r["seed"] for r in rs],
                    "optimum": rs[0]["optimum"],
                    "final_over_optimum_median": float(np.median(ratios)),
                    "final_over_optimum_worst": float(max(ratios)),
                    "final_over_optimum_per_seed": ratios,
                    "within_5pct_at": [r["within_5pct_at"] for r in rs],
                    "within_1pct_at": [r["within_1pct_at"] for r in rs],
                    "within_0.1pct_at": [r["within_0.1pct_at"] for r in rs],
                    "converged_at": [r["converged_at"] for r in rs],
                    "wall_time_median": float(np.median([r["wall_time"] for r in rs])),
                }
            )
    return rows


def _markdown(rows: list[dict], runs: list[dict], meta: dict) -> str:
    out = [
        f"# Quality bench: final cost / J* ({meta['updates']} updates, K = {meta['n_rollouts']}, "
        f"seeds {', '.join(map(str, meta['seeds']))})",
        "",
    ]
    out += [
        f"{machine_line()}. OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']} (also OMP/MKL = 1, "
        f"set before numpy was imported), {meta['workers']} worker processes. "
        f"Total wall time {meta['total_wall_time']:.1f} s; "
        f"load average before/after {meta['loadavg_start']} / {meta['loadavg_end']}.",
        "",
    ]
    out += [
        "final/J*: median and worst (largest) over the seeds. Updates: median over seeds (lower median "
        "for an even count) of the first update u with c_u ≤ (1 + tol)·J*; '-' if the median seed never "
        "gets there, '(n/m)' if only n of m seeds do. conv: the paper's convergence update "
        "(95 % decrease from c_0, or settled to < 1 % changes; convergence.py). time: median wall time "
        "of one run (2 runs share the 2 cores).",
        "",
    ]
    by_task: dict[str, list[dict]] = {}
    for r in rows:
        by_task.setdefault(r["task"], []).append(r)
    for t, rs in by_task.items():
        lam = next(r["lambda_init"] for r in runs if r["task"] == t)
        out += [f"## {t} (J* = {rs[0]['optimum']:.10g}, λ_init = {lam:g})", ""]
        out += [
            "| variant | final/J* median | final/J* worst | ≤ 5 % J* at | ≤ 1 % J* at | ≤ 0.1 % J* at "
            "| conv | time (s) |",
            "|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for r in rs:
            out.append(
                f"| {r['variant']} | {r['final_over_optimum_median']:.6f} | "
                f"{r['final_over_optimum_worst']:.6f} | {_fmt_update(r['within_5pct_at'])} | "
                f"{_fmt_update(r['within_1pct_at'])} | {_fmt_update(r['within_0.1pct_at'])} | "
                f"{_fmt_update(r['converged_at'])} | {r['wall_time_median']:.1f} |"
            )
        out.append("")
    out += _target_lines(rows)
    return "\n".join(out) + "\n"


def _target_lines(rows: list[dict]) -> list[str]:
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    get = {(r["task"], r["variant"]): r for r in rows}
    out = []
    if any(v == TARGET_VARIANT for _, v in get):
        out += [f"## Target: {TARGET_VARIANT} within {100 * TARGET_TOL:g} % of J* (worst seed)", ""]
        out += [
            f"| task | {TARGET_VARIANT} worst final/J* − 1 | met | {TARGET_VARIANT} ≤ 1 % at "
            f"| {BASELINE_VARIANT} ≤ 1 % at | ratio {TARGET_VARIANT}/{BASELINE_VARIANT} |",
            "|---|---:|:---:|---:|---:|---:|",
        ]
        for t in tasks:
            a = get.get((t, TARGET_VARIANT))
            if a is None:
                continue
            excess = a["final_over_optimum_worst"] - 1.0
            met = "yes" if excess <= TARGET_TOL else "NO"
            b = get.get((t, BASELINE_VARIANT))
            ma = _median_update(a["within_1pct_at"])
            if b is None:
                fb, ratio = "(not run)", "-"
            else:
                mb = _median_update(b["within_1pct_at"])
                fb = _fmt_update(b["within_1pct_at"])
                ratio = f"{ma / mb:.2f}" if not (math.isinf(ma) or math.isinf(mb)) and mb > 0 else "-"
            out.append(f"| {t} | {excess:.2e} | {met} | {_fmt_update(a['within_1pct_at'])} | {fb} | {ratio} |")
        out.append("")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--variants", nargs="+", default=ALL_VARIANTS, choices=list(VARIANTS))
    ap.add_argument("--tasks", nargs="+", default=PAPER_TASKS, choices=PAPER_TASKS)
    ap.add_argument("--rollouts", type=int, default=100, help="K (one of them noiseless)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (the machine has 2 cores)")
    ap.add_argument("--out", type=Path, default=RESULTS, help="directory for quality.md and quality.json")
    args = ap.parse_args(argv)

    print(
        f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']} (set before importing numpy; also "
        f"OMP_NUM_THREADS=MKL_NUM_THREADS=1), workers={args.workers}, os.cpu_count()={os.cpu_count()}",
        flush=True,
    )
    load0 = " ".join(f"{x:.2f}" for x in os.getloadavg())
    # longest runs first (pi2 is ~10x the others) so that the two workers finish together
    order = {"pi2": 0, "pi2-cma": 1, "cma-es": 2, "pibb-cma": 3, "pibb": 4}
    jobs = [(t, v, s, args.updates, args.rollouts) for v in args.variants for t in args.tasks for s in args.seeds]
    jobs.sort(key=lambda j: order.get(j[1], 9))
    t0 = time.perf_counter()
    runs = []
    if args.workers > 1:
        with mp.get_context("spawn").Pool(args.workers) as pool:
            it = pool.imap_unordered(_run, jobs)
            for i, r in enumerate(it, 1):
                runs.append(r)
                _progress(i, len(jobs), r, t0)
    else:
        for i, j in enumerate(jobs, 1):
            runs.append(_run(j))
            _progress(i, len(jobs), runs[-1], t0)
    total = time.perf_counter() - t0
    load1 = " ".join(f"{x:.2f}" for x in os.getloadavg())

    rank_t = {t: i for i, t in enumerate(args.tasks)}
    rank_v = {v: i for i, v in enumerate(args.variants)}
    runs.sort(key=lambda r: (rank_t[r["task"]], rank_v[r["variant"]], r["seed"]))
    rows = _aggregate(runs, args.tasks, args.variants)
    meta = {
        "updates": args.updates,
        "n_rollouts": args.rollouts,
        "seeds": args.seeds,
        "variants": args.variants,
        "tasks": args.tasks,
        "workers": args.workers,
        "openblas_num_threads": os.environ["OPENBLAS_NUM_THREADS"],
        "numpy": np.__version__,
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "total_wall_time": total,
        "loadavg_start": load0,
        "loadavg_end": load1,
        "sum_of_run_wall_times": float(sum(r["wall_time"] for r in runs)),
    }
    md = _markdown(rows, runs, meta)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "quality.md").write_text(md)
    (args.out / "quality.json").write_text(json.dumps({"meta": meta, "summary": rows, "runs": runs}, indent=1))
    print("\n" + md)
    print(f"wrote {args.out / 'quality.md'} and {args.out / 'quality.json'}")
    print(
        f"total wall time {total:.1f} s ({len(jobs)} runs, {args.workers} workers; sum of run times "
        f"{meta['sum_of_run_wall_times']:.1f} s)"
    )
    return 0


def _progress(i: int, n: int, r: dict, t0: float) -> None:
    print(
        f"[{i:3d}/{n}] {time.perf_counter() - t0:7.1f}s  {r['task']:12} {r['variant']:9} seed={r['seed']} "
        f"final/J*={r['final_over_optimum']:.6f} ≤1%@{r['within_1pct_at']} conv@{r['converged_at']} "
        f"({r['wall_time']:.1f} s)",
        flush=True,
    )


if __name__ == "__main__":
    sys.exit(main())
