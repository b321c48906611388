#!/usr/bin/env python3
"""Reproduce the paper (André, Santos, Costa): 4 tasks × the PI² variants (and cma-es) through the pipeline.

    python scripts/reproduce_paper.py                                # 4 × 5 runs, 1000 updates, seed 1
    python scripts/reproduce_paper.py --lambda-sweep                 # and the claims across λ_init (in process)
    python scripts/reproduce_paper.py --skip-existing                # reuse complete recordings, redo the report
    python scripts/reproduce_paper.py --out docs/reproduction        # overwrite the committed report
    python scripts/reproduce_paper.py --tasks discrete_2d --variants pibb pibb-cma --updates 100 --out /tmp/r

The report goes to runs/reproduction/report/ unless --out says otherwise: the committed
docs/reproduction/ is overwritten only when asked for with `--out docs/reproduction`.

Every run is one ``scripts/run_pipeline.py`` process (recorder, coordinator, executor and learner as
separate ROS 2 processes, localhost-only discovery, a domain id of the job's own: --domain-base + the
job's slot), recorded to ``RUNS_DIR/<task>_<variant>.mcap`` with ``--publish-trajectories none``.  Then
every recording is read with ``pi2_analysis``; the in-process runner is run again for the runs
of --verify and compared bit for bit; with --lambda-sweep the in-process runner also runs every λ_init
of --sweep-lambdas × tasks × variants × --sweep-seeds in --sweep-workers processes; and --out gets
``report.md`` (how it was made, the figures, the table, the paper's claims beside the measurements,
the claims across λ_init, the differences from the paper), ``fig1_costs_2d.png``, ``fig2_costs_3d.png``,
``exploration.png``, ``trajectory_<task>_pibb-cma.png``, ``summary.csv`` and, with --lambda-sweep,
``lambda_sweep.json`` (every sweep run's numbers), ``lambda_sweep.png`` and ``lambda_sweep.md``.
The steps are the modules of ``pi2_reproduction``.

Exit status: 0 every run complete and every verified run identical; 1 otherwise (the report is still
written, with what failed); 2 bad usage; 130 interrupted.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: small matrices, threads only cost

import argparse
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("PI2_ROOT", str(ROOT))  # the checkout, for pi2_reproduction when not installed editable

from dmp_executor.task import load_task
from pi2_analysis import to_csv
from pi2_reproduction import compare, figures, measure, report, runner
from pi2_reproduction import sweep as sw
from pi2_reproduction.common import (
    ALL_VARIANTS,
    PAPER_TASKS,
    REPORT_VARIANTS,
    code,
    git_state,
    loadavg,
    now,
    rel,
    task_file,
)  # noqa: E402

# runs/ of the checkout, or $PI2_RUNS_DIR (as run_pipeline.py's recordings; tests: a temp dir)
DEFAULT_RUNS = Path(os.environ.get("PI2_RUNS_DIR") or ROOT / "runs") / "reproduction"
DEFAULT_OUT = DEFAULT_RUNS / "report"


def _environment_domain() -> int | None:
    """ROS_DOMAIN_ID of the environment (scripts/env.sh sets one of its own) when it is a valid id."""
    try:
        domain = int(os.environ.get("ROS_DOMAIN_ID", ""))
    except ValueError:
        return None
    return domain if 0 <= domain <= 232 else None


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="exit status: 0 all complete and identical, 1 a run failed or differs, 2 bad usage, 130 interrupted",
    )
    for add in (_run_options, _output_options, _execution_options, _sweep_options):
        add(ap)
    return ap


def _run_options(ap: argparse.ArgumentParser) -> None:
    """What is run: updates, seed, tasks and variants."""
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS), help=f"paper tasks ({', '.join(PAPER_TASKS)})")
    ap.add_argument(
        "--variants",
        nargs="+",
        default=list(REPORT_VARIANTS),
        help=f"of {', '.join(ALL_VARIANTS)} (default: the paper's four and the CMA-ES baseline)",
    )


def _output_options(ap: argparse.ArgumentParser) -> None:
    """Where the report and the recordings go."""
    ap.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        help=f"the report's directory (default {rel(DEFAULT_OUT)}/, not committed; the committed report "
        "is overwritten only with an explicit --out docs/reproduction)",
    )
    ap.add_argument(
        "--runs-dir",
        type=Path,
        default=DEFAULT_RUNS,
        help=f"where the recordings (.mcap), logs and run timings go (default {rel(DEFAULT_RUNS)}/, not committed)",
    )


def _execution_options(ap: argparse.ArgumentParser) -> None:
    """How the runs are run: at once, in which domains, reused, verified, retried, for how long."""
    ap.add_argument(
        "--jobs",
        type=int,
        default=1,
        help=f"runs at once (each uses 4 processes; the machine has {os.cpu_count()} cores)",
    )
    ap.add_argument(
        "--domain-base",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID of job slot 0; slot i uses base + i (default: $ROS_DOMAIN_ID, which scripts/env.sh "
        "sets, lowered so that every slot's id is at most 232; else 100)",
    )
    ap.add_argument(
        "--skip-existing",
        action="store_true",
        help="reuse a recording that is complete (same task, variant, updates and seed), and the "
        "λ_init sweep's runs saved in --out/lambda_sweep.json (same updates and floor scaling)",
    )
    ap.add_argument(
        "--verify",
        default="all",
        metavar="all|none|fast|TASK:VARIANT,...",
        help="runs to re-run in process and compare bit for bit (fast: all but pi2; default all)",
    )
    ap.add_argument(
        "--retries",
        type=int,
        default=4,
        help="run again when a run ends but its recording is incomplete (default 4; every attempt "
        "is kept and reported)",
    )
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per run before it is stopped")


def _sweep_options(ap: argparse.ArgumentParser) -> None:
    """The λ_init sweep (its own group of the help)."""
    g = ap.add_argument_group("the claims across λ_init (in process, numpy only; --tasks and --variants apply)")
    g.add_argument(
        "--lambda-sweep",
        action="store_true",
        help="also run the λ_init sweep and add it to the report (4 tasks x 5 variants x 5 λ_init x 3 "
        "seeds = 300 runs of 1000 updates: ~1900 CPU-s, measured per run; ~16 min on 2 idle cores, "
        "~1 h on 2 cores shared at load 7; vanilla pi2 three quarters of it)",
    )
    g.add_argument(
        "--sweep-lambdas",
        type=float,
        nargs="+",
        default=list(sw.LAMBDAS),
        metavar="L",
        help=f"λ_init values (default {' '.join(f'{x:g}' for x in sw.LAMBDAS)})",
    )
    g.add_argument(
        "--sweep-seeds",
        type=int,
        nargs="+",
        default=list(sw.SEEDS),
        metavar="S",
        help=f"seeds (default {' '.join(map(str, sw.SEEDS))})",
    )
    g.add_argument("--sweep-updates", type=int, default=None, help="updates per sweep run (default: --updates)")
    g.add_argument("--sweep-workers", type=int, default=2, help="worker processes (default 2)")
    g.add_argument(
        "--sweep-pi2-seeds",
        default="all" if sw.DEFAULT_SLOW_SEEDS is None else str(sw.DEFAULT_SLOW_SEEDS),
        metavar="N|all",
        help="vanilla pi2 (per-step exploration, ~10x slower than the others) runs only the first N of "
        "--sweep-seeds (default all; 1 halves the sweep's time on a busy machine); its other seeds "
        "are left out, never shortened",
    )
    g.add_argument(
        "--sweep-floor",
        choices=sw.FLOOR_SCALINGS,
        default="proportional",
        help="the CMA variants' absolute eigenvalue floor against λ_init: proportional (default; keeps "
        "its ratio to λ_init) or fixed (the task file's value at its own λ_init)",
    )


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The options, checked: a bad value exits 2 before anything runs or any file is made."""
    ap = parser()
    args = ap.parse_args(argv)
    for t in args.tasks:
        if t not in PAPER_TASKS and not Path(t).is_file():
            ap.error(f"--tasks: {t!r} is neither a paper task ({', '.join(PAPER_TASKS)}) nor a task file")
    for v in args.variants:
        if v not in ALL_VARIANTS:
            ap.error(f"--variants: {v!r} is not one of {', '.join(ALL_VARIANTS)}")
    if args.updates < 1 or args.jobs < 1:
        ap.error("--updates and --jobs must be >= 1")
    if args.domain_base is None:
        args.domain_base = max(0, min(_environment_domain() or 100, 233 - args.jobs))
    if not (0 <= args.domain_base and args.domain_base + args.jobs - 1 <= 232):
        ap.error("--domain-base .. --domain-base + jobs − 1 must lie in 0..232")
    args.sweep_updates = args.updates if args.sweep_updates is None else args.sweep_updates
    if args.sweep_pi2_seeds != "all":
        try:
            args.sweep_pi2_seeds = int(args.sweep_pi2_seeds)
        except ValueError:
            ap.error(f"--sweep-pi2-seeds: {args.sweep_pi2_seeds!r} is neither a number of seeds nor 'all'")
    try:
        sweep_config(args).check()
    except ValueError as exc:
        ap.error(f"--sweep-*: {exc}")
    args.runs_dir = args.runs_dir.resolve()
    args.out = args.out.resolve()
    return args


