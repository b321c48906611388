#!/usr/bin/env python3
"""Run the paper's experiment in this process: tasks × variants × seeds × updates.

    python scripts/run_experiment.py --task config/discrete_3d.yaml --variant pibb-cma
    python scripts/run_experiment.py --task all --variant all --seeds 1 2 3 --out runs/all.json

Writes JSON ({"runs": [...]}, fields in README "Result files") and prints a progress line per
100 updates and a summary table: initial and final cost, J*, via-point distance or amplitude
limits, and the convergence update by the paper's two criteria and within 5 % / 1 % of J*.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: small matrices, threads only cost

import argparse
import sys
from dataclasses import asdict
from pathlib import Path

from dmp_executor.task import TaskError, load_task
from pi2_learner.experiment import run_experiment, write_results
from pi2_learner.summary import summary_table
from pi2_learner.variants import VARIANTS, task_file_options

ROOT = Path(__file__).resolve().parent.parent
PAPER_TASKS = ["discrete_2d", "discrete_3d", "rhythmic_2d", "rhythmic_3d"]


def _task_files(names: list[str]) -> list[Path]:
    out = []
    for n in names:
        if n == "all":
            out += [ROOT / "config" / f"{t}.yaml" for t in PAPER_TASKS]
        elif n in PAPER_TASKS:
            out.append(ROOT / "config" / f"{n}.yaml")
        else:
            out.append(Path(n))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", nargs="+", default=["config/discrete_3d.yaml"],
                    help="task files, paper task names, or 'all'")
    ap.add_argument("--variant", nargs="+", default=["pibb-cma"],
                    help=f"one or more of {', '.join(VARIANTS)}, or 'all'")
    ap.add_argument("--seeds", nargs="+", type=int, default=[1])
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument("--rollouts", type=int, default=100, help="K (one of them noiseless)")
    ap.add_argument("--lambda-init", type=float, default=None,
                    help="initial exploration λ_init (default: the task file's lambda_init, else 100); the "
                         "file's other learner parameters (eigenvalue_floor, h, decay) apply too")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "experiment.json")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    args = ap.parse_args(argv)
    variants = list(VARIANTS) if args.variant == ["all"] else args.variant
    for v in variants:
        if v not in VARIANTS:
            ap.error(f"--variant must be one of {', '.join(VARIANTS)} or 'all'; got {v!r}")
    results = []
    try:
        for path in _task_files(args.task):
            task = load_task(path)
            for v in variants:
                params = {**task_file_options(path, v), "n_rollouts": args.rollouts}
                if args.lambda_init:
                    params["lambda_init"] = args.lambda_init
                for seed in args.seeds:
                    r = run_experiment(task, v, seed=seed, updates=args.updates,
                                       progress=None if args.quiet else print, **params)
                    results.append(r)
    except (TaskError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    write_results(results, args.out)
    print("\n" + summary_table([asdict(r) for r in results]))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
