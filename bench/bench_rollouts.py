#!/usr/bin/env python3
"""Rollouts bench: how many rollouts (what a robot pays) each learner needs, side by side.

    nice -n 10 .venv/bin/python bench/bench_rollouts.py                       # the grid below
    nice -n 10 .venv/bin/python bench/bench_rollouts.py --budget 2000 --seeds 1 --tasks discrete_2d --grid small

For the four tasks and seeds 1-5, in process, each configuration runs until a fixed budget of
rollouts (``--budget``; U = budget // K updates, then the final evaluation).  Stage 1 is the
factorial grid: pycma (``cma-es``) at its default population size 4 + ⌊3 ln P⌋ (K = that + 1: the
mean is evaluated once per generation, like the PI² variants' noiseless rollout) and at every K;
every PI² variant at every K ∈ {5, 10, 20, 100}, with R ∈ {0, K/2, K} rollouts of earlier updates
reused (``reuse``), λ_init ∈ {30, 100, 300} and, for the CMA variants, a covariance learning rate
c ∈ {1, 0.3} (``covariance_learning_rate``).  Stage 2 varies the eliteness h ∈ {3, 30} (and, for
the CMA variants, c = 0.1) around each variant's best configuration of stage 1.  Then the best PI²
configuration runs again, with ``--long-budget`` rollouts, on the tasks some seed missed.  Per
configuration and task: the rollouts to the first cost within 1 % of J* (u·K + 1,
``convergence.rollouts_at``), median and worst over the seeds ('-' when a seed never gets there),
and the median final c/J* after the budget.  Every finished run is appended to
bench/results/<out>.rows.jsonl as it ends; ``--from-rows`` makes the tables and the figure from
such a file (a run cut short still gives the configurations it finished), ``--resume`` continues it
(the runs it has are kept, the others run).  Writes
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
from bench_common import TASKS, task_and_optimum  # noqa: E402

from pi2_learner.convergence import first_within, rollouts_at  # noqa: E402
from pi2_learner.experiment import run_experiment  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402
from pi2_learner.presets import PRESETS  # noqa: E402
from pi2_learner.variants import DEFAULT_LAMBDA_INIT  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
PI2_VARIANTS = ["pibb-cma", "pi2-cma", "pibb", "pi2"]
KS = (5, 10, 20, 100)
CMA_VARIANTS = ("pibb-cma", "pi2-cma")
GRIDS = ("full", "small")


def pycma_default_k(n_params: int) -> int:
    """pycma's default population size 4 + ⌊3 ln P⌋, plus the mean's evaluation."""
    return 4 + int(3 * math.log(n_params)) + 1


def cfg_of(variant: str, k: int, r: int = 0, c: float = 1.0, lam: float = DEFAULT_LAMBDA_INIT, h: float = 10.0) -> dict:
    """One configuration: (variant, K, R, λ_init, c, h); K = 0 for pycma stands for its default
    population, c the CMA variants' covariance learning rate (1: the paper's update), h the eliteness."""
    return {"variant": variant, "K": k, "R": r, "lambda_init": lam, "c": c, "h": h}


def robot_preset() -> dict:
    """``--preset robot`` (pi2_learner.presets) as a configuration of this bench (PI^BB-CMA)."""
    pr = PRESETS["robot"]
    return cfg_of(
        "pibb-cma",
        pr["n_rollouts"],
        pr.get("reuse", 0),
        pr.get("covariance_learning_rate", 1.0),
        pr.get("lambda_init", DEFAULT_LAMBDA_INIT),
        pr.get("h", 10.0),
    )


def configurations(grid: str) -> list[dict]:
    """Stage 1, the factorial grid (in an order such that a run cut short has the default λ_init
    complete first): pycma at its default population and at every K; every PI² variant at every K,
    R ∈ {0, K/2, K}, λ_init ∈ {λ, λ/3.3, 3λ} (λ = the paper's 100) and, for the CMA variants,
    c ∈ {1, 0.3}."""
    lam = DEFAULT_LAMBDA_INIT
    if grid == "small":
        return [cfg_of("cma-es", 0), cfg_of("pibb-cma", 100), robot_preset()]
    out = [cfg_of("cma-es", 0)] + [cfg_of("cma-es", k) for k in KS]
    for x in (lam, lam * 0.3, lam * 3.0):
        for v in PI2_VARIANTS:
            for k in KS:
                for r in (0, k // 2, k):
                    for c in (1.0, 0.3) if v in CMA_VARIANTS else (1.0,):
                        out.append(cfg_of(v, k, r, c, x))
    return out


def around_best(summary: dict, configs: list[dict], tasks) -> list[dict]:
    """Stage 2: around each PI² variant's best configuration of stage 1, and around its best at the
    task's own λ_init (a preset cannot set λ_init: it is the exploration's scale in θ's units, the
    task's), the eliteness h ∈ {3, 30} (the paper's 10 elsewhere) and, for the CMA variants, c = 0.1."""
    base = summary[_key(configs[0])]
    out = []
    for v in PI2_VARIANTS:
        mine = [c for c in configs if c["variant"] == v and _key(c) in summary]
        own = [c for c in mine if c["lambda_init"] == DEFAULT_LAMBDA_INIT]
        for group in (mine, own):
            if not group:
                continue
            b = min(group, key=lambda c: _score(summary[_key(c)], base, tasks))
            out += [{**b, "h": h} for h in (3.0, 30.0)]
            if v in CMA_VARIANTS:
                out.append({**b, "c": 0.1})
    return [c for c in {_key(c): c for c in out}.values() if _key(c) not in {_key(x) for x in configs}]


def _run(job):
    cfg, task_name, seed, budget, curve_points = job
    task, opt = task_and_optimum(task_name)
    k = cfg["K"] or pycma_default_k(task.n_params)
    updates = max(1, budget // k)
    kw = {"n_rollouts": k, "lambda_init": cfg["lambda_init"]}
    if cfg.get("h", 10.0) != 10.0:
        kw["h"] = cfg["h"]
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


def _key(c: dict) -> tuple:
    return (c["variant"], c["K"], c["R"], c["lambda_init"], c["c"], c.get("h", 10.0))


def _label(c: dict) -> str:
    k = "pycma default" if c["K"] == 0 else f"K={c['K']}"
    r = f", R={c['R']}" if c["variant"] != "cma-es" else ""
    lam = "" if c["lambda_init"] == DEFAULT_LAMBDA_INIT else f", λ={c['lambda_init']:g}"
    rate = "" if c["c"] == 1.0 else f", c={c['c']:g}"
    elite = "" if c.get("h", 10.0) == 10.0 else f", h={c['h']:g}"
    return f"{c['variant']} {k}{r}{lam}{rate}{elite}"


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


def _score(entry: dict, base: dict, tasks) -> tuple:
    """Fewer is better: tasks some seed misses, then the sum of median ratios to pycma's default
    (a missed median counts 10× the budget), then the sum of the median final costs."""
    miss = sum(1 for t in tasks if entry[t]["worst"] is None)
    ratio = sum((entry[t]["median"] or 10 * 10**6) / (base[t]["median"] or 10**6) for t in tasks)
    return (miss, ratio, sum(entry[t]["final"] for t in tasks))


def _complete(rows: list[dict], n_cells: int) -> list[dict]:
    """The configurations (in the order first seen) that have all their task × seed runs."""
    count: dict[tuple, int] = {}
    first: dict[tuple, dict] = {}
    for r in rows:
        count[_key(r)] = count.get(_key(r), 0) + 1
        first.setdefault(
            _key(r), {k: r[k] for k in ("variant", "K", "R", "lambda_init", "c")} | {"h": r.get("h", 10.0)}
        )
    return [first[k] for k in first if count[k] == n_cells]


def _run_all(configs, args, f, pool, rows, t0) -> None:
    have = {(_key(r), r["task"], r["seed"]) for r in rows}  # --resume: what the rows file has
    jobs = [(c, t, s, args.budget, 120) for c in configs for t in args.tasks for s in args.seeds]
    jobs = [j for j in jobs if (_key(j[0]), j[1], j[2]) not in have]
    for row in pool.imap(_run, jobs, chunksize=1):
        rows.append(row)
        f.write(json.dumps(row) + "\n")
        f.flush()
        if len(rows) % 100 == 0:
            print(f"{len(rows)} runs, {time.perf_counter() - t0:.0f} s", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--budget", type=int, default=8000, help="rollouts per run")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--tasks", nargs="+", default=TASKS, choices=TASKS)
    ap.add_argument("--grid", default="full", choices=GRIDS)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="rollouts", help="name of the result files under bench/results/")
    ap.add_argument("--from-rows", type=Path, default=None, help="summarise this .rows.jsonl instead of running")
    ap.add_argument("--resume", action="store_true", help="keep the runs in <out>.rows.jsonl, run the rest")
    ap.add_argument(
        "--long-budget",
        type=int,
        default=32000,
        help="rollouts per run for the best PI² configuration on the tasks it misses within --budget (0: none)",
    )
    args = ap.parse_args()
    print(machine_line(), flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    n_cells = len(args.tasks) * len(args.seeds)
    if args.from_rows:
        lines_in = args.from_rows.read_text().splitlines()
        meta, rows = json.loads(lines_in[0]), [json.loads(x) for x in lines_in[1:]]
        configs = _complete(rows, n_cells)
        done = {_key(c) for c in configs}
        rows = [r for r in rows if _key(r) in done]
        wall, load_before = meta["wall"] or (time.time() - meta["started"]), meta["load"]
    else:
        configs = configurations(args.grid)
        load_before = os.getloadavg()
        t0 = time.perf_counter()
        rows: list[dict] = []
        path = RESULTS / f"{args.out}.rows.jsonl"
        meta = {"started": time.time(), "load": load_before, "wall": None}
        if args.resume and path.exists():
            lines_in = path.read_text().splitlines()
            meta, rows = json.loads(lines_in[0]), [json.loads(x) for x in lines_in[1:]]
            load_before = meta["load"]
            print(f"resuming {path}: {len(rows)} runs done", flush=True)
        with open(path, "a" if rows else "w") as f, mp.Pool(args.workers) as pool:
            if not rows:
                f.write(json.dumps(meta) + "\n")
            _run_all(configs, args, f, pool, rows, t0)
            if args.grid == "full":
                stage2 = around_best(summarise(rows, args.tasks), configs, args.tasks)
                print(f"stage 2: {len(stage2)} configurations around each variant's best", flush=True)
                _run_all(stage2, args, f, pool, rows, t0)
                configs += stage2
        wall = time.perf_counter() - t0 + (meta["wall"] or 0.0)
        lines_out = path.read_text().splitlines()  # the meta line gets the wall time of all the runs
        path.write_text("\n".join([json.dumps({**meta, "wall": wall}), *lines_out[1:]]) + "\n")
    report(rows, configs, args, load_before, wall)


def _factor_rows(ordered, key_of, summary, tasks, budget) -> list[str]:
    """The rows of \"What each factor changes\": each PI² variant's best configuration of the grid with one
    factor changed."""
    lines: list[str] = []
    stage1 = [k for k in ordered if k[5] == 10.0 and k[4] in (1.0, 0.3)]  # h = 10, c ∈ {1, 0.3}
    for v in PI2_VARIANTS:
        first = next((k for k in stage1 if k[0] == v), None)
        if first is None:
            continue
        b = key_of[first]
        for factor, values in (
            ("K", KS),
            ("R", sorted({0, b["K"] // 2, b["K"]})),
            ("lambda_init", (DEFAULT_LAMBDA_INIT * 0.3, DEFAULT_LAMBDA_INIT, DEFAULT_LAMBDA_INIT * 3.0)),
            ("c", (1.0, 0.3, 0.1) if v in CMA_VARIANTS else ()),
            ("h", (3.0, 10.0, 30.0)),
        ):
            for x in values:
                alt = {**b, factor: x}
                if factor == "K":
                    alt["R"] = b["R"] * x // b["K"]  # the same R/K
                key = _key(alt)
                if key not in summary:
                    continue
                e = summary[key]
                total = sum(e[t]["median"] or budget for t in tasks)
                missed = "+" if any(e[t]["median"] is None for t in tasks) else ""
                fin = sum(e[t]["final"] for t in tasks)
                mark = " (base)" if key == first else ""
                name = "R/K kept" if factor == "K" else factor
                lines.append(f"| {_label(b)} | {name} | {x:g}{mark} | {total:,}{missed} | {fin:.4f} |")
    return lines


def _beyond_budget(args, pi2_best, key_of, summary, base, tasks) -> tuple[list[str], list[dict]]:
    """The best PI² configuration run again with ``args.long_budget`` rollouts on the tasks where some seed
    misses 1 % of J*: its section of rollouts.md, and its runs."""
    lines: list[str] = []
    long_rows: list[dict] = []
    if args.long_budget and pi2_best is not None:
        missed = [t for t in tasks if summary[pi2_best][t]["worst"] is None]
        jobs = [(key_of[pi2_best], t, s, args.long_budget, 120) for t in missed for s in args.seeds]
        with mp.Pool(args.workers) as pool:
            long_rows = list(pool.imap(_run, jobs, chunksize=1))
        if long_rows:
            lines += [
                "",
                f"## Beyond the budget: {_label(key_of[pi2_best])} with {args.long_budget:,} rollouts",
                "",
                "The best PI² configuration on the tasks where some seed misses 1 % of J* within "
                f"{args.budget:,} rollouts, run again with {args.long_budget:,}:",
                "",
                "| task | rollouts to 1 % (median / worst) | seeds there | median final c/J* "
                "| pycma default (median) |",
                "|---|---:|---:|---:|---:|",
            ]
            long_summary = summarise(long_rows, missed)[_key(key_of[pi2_best])]
            for t in missed:
                e = long_summary[t]
                lines.append(
                    f"| {t} | {_fmt(e['median'])} / {_fmt(e['worst'])} | {e['reached']} | {e['final']:.4f} "
                    f"| {_fmt(base[t]['median'])} |"
                )
    return lines, long_rows


def _save(args, lines, head, rows, long_rows, configs, key_of, best) -> None:
    """rollouts.md, rollouts.json and rollouts.png in bench/results."""
    (RESULTS / f"{args.out}.md").write_text("\n".join(lines) + "\n")
    (RESULTS / f"{args.out}.json").write_text(
        json.dumps(
            {
                "header": head,
                "budget": args.budget,
                "runs": rows,
                "long_budget": args.long_budget,
                "long_runs": long_rows,
            },
            separators=(",", ":"),
        )
    )
    extra = [configs[0], cfg_of("pibb-cma", 100), robot_preset()]
    chosen = [key_of[k] for k in best.values()] + [c for c in extra if _key(c) in key_of]
    chosen = list({_key(c): c for c in chosen}.values())
    _figure(rows, chosen, args, RESULTS / f"{args.out}.png", head)


def report(rows: list[dict], configs: list[dict], args, load_before, wall: float) -> None:
    """rollouts.md (every configuration, ranked; the best of each learner; the best of each variant
    at each K; what R, λ_init, c and h change), rollouts.json (every run) and rollouts.png."""
    tasks = args.tasks
    head = (
        f"{machine_line()}; OPENBLAS_NUM_THREADS=1, {args.workers} worker processes under nice; load average "
        f"before {[round(x, 2) for x in load_before]}, after {[round(x, 2) for x in os.getloadavg()]}; "
        f"budget {args.budget} rollouts per run, seeds {args.seeds}; {len(configs)} configurations, "
        f"{len(rows)} runs, wall time {wall:.0f} s."
    )
    summary = summarise(rows, tasks)
    key_of = {_key(c): c for c in configs}
    base = summary[_key(configs[0])]
    ordered = sorted((k for k in key_of if k in summary), key=lambda k: _score(summary[k], base, tasks))

    def cells(key):
        e = summary[key]
        return [f"{_fmt(e[t]['median'])} / {_fmt(e[t]['worst'])}, {e[t]['final']:.4f}" for t in tasks]

    def wins(key):
        e = summary[key]
        return sum(
            e[t]["worst"] is not None and base[t]["median"] is not None and e[t]["median"] <= base[t]["median"]
            for t in tasks
        )

    def ratios(key):
        e = summary[key]
        return ", ".join(
            f"{t} {e[t]['median'] / base[t]['median']:.2f}×" if e[t]["median"] and base[t]["median"] else f"{t} -"
            for t in tasks
        )

    table_head = [
        "| configuration | " + " | ".join(tasks) + " | tasks at ≤ pycma (median, all seeds) |",
        "|---|" + "---|" * len(tasks) + "---:|",
    ]
    best: dict[str, tuple] = {}
    for key in ordered:
        best.setdefault(key[0], key)
    per_k: dict[tuple, tuple] = {}
    for key in ordered:
        per_k.setdefault((key[0], key[1]), key)
    lines = [
        "# Rollouts to 1 % of J*: the PI² variants with small K and reuse against pycma",
        "",
        head,
        "",
        "Cells: rollouts executed until the noiseless cost is within 1 % of J* (u·K + 1), median over seeds "
        "/ worst seed ('-': a seed (or, for the median, most seeds) never got there within the budget), "
        "and the median final c/J* after the budget. R: rollouts of earlier updates reused in each update "
        "(K new ones are executed per update whatever R); λ: λ_init (default 100); c: the CMA variants' "
        "covariance learning rate (default 1); h: the eliteness (default 10). Ranked by: tasks some seed "
        "misses, then the sum of the median ratios to pycma's default, then the final costs.",
        "",
        "## The best configuration of each learner",
        "",
        *table_head,
        *(f"| {_label(key_of[k])} | " + " | ".join(cells(k)) + f" | {wins(k)} |" for k in best.values()),
        "",
        *(f"- {_label(key_of[k])}: median rollouts / pycma default's: {ratios(k)}" for k in best.values()),
        "",
        "## The best of each variant at each K",
        "",
        *table_head,
        *(
            f"| {_label(key_of[per_k[(v, k)]])} | " + " | ".join(cells(per_k[(v, k)])) + f" | {wins(per_k[(v, k)])} |"
            for v in ["cma-es", *PI2_VARIANTS]
            for k in (0, *KS)
            if (v, k) in per_k
        ),
        "",
        "## What each factor changes",
        "",
        "For each PI² variant's best configuration of the factorial grid (the base), the same configuration with "
        "one factor changed (h and c = 0.1: stage 2): the sum "
        "over the tasks of the median rollouts to 1 % (a task not reached by most seeds counts the budget "
        "and is marked +) and the median final c/J* summed over the tasks.",
        "",
        "| variant (base) | factor | value | Σ median rollouts | Σ final c/J* |",
        "|---|---|---|---:|---:|",
    ]
    lines += _factor_rows(ordered, key_of, summary, tasks, args.budget)
    pi2_best = next((k for k in ordered if k[0] != "cma-es"), None)
    long_lines, long_rows = _beyond_budget(args, pi2_best, key_of, summary, base, tasks)
    lines += long_lines
    lines += ["", "## Every configuration, ranked", "", *table_head]
    lines += [f"| {_label(key_of[k])} | " + " | ".join(cells(k)) + f" | {wins(k)} |" for k in ordered]
    _save(args, lines, head, rows, long_rows, configs, key_of, best)
    print("\n".join(lines[: lines.index("## What each factor changes")]))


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
