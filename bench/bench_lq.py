#!/usr/bin/env python3
"""Few rollouts, side by side: plain pycma (``cma-es``), pycma's surrogate-assisted lq-CMA-ES
(``lq-cma-es``), ``--preset robot`` (PI^BB-CMA with its ``trajectory_model`` step) and the former
preset (the same without it, and with ``quadratic_model``), with and without noise on the measured costs.

    nice -n 10 .venv/bin/python bench/bench_lq.py                                  # everything
    nice -n 10 .venv/bin/python bench/bench_lq.py --tasks discrete_2d --seeds 1 2 --noise 0
    nice -n 10 .venv/bin/python bench/bench_lq.py --contenders quadratic --merge   # rerun one contender

For every contender, paper task, seed and noise level, in process: each iteration's K rows are
evaluated by the task (noise-free), then every row's per-step costs are multiplied by one factor
(1 + s·ξ_k), ξ_k ~ N(0, 1) drawn from the seed (relative noise s on the total cost J_k, as a
robot's measured cost), and told to the learner.  Measured against the noise-free optimum J*: the
rollouts executed until the noise-free cost of the mean (row 0) is first within 1 % of J* (u·K + 1,
as ``convergence.rollouts_at``; '-' if not within ``--cap`` rollouts), median and worst over the
seeds, and the noise-free cost of the mean c/J* after ``--budget`` rollouts (median).  A run stops
once it has both.  ``--merge``: the runs of bench/results/<out>.json not rerun now are kept.
Writes bench/results/<out>.{md,json} and <out>.png (noise-free cost of the mean
against rollouts, median over seeds, per task and noise level).  It measures; it asserts nothing.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # small matrices: BLAS threads only cost; set before numpy
os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import multiprocessing as mp  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from bench_common import FORMER_PRESET, TASKS, task_and_optimum  # noqa: E402

from pi2_learner.learning_run import LearningRun  # noqa: E402
from pi2_learner.machine import machine_line  # noqa: E402
from pi2_learner.presets import PRESETS  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"


def contenders() -> dict[str, tuple[str, dict]]:
    """name → (variant, options); λ_init is the task's (100)."""
    return {
        "cma-es (pycma default λ)": ("cma-es", {}),
        "lq-cma-es K=3": ("lq-cma-es", {"n_rollouts": 3}),
        "former preset (PI^BB-CMA K=20, c=0.3, h=30)": ("pibb-cma", dict(FORMER_PRESET)),
        "former preset + quadratic_model": ("pibb-cma", {**FORMER_PRESET, "quadratic_model": True}),
        "preset robot (former + trajectory_model)": ("pibb-cma", dict(PRESETS["robot"])),
        # a probe, not a contender for the preset: the eliteness h = 30 against noise
        "probe: former preset with h=3": ("pibb-cma", {**FORMER_PRESET, "h": 3.0}),
    }


def _k(variant: str, options: dict, n_params: int) -> int:
    if variant == "cma-es" and "n_rollouts" not in options:
        return 4 + int(3 * np.log(n_params)) + 1  # pycma's default population + the mean
    return options["n_rollouts"]


