#!/usr/bin/env python3
"""Run the paper's experiment in this process: tasks × variants × seeds × updates.

    python scripts/run_experiment.py --task config/discrete_3d.yaml --variant pibb-cma
    python scripts/run_experiment.py --task all --variant all --seeds 1 2 3 --out runs/all.json

Writes JSON ({"runs": [...]}, fields in docs/howto/analyse_a_run.md, "Result files") and prints a progress line per
100 updates and a summary table: initial and final cost, J*, via-point distance or amplitude
limits, and the convergence update by the paper's two criteria and within 5 % / 1 % of J*.
"""

from __future__ import annotations

import os
import signal


def _stopped_while_importing(signum, _frame):  # a Ctrl-C while this script imports: one line
    os.write(2, f"interrupted before the experiment started (signal {signum})\n".encode())
    os._exit(128 + signum)


if __name__ == "__main__":
    signal.signal(signal.SIGINT, _stopped_while_importing)
    signal.signal(signal.SIGTERM, _stopped_while_importing)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: small matrices, threads only cost

import argparse
import sys
import time
from dataclasses import asdict
from pathlib import Path

from dmp_executor.paper_tasks import PAPER_TASKS
from dmp_executor.paper_tasks import task_file as paper_task_file
from dmp_executor.pose_goals import pose_log_lines
from dmp_executor.task import TaskError, load_task
from pi2_learner.experiment import learner_for_task, run_experiment, write_results
from pi2_learner.options import resolve_options
from pi2_learner.paths import PathError, check_output_path, make_missing_directory
from pi2_learner.presets import PRESETS, presets_help
from pi2_learner.summary import summary_table
from pi2_learner.variants import DEFAULT_LAMBDA_INIT, DEFAULT_VARIANT, VARIANTS, unknown_variant

ROOT = Path(__file__).resolve().parent.parent


def _task_files(names: list[str]) -> list[Path]:
    """Task files of paper task names, paths, or 'all' (TaskError listing the names for anything else)."""
    return [paper_task_file(t, ROOT / "config") for n in names for t in (PAPER_TASKS if n == "all" else [n])]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--task",
        nargs="+",
        default=["config/discrete_3d.yaml"],
        help=f"task files, paper task names ({', '.join(PAPER_TASKS)}), or 'all'",
    )
    ap.add_argument(
        "--variant", nargs="+", default=[DEFAULT_VARIANT], help=f"one or more of {', '.join(VARIANTS)}, or 'all'"
    )
    ap.add_argument("--seeds", nargs="+", type=int, default=[1])
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument(
        "--rollouts",
        type=int,
        default=None,
        help="K (one of them noiseless; default: the task file's n_rollouts, else 100)",
    )
    ap.add_argument(
        "--preset",
        default=None,
        choices=tuple(PRESETS),
        help=f"a named set of learner options ({presets_help()}: pi2_learner/presets.py); --rollouts overrides K",
    )
    ap.add_argument(
        "--lambda-init",
        type=float,
        default=None,
        help=f"initial exploration λ_init (default: the task file's lambda_init, else "
        f"{DEFAULT_LAMBDA_INIT:g}); the file's other learner settings apply to the variants "
        f"that take them",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="the result JSON, in an existing directory (default: runs/experiment_<time>_<pid>.json)",
    )
    ap.add_argument("--overwrite", action="store_true", help="replace --out if it exists (default: refuse)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    args = ap.parse_args(argv)
    variants = list(VARIANTS) if args.variant == ["all"] else args.variant
    for v in variants:
        if v not in VARIANTS:
            ap.error(unknown_variant(v, "--variant", extra=("all",)))
    out = args.out or ROOT / "runs" / f"experiment_{time.strftime('%Y%m%d_%H%M%S')}_{os.getpid()}.json"
    try:  # everything checked before anything is computed
        new_dir = check_output_path(out, "--out", exists_ok=args.overwrite, one_new_directory=True)
        jobs = []
        for path in _task_files(args.task):
            task = load_task(path)
            for line in pose_log_lines(task.params):  # a pose solved by inverse kinematics: the joints used
                print(line)
            for v in variants:
                given = {"n_rollouts": args.rollouts, "lambda_init": args.lambda_init}
                options = resolve_options(
                    v,
                    task_file=path,
                    preset=args.preset,
                    command_line={k: x for k, x in given.items() if x is not None},
                )
                learner_for_task(task, v, seed=0, **options)  # the options, checked
                jobs += [(task, v, seed, options) for seed in args.seeds]
        results = [
            run_experiment(task, v, seed=seed, updates=args.updates, progress=None if args.quiet else print, **options)
            for task, v, seed, options in jobs
        ]
    except PathError as exc:
        hint = " (--overwrite replaces it)" if "exists already" in str(exc) else ""
        print(f"error: {exc}{hint}", file=sys.stderr)
        return 2
    except (TaskError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    make_missing_directory(new_dir, "--out")
    try:
        write_results(results, out, overwrite=args.overwrite)
    except FileExistsError:  # made by someone else while this ran: never overwritten unasked
        print(f"error: --out: {str(out)!r} was created while this ran; not overwritten (--overwrite)", file=sys.stderr)
        return 1
    print("\n" + summary_table([asdict(r) for r in results]))
    print(f"\nwrote {out}")
    return 0


_SIGNAL = [signal.SIGINT]


def _interrupted(signum, _frame):
    _SIGNAL[0] = signum
    raise KeyboardInterrupt


if __name__ == "__main__":
    signal.signal(signal.SIGINT, _interrupted)
    signal.signal(signal.SIGTERM, _interrupted)
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM while it runs: one line, no traceback, no result file
        print(f"interrupted (signal {_SIGNAL[0]}): no result written", file=sys.stderr)
        sys.exit(128 + _SIGNAL[0])