def sweep_config(args: argparse.Namespace) -> sw.SweepConfig:
    return sw.SweepConfig(
        tasks=tuple(args.tasks),
        variants=tuple(args.variants),
        lambdas=tuple(float(x) for x in args.sweep_lambdas),
        seeds=tuple(args.sweep_seeds),
        updates=args.sweep_updates,
        floor_scaling=args.sweep_floor,
        workers=args.sweep_workers,
        slow_seeds=None if args.sweep_pi2_seeds == "all" else args.sweep_pi2_seeds,
    )


def record_history(args, jobs, timing: dict[str, Any]) -> list[dict]:
    """Append this invocation to RUNS_DIR/reproduce_paper.history.json; the invocations that made the
    recordings now in use (when some are reused), to say how long they took."""
    hist_path = args.runs_dir / "reproduce_paper.history.json"
    try:
        history = json.loads(hist_path.read_text())
    except (OSError, ValueError):
        history = []
    executed = sum(j.status in ("done", "failed") for j in jobs)
    history.append(
        {
            "started_at": timing["started_at"],
            "ended_at": timing["ended_at"],
            "total": timing["total"],
            "executed": executed,
            "reused": sum(j.status == "reused" for j in jobs),
            "updates": args.updates,
            "seed": args.seed,
            "command": timing["command"],
            "git": timing["git_start"],
            "git_after_runs": timing["git_after_runs"],
            **{k: timing[k] for k in ("runs", "load", "verify", "report")},
        }
    )
    hist_path.write_text(json.dumps(history, indent=1))
    if not any(j.status == "reused" for j in jobs):
        return []
    starts = {j.info.get("started_at") for j in jobs if j.info.get("started_at")}
    return [h for h in history if h.get("executed") and any(h["started_at"] <= s <= h["ended_at"] for s in starts)]


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    args.runs_dir.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    timing: dict[str, Any] = {
        "started_at": now(),
        "load_start": loadavg(),
        "git_start": git_state(),
        "command": shlex.join(["python", rel(Path(__file__))] + (sys.argv[1:] if argv is None else list(argv))),
    }
    print(
        f"reproduce_paper: {len(args.tasks)} task(s) × {len(args.variants)} variant(s), {args.updates} updates, "
        f"seed {args.seed}, {args.jobs} job(s); recordings in {args.runs_dir}; report in {args.out}; load average "
        f"{timing['load_start']}",
        flush=True,
    )

    # 1. the runs
    jobs = runner.make_jobs(args.tasks, args.variants, args.runs_dir)
    todo = runner.reuse_existing(jobs, args.updates, args.seed) if args.skip_existing else list(jobs)
    t0 = time.perf_counter()
    if not runner.run_jobs(todo, args):
        print("reproduce_paper: interrupted; no report written", file=sys.stderr)
        return 130
    timing["runs"] = time.perf_counter() - t0
    timing["git_after_runs"] = git_state()

    # 2. read
    problems = runner.run_problems(jobs)
    t0 = time.perf_counter()
    runs, read_time = measure.load_runs(jobs, problems)
    timing["load"] = time.perf_counter() - t0

    # 3. pipeline = in-process
    t0 = time.perf_counter()
    task_of = {j.key: j.task for j in jobs}
    verify = compare.verify(runs, task_of, args.verify, args.updates, args.seed, problems)
    timing["verify"] = time.perf_counter() - t0

    # 4.-5. rows, table, figures
    t0 = time.perf_counter()
    opt_cons = {k[0]: measure.optimum_constraints(load_task(task_file(task_of[k]))) for k in runs}
    rows = measure.run_rows(jobs, runs, read_time, verify, opt_cons, problems)
    to_csv(list(rows.values()), args.out / "summary.csv", columns=measure.CSV_COLUMNS)
    figs = figures.make_figures({k: runs[k] for k in rows}, args.out, args.seed, problems)

    # 6. the claims across λ_init
    sweep, sweep_fig = None, None
    if args.lambda_sweep:
        t1 = time.perf_counter()
        try:
            sweep, sweep_fig, _ = report.sweep_step(sweep_config(args), args.out, reuse=args.skip_existing)
        except KeyboardInterrupt:
            print(
                f"reproduce_paper: interrupted in the λ_init sweep; the runs so far are in "
                f"{args.out / sw.SWEEP_JSON} (--skip-existing continues from them); no report written",
                file=sys.stderr,
            )
            return 130
        figures.check_sizes([sweep_fig], problems)
        timing["sweep"] = time.perf_counter() - t1

    # 7. the report
    timing["report"] = time.perf_counter() - t0 - (timing.get("sweep") or 0.0)
    timing["ended_at"], timing["load_end"], timing["git_end"] = now(), loadavg(), git_state()
    executed = sum(j.status in ("done", "failed") for j in jobs)
    if executed and timing["git_after_runs"] != timing["git_start"]:
        problems.append(
            f"the code changed while the runs were made: {code(timing['git_start'])} at the start, "
            f"{code(timing['git_after_runs'])} after the last run — the runs may not all use the same "
            "code"
        )
    timing["total"] = time.perf_counter() - t_start
    making = record_history(args, jobs, timing)
    path = report.write_report(args.out, args, jobs, rows, figs, verify, timing, problems, making, sweep, sweep_fig)
    n_figs = len(figures.figure_paths(figs)) + (sweep_fig is not None)
    print(
        f"\nwrote {path}, summary.csv and {n_figs} figure(s) to {args.out}; total {timing['total']:.0f} s", flush=True
    )
    for p in problems:
        print(f"problem: {p}", file=sys.stderr)
    ok = (
        all(j.status in ("done", "reused") for j in jobs)
        and all(r.complete for r in runs.values())
        and all(v["identical"] for v in verify.values())
        and len(runs) == len(jobs)
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
