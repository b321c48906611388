#!/usr/bin/env python3
"""Rollouts bench: how many rollouts (what a robot pays) each learner needs, side by side.

    nice -n 10 .venv/bin/python bench/bench_rollouts.py                       # the grid below
    nice -n 10 .venv/bin/python bench/bench_rollouts.py --budget 2000 --seeds 1 --tasks discrete_2d --grid small

For the four tasks and seeds 1-5, in process, each configuration runs until a fixed budget of
rollouts (``--budget``; U = budget // K updates, then the final evaluation): the PI² variants with K
new rollouts per update, R of earlier updates reused (``reuse``), λ_init around its default, and
for the CMA variants a covariance learning rate c (``covariance_learning_rate``); pycma
(``cma-es``) at its default population size 4 + ⌊3 ln P⌋ (K = that + 1: the mean is evaluated once
per generation, like the PI² variants' noiseless rollout) and at the PI² variants' K.  Per
configuration and task: the rollouts to the first cost within 1 % of J* (u·K + 1,
``convergence.rollouts_at``), median and worst over the seeds ('-' when a seed never gets there),
and the median final c/J* after the budget.  The grid is staged to fit the machine (2 shared
cores shared with 7 other engineers, ≲ 40 min under nice): PI^BB-CMA at K = 10 with R ∈ {0, 5}
and c ∈ {1, 0.3}, at K = 20 (c = 0.3, R ∈ {0, 10}), K = 5 (c = 0.3) and K = 100 (the paper's),
λ_init ∈ {30, 300} at K = 10, R = 5, c = 0.3; PI²-CMA, PI^BB and PI² at K = 10, R = 5 (PI²-CMA with
c = 0.3); pycma at its default population and at K ∈ {10, 20}.  Every finished run is appended to
bench/results/<out>.rows.jsonl as it ends; ``--from-rows`` makes the tables and the figure from
such a file (a run cut short by the clock still gives the configurations it finished).  Writes
bench/results/rollouts.{md,json} and rollouts.png (cost against rollouts, median over seeds, of
the best configuration of each variant and pycma).  It measures; it asserts
nothing.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # small matrices: BLAS threads only cost; set before numpy
os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import multiprocessing as mp  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from dmp_executor.optimum import exact_optimum  # noqa: E402
from dmp_executor.task import load_task  # noqa: E402
from pi2_learner.convergence import first_within, rollouts_at  # noqa: E402
from pi2_learner.experiment import run_experiment  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402
from pi2_learner.variants import DEFAULT_LAMBDA_INIT  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
TASKS = ["discrete_2d", "discrete_3d", "rhythmic_2d", "rhythmic_3d"]
PI2_VARIANTS = ["pibb-cma", "pi2-cma", "pibb", "pi2"]
KS = (5, 10, 20, 100)
GRIDS = ("full", "small")
_CACHE: dict[str, tuple] = {}


def _task(name):
    if name not in _CACHE:
        task = load_task(ROOT / "config" / f"{name}.yaml")
        _CACHE[name] = (task, exact_optimum(task).cost)
    return _CACHE[name]


def pycma_default_k(n_params: int) -> int:
    """pycma's default population size 4 + ⌊3 ln P⌋, plus the mean's evaluation."""
    return 4 + int(3 * math.log(n_params)) + 1


def configurations(grid: str, tasks) -> list[dict]:
    """The staged grid: (variant, K, R, λ_init, c); K = 0 for pycma stands for its default population,
    c the CMA variants' covariance learning rate (1: the paper's update)."""
    lam = DEFAULT_LAMBDA_INIT

    def cfg(v, k, r=0, lam=lam, c=1.0):
        return {"variant": v, "K": k, "R": r, "lambda_init": lam, "c": c}

    if grid == "small":
        return [cfg("cma-es", 0), cfg("pibb-cma", 10), cfg("pibb-cma", 10, 5), cfg("pibb-cma", 10, 5, c=0.3)]
    # in order of what the answer needs most (a run cut short still has the first ones complete)
    out = [cfg("cma-es", 0), cfg("pibb-cma", 10, 5, c=0.3), cfg("pibb-cma", 10), cfg("pibb-cma", 10, 5)]
    out += [cfg("pibb-cma", 10, 0, c=0.3), cfg("pibb-cma", 20, 10, c=0.3), cfg("pibb-cma", 100), cfg("cma-es", 10)]
    out += [cfg("pi2-cma", 10, 5, c=0.3), cfg("pibb", 10, 5), cfg("pi2", 10, 5), cfg("pibb-cma", 5, 0, c=0.3)]
    out += [cfg("pibb-cma", 20, 0, c=0.3), cfg("cma-es", 20)]
    out += [cfg("pibb-cma", 10, 5, lam=x, c=0.3) for x in (lam * 0.3, lam * 3.0)]
    return out


def _run(job):
    cfg, task_name, seed, budget, curve_points = job
    task, opt = _task(task_name)
    k = cfg["K"] or pycma_default_k(task.n_params)
    updates = max(1, budget // k)
    kw = {"n_rollouts": k, "lambda_init": cfg["lambda_init"]}
    if cfg["R"]:
        kw["reuse"] = cfg["R"]
    if cfg["c"] != 1.0:
        kw["covariance_learning_rate"] = cfg["c"]
    t0 = time.perf_counter()
    res = run_experiment(task, cfg["variant"], seed=seed, updates=updates, with_optimum=False, **kw)
    costs = np.asarray(res.costs) / opt
    w1 = first_within(res.costs, opt, 0.01)
    # the curve on a common rollout grid: the cost known after r rollouts (step function)
    grid = np.linspace(1, budget, curve_points)
    idx = np.clip(((grid - 1) // k).astype(int), 0, len(costs) - 1)
    return {
        **cfg,
        "K_used": k,
        "task": task_name,
        "seed": seed,
        "updates": updates,
        "within_1pct_at": w1,
        "rollouts_to_1pct": rollouts_at(w1, k),
        "final_over_optimum": float(costs[-1]),
        "curve": costs[idx].tolist(),
        "time": time.perf_counter() - t0,
    }


def cfg_of(variant: str, k: int, r: int, c: float) -> dict:
    return {"variant": variant, "K": k, "R": r, "lambda_init": DEFAULT_LAMBDA_INIT, "c": c}


def _key(c: dict) -> tuple:
    return (c["variant"], c["K"], c["R"], c["lambda_init"], c["c"])


def _label(c: dict) -> str:
    k = "pycma default" if c["K"] == 0 else f"K={c['K']}"
    r = f", R={c['R']}" if c["variant"] != "cma-es" else ""
    lam = "" if c["lambda_init"] == DEFAULT_LAMBDA_INIT else f", λ={c['lambda_init']:g}"
    rate = "" if c["c"] == 1.0 else f", c={c['c']:g}"
    return f"{c['variant']} {k}{r}{lam}{rate}"


def summarise(rows: list[dict], tasks) -> dict:
    """Per configuration and task: median and worst rollouts to 1 % (None when a seed misses), median final/J*."""
    cells: dict[tuple, dict] = {}
    for row in rows:
        cells.setdefault(_key(row), {}).setdefault(row["task"], []).append(row)
    out = {}
    for key, per_task in cells.items():
        entry = {}
        for t, rs in per_task.items():
            hits = [r["rollouts_to_1pct"] for r in rs]
            got = sorted(h for h in hits if h is not None)
            entry[t] = {
                "median": statistics.median_low(got) if len(got) * 2 > len(hits) else None,
                "worst": max(got) if len(got) == len(hits) else None,
                "reached": f"{len(got)}/{len(hits)}",
                "final": statistics.median(r["final_over_optimum"] for r in rs),
                "K_used": rs[0]["K_used"],
            }
        out[key] = entry
    return out


def _fmt(n):
    return "-" if n is None else f"{n:,}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--budget", type=int, default=8000, help="rollouts per run")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--tasks", nargs="+", default=TASKS, choices=TASKS)
    ap.add_argument("--grid", default="full", choices=GRIDS)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="rollouts", help="name of the result files under bench/results/")
    ap.add_argument("--from-rows", type=Path, default=None, help="summarise this .rows.jsonl instead of running")
    args = ap.parse_args()
    print(machine_line(), flush=True)
    configs = configurations(args.grid, args.tasks)
    RESULTS.mkdir(parents=True, exist_ok=True)
    if args.from_rows:
        lines_in = args.from_rows.read_text().splitlines()
        meta, rows = json.loads(lines_in[0]), [json.loads(x) for x in lines_in[1:]]
        done = {_key(c) for c in configs if sum(_key(r) == _key(c) for r in rows) == len(args.tasks) * len(args.seeds)}
        configs = [c for c in configs if _key(c) in done]
        rows = [r for r in rows if _key(r) in done]
        wall, n_jobs, load_before = meta["wall"] or (time.time() - meta["started"]), len(rows), meta["load"]
    else:
        jobs = [(c, t, s, args.budget, 120) for c in configs for t in args.tasks for s in args.seeds]
        n_jobs = len(jobs)
        load_before = os.getloadavg()
        t0 = time.perf_counter()
        rows = []
        partial = RESULTS / f"{args.out}.rows.jsonl"
        with open(partial, "w") as f, mp.Pool(args.workers) as pool:
            f.write(json.dumps({"started": time.time(), "load": load_before, "wall": None}) + "\n")
            for i, row in enumerate(pool.imap(_run, jobs, chunksize=1)):
                rows.append(row)
                f.write(json.dumps(row) + "\n")
                f.flush()
                if (i + 1) % 20 == 0:
                    print(f"{i + 1}/{len(jobs)} runs, {time.perf_counter() - t0:.0f} s", flush=True)
        wall = time.perf_counter() - t0
    head = (
        f"{machine_line()}; OPENBLAS_NUM_THREADS=1, {args.workers} worker processes under nice; load average "
        f"before {[round(x, 2) for x in load_before]}, after {[round(x, 2) for x in os.getloadavg()]}; "
        f"budget {args.budget} rollouts per run, seeds {args.seeds}; {n_jobs} runs, wall time {wall:.0f} s."
    )
    summary = summarise(rows, args.tasks)
    key_of = {_key(c): c for c in configs}
    base = summary[_key(configs[0])]
    lines = [
        "# Rollouts to 1 % of J*: the PI² variants with small K and reuse against pycma",
        "",
        head,
        "",
        "Cells: rollouts executed until the noiseless cost is within 1 % of J* (u·K + 1), median over seeds "
        "/ worst seed ('-': a seed (or, for the median, most seeds) never got there within the budget), "
        "and the median final c/J* after the budget. R: rollouts of earlier updates reused in each update "
        "(K new ones are executed per update whatever R).",
        "",
        "| configuration | " + " | ".join(args.tasks) + " | tasks at ≤ pycma (median, all seeds) |",
        "|---|" + "---|" * len(args.tasks) + "---:|",
    ]

    def score(key):  # fewer is better: tasks missed, then the sum of median ratios to pycma, then final costs
        e = summary[key]
        miss = sum(1 for t in args.tasks if e[t]["worst"] is None)
        ratio = sum((e[t]["median"] or 10 * args.budget) / (base[t]["median"] or args.budget) for t in args.tasks)
        return (miss, ratio, sum(e[t]["final"] for t in args.tasks))

    ordered = sorted(summary, key=score)
    for key in ordered:
        e = summary[key]
        cells = []
        wins = 0
        for t in args.tasks:
            x = e[t]
            cells.append(f"{_fmt(x['median'])} / {_fmt(x['worst'])}, {x['final']:.4f}")
            b = base[t]["median"]
            wins += x["worst"] is not None and b is not None and x["median"] <= b
        lines.append(f"| {_label(key_of[key])} | " + " | ".join(cells) + f" | {wins} |")
    best = {}
    for key in ordered:
        best.setdefault(key[0], key)
    lines += [
        "",
        "Best configuration of each learner (fewest tasks missed, then the sum of median ratios to pycma, "
        "then of the final costs):",
        "",
    ]
    for key in best.values():
        e = summary[key]
        ratios = ", ".join(
            f"{t} {e[t]['median'] / base[t]['median']:.2f}×" if e[t]["median"] and base[t]["median"] else f"{t} -"
            for t in args.tasks
        )
        lines.append(f"- {_label(key_of[key])}: median rollouts / pycma default's: {ratios}")
    (RESULTS / f"{args.out}.md").write_text("\n".join(lines) + "\n")
    (RESULTS / f"{args.out}.json").write_text(
        json.dumps({"header": head, "budget": args.budget, "runs": rows}, separators=(",", ":"))
    )
    from pi2_learner.presets import PRESETS

    pr = PRESETS["robot"]
    extra = [
        configs[0],
        cfg_of("pibb-cma", 100, 0, 1.0),
        cfg_of("pibb-cma", pr["n_rollouts"], pr.get("reuse", 0), pr.get("covariance_learning_rate", 1.0)),
    ]
    chosen = [key_of[k] for k in best.values()] + [c for c in extra if _key(c) in key_of]
    chosen = list({_key(c): c for c in chosen}.values())
    _figure(rows, chosen, args, RESULTS / f"{args.out}.png", head)
    print("\n".join(lines))


def _figure(rows, chosen, args, path, head) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(args.tasks), figsize=(4.2 * len(args.tasks), 3.8), squeeze=False)
    x = np.linspace(1, args.budget, 120)
    for ax, t in zip(axes[0], args.tasks):
        for c in chosen:
            curves = [r["curve"] for r in rows if r["task"] == t and _key(r) == _key(c)]
            if curves:
                ax.plot(x, np.median(np.asarray(curves), axis=0) - 1.0, label=_label(c), lw=1.2)
        ax.axhline(0.01, color="grey", lw=0.6, ls="--")
        ax.set_yscale("log")
        ax.set_ylim(1e-5, 10.0)
        ax.set_title(t)
        ax.set_xlabel("rollouts executed")
    axes[0][0].set_ylabel("noiseless cost / J* − 1 (median of seeds; dashed: 1 %)")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle(head.split(";")[0], fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