def _run(job) -> dict:
    name, variant, options, task_name, seed, noise, budget, cap = job
    task, opt = task_and_optimum(task_name)
    k = _k(variant, options, task.n_params)
    options = {**options, "n_rollouts": k, "lambda_init": 100.0, "seed": seed}
    run = LearningRun(task, variant, updates=cap // k + 1, options=options)
    noise_rng = np.random.default_rng([seed, int(round(noise * 1e6)), 28])
    curve, hit, t0 = [], None, time.perf_counter()
    while True:
        samples = run.next_samples()
        _, costs = task.evaluate(samples)
        true0 = float(costs[0].sum())
        curve.append(true0 / opt)
        u = len(curve) - 1
        if hit is None and true0 <= 1.01 * opt:
            hit = u * k + 1
        if (hit is not None and u * k + 1 >= budget) or (u + 1) * k + 1 > cap or run.done:
            break
        factors = 1.0 + noise * noise_rng.standard_normal(len(costs)) if noise else np.ones(len(costs))
        run.tell(costs * factors[:, None])
    at_budget = curve[min(len(curve) - 1, max(0, (budget - 1) // k))]
    return {
        "name": name,
        "variant": variant,
        "options": options,
        "K": k,
        "task": task_name,
        "seed": seed,
        "noise": noise,
        "rollouts_to_1pct": hit,
        "final_over_optimum": at_budget,
        "curve": curve,
        "time": time.perf_counter() - t0,
        "cap": cap,
        "budget": budget,
    }


def summarise(rows: list[dict]) -> dict:
    cells: dict[tuple, list[dict]] = {}
    for r in rows:
        cells.setdefault((r["name"], r["task"], r["noise"]), []).append(r)
    out = {}
    for key, rs in cells.items():
        hits = [r["rollouts_to_1pct"] for r in rs]
        got = sorted(h for h in hits if h is not None)
        out[key] = {
            # a seed not within the cap counts as beyond every other (the median of all seeds)
            "median": statistics.median_low([np.inf if h is None else h for h in hits]),
            "worst": max(got) if len(got) == len(hits) else None,
            "reached": f"{len(got)}/{len(hits)}",
            "final": statistics.median(r["final_over_optimum"] for r in rs),
            "closest": statistics.median(min(r["curve"]) for r in rs),
            "closest_worst": max(min(r["curve"]) for r in rs),
        }
    return out


def _names(rows) -> list[str]:
    """The contenders of ``rows`` in the order of :func:`contenders`."""
    order = list(contenders())
    return sorted(dict.fromkeys(r["name"] for r in rows), key=lambda n: order.index(n) if n in order else len(order))


def _table(names, tasks, entry, text) -> list[str]:
    """A Markdown table: a row per contender, a column per task; ``text(entry(name, task))``, empty where
    the entry is None."""
    rows = ["| contender | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    for n in names:
        cells = ["" if (e := entry(n, t)) is None else text(e) for t in tasks]
        rows.append(f"| {n} | " + " | ".join(cells) + " |")
    return rows


def _fmt(n) -> str:
    return "-" if n is None or n == np.inf else f"{n:,}"


def report(rows, args, head) -> list[str]:
    s = summarise(rows)
    names = _names(rows)
    lines = [
        "# Rollouts to 1 % of J*, side by side, with and without noise on the costs",
        "",
        head,
        "",
        f"Cells: rollouts executed until the noise-free cost of the mean is within 1 % of J* (u·K + 1), median "
        "over seeds / worst seed (seeds within 1 % / seeds; '-': the worst seed, or for the median most "
        "seeds, not within the section's cap of rollouts), "
        f"and the median noise-free c/J* of the mean after {args.budget:,} rollouts. Noise: every rollout's "
        "measured cost multiplied by (1 + s·ξ), ξ ~ N(0, 1); the learners see only the measured costs.",
        "",
    ]
    for noise in args.noise:
        caps = sorted({r.get("cap", args.cap) for r in rows if r["noise"] == noise})
        lines += [
            f"## noise s = {noise:g}",
            "",
            f"Rollouts at most {' / '.join(f'{c:,}' for c in caps)} per run.",
            "",
        ]
        lines += _table(
            names,
            args.tasks,
            lambda n, t, noise=noise: s.get((n, t, noise)),
            lambda e: f"{_fmt(e['median'])} / {_fmt(e['worst'])} ({e['reached']}), {e['final']:.4f}",
        )
        lines += [
            "",
            "The closest the noise-free cost of the mean came to J* within the run (c/J*, median / worst seed; a run "
            "stops once it is within 1 % and past the budget):",
            "",
        ]
        lines += _table(
            names,
            args.tasks,
            lambda n, t, noise=noise: s.get((n, t, noise)),
            lambda e: f"{e['closest']:.4f} / {e['closest_worst']:.4f}",
        )
        lines.append("")
    return lines


def figure(rows, args, path, head) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = _names(rows)
    fig, axes = plt.subplots(
        len(args.noise), len(args.tasks), figsize=(4.0 * len(args.tasks), 3.2 * len(args.noise)), squeeze=False
    )
    cap = max(r.get("cap", args.cap) for r in rows)
    x = np.arange(1, cap + 1, max(1, cap // 300))
    for i, noise in enumerate(args.noise):
        for j, t in enumerate(args.tasks):
            ax = axes[i][j]
            for n in names:
                rs = [r for r in rows if r["name"] == n and r["task"] == t and r["noise"] == noise]
                if not rs:
                    continue
                k = rs[0]["K"]
                ys = []
                for r in rs:  # the cost known after x rollouts (held after the run stopped)
                    c = np.asarray(r["curve"])
                    ys.append(c[np.clip((x - 1) // k, 0, len(c) - 1)])
                ax.plot(x, np.median(np.asarray(ys), axis=0) - 1.0, label=n, lw=1.1)
            ax.axhline(0.01, color="grey", lw=0.6, ls="--")
            ax.set_yscale("log")
            ax.set_ylim(1e-5, 30.0)
            ax.set_xscale("log")
            ax.set_title(f"{t}, noise {noise:g}", fontsize=9)
            if i == len(args.noise) - 1:
                ax.set_xlabel("rollouts executed")
            if j == 0:
                ax.set_ylabel("noise-free c/J* − 1 (median)")
    axes[0][-1].legend(fontsize=6)
    fig.suptitle(head.split(";")[0], fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=TASKS, choices=TASKS)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.01, 0.05])
    ap.add_argument("--contenders", nargs="+", default=None, help="names (default: all)")
    ap.add_argument("--budget", type=int, default=1000, help="rollouts after which the final cost is read")
    ap.add_argument("--cap", type=int, default=6000, help="rollouts at most per run")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--merge", action="store_true", help="keep the runs of <out>.json that are not rerun")
    ap.add_argument("--out", default="lq_cma_es")
    ap.add_argument("--report-only", action="store_true", help="rewrite <out>.md and .png from <out>.json")
    args = ap.parse_args()
    if args.report_only:
        saved = json.loads((RESULTS / f"{args.out}.json").read_text())
        for key in ("tasks", "noise", "seeds", "budget", "cap"):
            setattr(args, key, saved["args"][key])
        lines = report(saved["runs"], args, saved["header"])
        (RESULTS / f"{args.out}.md").write_text("\n".join(lines) + "\n")
        figure(saved["runs"], args, RESULTS / f"{args.out}.png", saved["header"])
        print("\n".join(lines))
        return
    print(machine_line(), flush=True)
    chosen = contenders()
    if args.contenders:
        chosen = {n: c for n, c in chosen.items() if any(x in n for x in args.contenders)}
    jobs = [
        (n, v, o, t, s, z, args.budget, args.cap)
        for z in args.noise
        for t in args.tasks
        for n, (v, o) in chosen.items()
        for s in args.seeds
    ]
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    rows = []
    RESULTS.mkdir(parents=True, exist_ok=True)
    with mp.Pool(args.workers) as pool:
        for row in pool.imap(_run, jobs, chunksize=1):
            rows.append(row)
            print(
                f"{row['name']} {row['task']} seed {row['seed']} noise {row['noise']:g}: "
                f"{_fmt(row['rollouts_to_1pct'])} rollouts, {row['final_over_optimum']:.4f} at budget, "
                f"{row['time']:.1f} s",
                flush=True,
            )
    head = (
        f"{machine_line()}; OPENBLAS_NUM_THREADS=1, {args.workers} worker process(es) under nice; load average before "
        f"{[round(x, 2) for x in load_before]}, after {[round(x, 2) for x in os.getloadavg()]}; seeds {args.seeds}; "
        f"rollouts at most {args.cap:,} per run; {len(rows)} runs, wall time {time.perf_counter() - t0:.0f} s."
    )
    path = RESULTS / f"{args.out}.json"
    if args.merge and path.exists():
        old = json.loads(path.read_text())
        rerun = {(r["name"], r["task"], r["seed"], r["noise"]) for r in rows}
        kept = [r for r in old["runs"] if (r["name"], r["task"], r["seed"], r["noise"]) not in rerun]
        rows = kept + rows
        head = f"{old['header']} Merged: {head}"
        for key in ("tasks", "noise", "seeds"):
            setattr(args, key, list(dict.fromkeys(old["args"][key] + getattr(args, key))))
    lines = report(rows, args, head)
    (RESULTS / f"{args.out}.md").write_text("\n".join(lines) + "\n")
    path.write_text(json.dumps({"header": head, "args": vars(args), "runs": rows}, separators=(",", ":")))
    figure(rows, args, RESULTS / f"{args.out}.png", head)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
