"""Step 6 (``--lambda-sweep``): the paper's claims across λ_init, its only open parameter.

The paper gives no value for λ_init (Σ_init = λ_init·I).  This step runs the in-process experiment
(``pi2_learner.experiment.run_experiment``, numpy only, in ``workers`` processes) for every λ_init ×
task × variant × seed, saves every run's numbers to ``lambda_sweep.json`` (the report can be re-made
from it without running again) and evaluates every check of ``claims.CLAIMS`` on each λ_init's rows.

The CMA variants' absolute eigenvalue floor and λ_init (``floor_scaling``):

* ``proportional`` (default): the floor keeps its ratio to λ_init.  Where the task file sets
  ``eigenvalue_floor`` (the rhythmic tasks) it is scaled by λ_init / the file's λ_init; where it does
  not (the discrete tasks) the learner's own default applies, which is itself a fraction of λ_init
  (``pi2_learner.learner.resolve_floor``).  Every task is then the same problem at every λ_init up to
  the scale of the initial exploration, which is what "λ_init is the only open parameter" asks.
* ``fixed``: the absolute floor the task file gives at its own λ_init (or the learner's default at
  that λ_init) at every λ_init: the floor as a property of the task's cost, not of λ_init.

The relative bound ``eigenvalue_floor_relative`` (eigenvalues ≥ r · the largest) is scale-free: the
task file's value, or the learner's default, at every λ_init.  The floors actually used are read back
from the learner code (``resolve_floor``, ``resolve_relative_floor``) and saved with every run.

Time: vanilla PI² (per-step exploration) takes by far the longest per run (SLOW_VARIANT).  On a
busy machine it can run the first seeds only (``SweepConfig.slow_seeds``, ``--sweep-pi2-seeds 1``): its
other seeds are then left out, never shortened, and the checks that compare with it are made on the
seeds it ran.  The runs go slowest first; the progress line gives an upper estimate of the time left.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import signal
import statistics
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dmp_executor.optimum import exact_optimum
from dmp_executor.task import load_task
from pi2_analysis import VARIANT_STYLES, variant_label
from pi2_learner.convergence import convergence, first_within
from pi2_learner.experiment import run_experiment
from pi2_learner.learner import resolve_floor, resolve_relative_floor
from pi2_learner.machine import blas
from pi2_learner.options import resolve_options
from pi2_learner.variants import LEARNER_OPTIONS, options_of

from .claims import CHECKS, Case, evaluate, plain, verdict
from .common import (
    ALL_VARIANTS,
    CMA_VARIANTS,
    NAMES,
    cpu_model,
    git_state,
    now,
    order_key,
    ordered_tasks,
    task_file,
    task_name,
)
from .measure import optimum_constraints, rebound, rises, success

__all__ = [
    "LAMBDAS",
    "SEEDS",
    "FLOOR_SCALINGS",
    "SweepConfig",
    "SweepJob",
    "learner_options",
    "sweep_jobs",
    "run_one",
    "run_sweep",
    "load_sweep",
    "rows_at",
    "claims_by_lambda",
    "table",
    "plot",
    "SWEEP_JSON",
    "SWEEP_FIGURE",
]

LAMBDAS = (1.0, 10.0, 100.0, 1000.0, 10000.0)
SEEDS = (1, 2, 3)
FLOOR_SCALINGS = ("proportional", "fixed")
SWEEP_JSON = "lambda_sweep.json"
SWEEP_FIGURE = "lambda_sweep.png"
SCHEMA = "pi2-lambda-sweep/1"
#: the slow variant, and how many of the sweep's seeds it runs by default (None: all).  Vanilla PI²
#: explores per time step: its K rollouts are K × N different θ, and evaluating them is most of its time
#: (each variant's time per run: bench/results/quality.md).  Its other seeds are then left out, not
#: shortened: every run that is made is the full algorithm.
SLOW_VARIANT = "pi2"
DEFAULT_SLOW_SEEDS: int | None = None
#: rough relative cost of one run per variant (above); only the order of the jobs depends on it (slowest
#: first, so that the workers finish together)
_RELATIVE_COST = {"pi2": 30.0, "pi2-cma": 8.0, "cma-es": 5.0, "pibb": 1.0, "pibb-cma": 1.0}


@dataclass(frozen=True)
class SweepConfig:
    tasks: tuple[str, ...]
    variants: tuple[str, ...]
    lambdas: tuple[float, ...] = LAMBDAS
    seeds: tuple[int, ...] = SEEDS
    updates: int = 1000
    floor_scaling: str = "proportional"
    workers: int = 2
    #: vanilla pi2 runs only the first this many of ``seeds`` (None: all); see SLOW_VARIANT
    slow_seeds: int | None = DEFAULT_SLOW_SEEDS

    def seeds_of(self, variant: str) -> tuple[int, ...]:
        """The seeds ``variant`` runs."""
        if variant == SLOW_VARIANT and self.slow_seeds is not None:
            return self.seeds[: self.slow_seeds]
        return self.seeds

    def check(self) -> None:
        """A clear error for a value that cannot be run."""
        if self.floor_scaling not in FLOOR_SCALINGS:
            raise ValueError(f"floor_scaling must be one of {', '.join(FLOOR_SCALINGS)}, got {self.floor_scaling!r}")
        if any(not (np.isfinite(x) and x > 0) for x in self.lambdas):
            raise ValueError(f"lambda values must be finite and > 0, got {list(self.lambdas)}")
        if self.slow_seeds is not None and self.slow_seeds < 1:
            raise ValueError(f"the seeds of {SLOW_VARIANT} must be >= 1 (or all), got {self.slow_seeds}")
        if self.updates < 1 or self.workers < 1:
            raise ValueError(f"updates and workers must be >= 1, got {self.updates} and {self.workers}")
        if not (self.tasks and self.variants and self.lambdas and self.seeds):
            raise ValueError("the sweep needs at least one task, variant, λ_init and seed")


@dataclass(frozen=True)
class SweepJob:
    task: str  # a paper task name or a task file
    variant: str
    lambda_init: float
    seed: int
    updates: int
    n_rollouts: int
    options: dict[str, Any] = field(default_factory=dict)  # learner options besides λ_init and K
    optimum: float = float("nan")  # J* of the task
    optimum_constraints: dict[str, float] = field(default_factory=dict)

    @property
    def key(self) -> tuple[str, str, float, int]:
        return task_name(self.task), self.variant, float(self.lambda_init), int(self.seed)


def learner_options(task: str, variant: str, lambda_init: float, floor_scaling: str) -> tuple[dict, int]:
    """The learner options of ``variant`` on ``task`` at ``lambda_init`` (the task file's, with its
    absolute eigenvalue floor scaled as ``floor_scaling`` says), and K."""

    opts = resolve_options(variant, task_file=task_file(task))  # the task file's, for this variant
    file_lambda = float(opts.pop("lambda_init"))
    k = int(opts.pop("n_rollouts", LEARNER_OPTIONS["n_rollouts"].default))
    if "eigenvalue_floor" in options_of(variant):
        floor = opts.pop("eigenvalue_floor", None)
        if floor_scaling == "proportional":
            if floor is not None:
                opts["eigenvalue_floor"] = float(floor) * lambda_init / file_lambda
        else:
            opts["eigenvalue_floor"] = resolve_floor(floor, file_lambda)
    return opts, k


def sweep_jobs(cfg: SweepConfig) -> list[SweepJob]:
    """Every run of the sweep, with each task's J* and θ*'s constraint values (computed once per task)."""

    jobs = []
    for t in cfg.tasks:
        task = load_task(task_file(t))
        j_star, cons = float(exact_optimum(task).cost), optimum_constraints(task)
        for v in cfg.variants:
            for lam in cfg.lambdas:
                opts, k = learner_options(t, v, float(lam), cfg.floor_scaling)
                for s in cfg.seeds_of(v):
                    jobs.append(SweepJob(t, v, float(lam), int(s), cfg.updates, k, opts, j_star, cons))
    return jobs


def run_one(job: SweepJob) -> dict[str, Any]:
    """One in-process run → its row (every number the table, the figure and the claims need)."""

    cpu0 = time.process_time()
    res = run_experiment(
        load_task(task_file(job.task)),
        job.variant,
        seed=job.seed,
        updates=job.updates,
        n_rollouts=job.n_rollouts,
        lambda_init=job.lambda_init,
        with_optimum=False,
        **job.options,
    )
    costs = np.asarray(res.costs, dtype=float)
    conv = convergence(costs)
    row: dict[str, Any] = {
        "task": task_name(job.task),
        "variant": job.variant,
        "lambda_init": job.lambda_init,
        "seed": job.seed,
        "updates": job.updates,
        "n_rollouts": job.n_rollouts,
        "options": dict(job.options),
        "initial_cost": float(costs[0]),
        "final_cost": float(costs[-1]),
        "optimum": job.optimum,
        "final_over_optimum": float(costs[-1] / job.optimum),
        "best_over_optimum": float(costs.min() / job.optimum),
        "converged_at": conv.update,
        "decrease_95_at": conv.decrease_95,
        "settled_1pct_at": conv.settled_1pct,
        "within_5pct_at": first_within(costs, job.optimum, 0.05),
        "within_1pct_at": first_within(costs, job.optimum, 0.01),
        "rises": rises(costs),
        "rebound": rebound(costs),
        "final_exploration": float(res.exploration[-1]),
        **res.constraints,
        "optimum_constraints": dict(job.optimum_constraints),
        "wall_time": float(res.wall_time),
        "cpu_time": time.process_time() - cpu0,
    }
    if job.variant in CMA_VARIANTS:
        row["eigenvalue_floor"] = resolve_floor(job.options.get("eigenvalue_floor"), job.lambda_init)
        row["eigenvalue_floor_relative"] = resolve_relative_floor(job.options.get("eigenvalue_floor_relative"))
    row["success"] = success(row, job.optimum_constraints)
    return row


def _run_key(r: dict[str, Any]) -> tuple:
    return r["task"], r["variant"], float(r["lambda_init"]), int(r["seed"])


def machine() -> dict[str, Any]:
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "numpy": np.__version__,
        "blas": blas(),
        "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
    }


def _same_config(saved: dict, cfg: SweepConfig) -> bool:
    """The saved runs are runs of ``cfg`` (which of them are wanted is decided run by run)."""
    c = saved.get("config") or {}
    return c.get("updates") == cfg.updates and c.get("floor_scaling") == cfg.floor_scaling


def load_sweep(path: Path) -> dict[str, Any]:
    """A saved sweep (``lambda_sweep.json``); ValueError when it is not one."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    if data.get("schema") != SCHEMA or not isinstance(data.get("runs"), list):
        raise ValueError(f"{path}: not a λ_init sweep file (schema {SCHEMA})")
    return data


def _save(path: Path, cfg: SweepConfig, runs: list[dict], meta: dict[str, Any]) -> None:
    data = {
        "schema": SCHEMA,
        "config": {**asdict(cfg), "tasks": [task_name(t) for t in cfg.tasks]},
        **meta,
        "runs": sorted(runs, key=_run_key),
    }
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1), encoding="utf-8")
    tmp.replace(path)


def run_sweep(cfg: SweepConfig, out: Path, *, reuse: bool = False) -> dict[str, Any]:
    """Run the sweep (``cfg.workers`` processes) and save it to ``out/lambda_sweep.json``; with
    ``reuse``, the runs already saved there with the same updates and floor scaling are kept."""
    cfg.check()
    out.mkdir(parents=True, exist_ok=True)
    path = out / SWEEP_JSON
    jobs = sweep_jobs(cfg)
    done: dict[tuple, dict] = {}
    if reuse and path.exists():
        try:
            saved = load_sweep(path)
        except (OSError, ValueError):
            saved = {}
        if saved and _same_config(saved, cfg):
            wanted = {j.key for j in jobs}
            done = {_run_key(r): r for r in saved["runs"] if _run_key(r) in wanted}
    todo = sorted((j for j in jobs if j.key not in done), key=lambda j: -_RELATIVE_COST.get(j.variant, 1.0))
    meta = {"machine": machine(), "code": git_state(), "started_at": now(), "reused": len(done)}
    print(
        f"lambda sweep: {len(jobs)} runs ({len(done)} reused), λ_init {', '.join(f'{x:g}' for x in cfg.lambdas)}, "
        f"{len(cfg.tasks)} task(s) × {len(cfg.variants)} variant(s) × {len(cfg.seeds)} seed(s)"
        + (
            f" ({SLOW_VARIANT}: {len(cfg.seeds_of(SLOW_VARIANT))})"
            if SLOW_VARIANT in cfg.variants and cfg.seeds_of(SLOW_VARIANT) != cfg.seeds
            else ""
        )
        + f", {cfg.updates} updates, {cfg.workers} worker(s)",
        flush=True,
    )
    t0 = time.perf_counter()
    runs = list(done.values())
    if todo:
        ctx = mp.get_context("spawn")  # no fork of a process that may hold threads (the ROS runs' pool)
        main = threading.current_thread() is threading.main_thread()  # signal handlers only there
        old_term = signal.signal(signal.SIGTERM, _raise_interrupt) if main else None
        try:
            with ctx.Pool(processes=min(cfg.workers, len(todo)), initializer=_worker_init) as pool:
                _collect(pool.imap_unordered(run_one, todo, chunksize=1), len(todo), path, cfg, runs, meta, t0)
        finally:  # an interrupt: the pool's exit terminated its workers; the runs so far are saved
            if main:
                signal.signal(signal.SIGTERM, old_term)
            _save(path, cfg, runs, {**meta, "complete": False})
    meta.update(ended_at=now(), wall_time=time.perf_counter() - t0, complete=True)
    _save(path, cfg, runs, meta)
    return load_sweep(path)


def _worker_init() -> None:
    """A worker leaves Ctrl-C to the parent (which stops the pool): no traceback from every worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _raise_interrupt(signum, _frame) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _collect(results, total: int, path: Path, cfg: SweepConfig, runs: list, meta: dict, t0: float) -> None:
    """Gather the rows as they come, saving every 10 and saying how long is left."""
    for n, row in enumerate(results, 1):
        runs.append(row)
        el = time.perf_counter() - t0
        if n % 10 == 0 or n == total:
            _save(path, cfg, runs, {**meta, "complete": False})
            left = el / n * (total - n)  # the slow runs go first: an upper estimate
            print(
                f"lambda sweep: {n}/{total} runs in {el:.0f} s (≤ ~{left / 60:.1f} min left); "
                f"last {row['task']} {row['variant']} λ_init={row['lambda_init']:g} seed {row['seed']}: "
                f"{row['wall_time']:.1f} s",
                flush=True,
            )


# -- what the report shows ----------------------------------------------------------------------------


def rows_at(runs: Iterable[dict], lambda_init: float, seed: int) -> dict[tuple[str, str], dict]:
    """The rows of one λ_init and seed, keyed (task, variant) as the claims' checks take them."""
    return {
        (r["task"], r["variant"]): r
        for r in runs
        if float(r["lambda_init"]) == float(lambda_init) and int(r["seed"]) == int(seed)
    }


def _axes(data: dict) -> tuple[list[float], list[int], list[str], list[str]]:
    runs = data["runs"]
    lambdas = sorted({float(r["lambda_init"]) for r in runs})
    seeds = sorted({int(r["seed"]) for r in runs})
    tasks = ordered_tasks({r["task"] for r in runs})
    variants = [v for v in ALL_VARIANTS if any(r["variant"] == v for r in runs)]
    return lambdas, seeds, tasks, variants


def claims_by_lambda(data: dict) -> dict[float, dict[str, list[Case]]]:
    """λ_init → check key → its cases over every seed (labelled with the seed)."""
    lambdas, seeds, tasks, _ = _axes(data)
    out: dict[float, dict[str, list[Case]]] = {}
    for lam in lambdas:
        per: dict[str, list[Case]] = {}
        for s in seeds:
            for k, cases in evaluate(rows_at(data["runs"], lam, s), tasks).items():
                per.setdefault(k, []).extend(Case(f"seed {s} {c.label}", c.holds, c.evidence) for c in cases)
        out[lam] = per
    return out


def _median_update(vals: Sequence[int | None]) -> float:
    return statistics.median(order_key(v) for v in vals) if vals else float("nan")


def table(data: dict) -> list[str]:
    """One markdown table: per variant and λ_init, per task: median first update within 1 % of J* over
    the seeds (how many seeds never get there) / the worst final/J* over the seeds."""
    lambdas, seeds, tasks, variants = _axes(data)
    cell: dict[tuple, list[dict]] = {}
    for r in data["runs"]:
        cell.setdefault((r["variant"], float(r["lambda_init"]), r["task"]), []).append(r)
    out = ["| variant | λ_init | " + " | ".join(tasks) + " |", "|---|---:|" + "---:|" * len(tasks)]
    for v in variants:
        for lam in lambdas:
            parts = []
            for t in tasks:
                rs = cell.get((v, lam, t), [])
                if not rs:
                    parts.append("-")
                    continue
                w = [r["within_1pct_at"] for r in rs]
                med = _median_update(w)
                never = sum(x is None for x in w)
                u = "never" if med == float("inf") else f"{med:g}"
                parts.append(
                    f"{u}{f' ({never} never)' if never and med != float('inf') else ''} / "
                    f"{max(r['final_over_optimum'] for r in rs):.6f}"
                )
            out.append(f"| {NAMES.get(v, v)} | {lam:g} | " + " | ".join(parts) + " |")
    return out


def claims_table(data: dict) -> list[str]:
    """Every check's verdict per λ_init (cases over all seeds), and the λ_init at which it holds."""
    lambdas = sorted({float(r["lambda_init"]) for r in data["runs"]})
    by = claims_by_lambda(data)
    out = [
        "| check | " + " | ".join(f"λ_init {x:g}" for x in lambdas) + " | holds at λ_init |",
        "|---|" + "---|" * len(lambdas) + "---|",
    ]
    for c in CHECKS:
        if not any(c.key in by[x] for x in lambdas):
            continue
        vs = {x: plain(verdict(by[x].get(c.key, []))) for x in lambdas}
        holds = [f"{x:g}" for x in lambdas if vs[x] == "agrees"]
        out.append(f"| {c.name} | " + " | ".join(vs[x] for x in lambdas) + f" | {', '.join(holds) or 'none'} |")
    return out


def timings(data: dict) -> dict[str, dict[str, float]]:
    """Per variant: runs, median and largest wall time of one run, their sum, and the median and sum of
    their CPU time (s; the wall time grows with what else runs on the machine, the CPU time hardly)."""
    out = {}
    for v in {r["variant"] for r in data["runs"]}:
        rs = [r for r in data["runs"] if r["variant"] == v]
        w, c = [r["wall_time"] for r in rs], [r.get("cpu_time", math.nan) for r in rs]
        out[v] = {
            "runs": len(w),
            "median": statistics.median(w),
            "max": max(w),
            "sum": sum(w),
            "cpu_median": statistics.median(c),
            "cpu_sum": sum(c),
        }
    return out


def plot(data: dict, path: Path) -> Path:
    """Updates to 1 % of J* (top) and final/J* − 1 (bottom) against λ_init, per variant, one column per
    task: the median over the seeds, bars from the best to the worst seed; 'never' drawn at U as ×."""

    lambdas, seeds, tasks, variants = _axes(data)
    updates = max(int(r["updates"]) for r in data["runs"])
    fig = Figure(figsize=(3.6 * len(tasks), 6.4), layout="constrained")
    FigureCanvasAgg(fig)
    axs = fig.subplots(2, len(tasks), squeeze=False, sharex=True)
    n = len(variants)
    for j, t in enumerate(tasks):
        for i, v in enumerate(variants):
            st = {k: VARIANT_STYLES.get(v, {}).get(k) for k in ("color", "linestyle")} | {"label": variant_label(v)}
            shift = 10 ** (0.06 * (i - (n - 1) / 2))  # side by side, not on top of each other
            xs, w_med, w_lo, w_hi, never, f_med, f_lo, f_hi = [], [], [], [], [], [], [], []
            for lam in lambdas:
                rs = [
                    r for r in data["runs"] if r["task"] == t and r["variant"] == v and float(r["lambda_init"]) == lam
                ]
                if not rs:
                    continue
                w = sorted(order_key(r["within_1pct_at"]) for r in rs)
                f = sorted(max(r["final_over_optimum"] - 1.0, 1e-12) for r in rs)
                xs.append(lam * shift)
                med = statistics.median(w)
                w_med.append(min(med, updates))
                w_lo.append(min(w[0], updates))
                w_hi.append(min(w[-1], updates))
                never.append(med == float("inf"))
                f_med.append(statistics.median(f))
                f_lo.append(f[0])
                f_hi.append(f[-1])
            if not xs:
                continue
            x, wm, fm = np.array(xs), np.array(w_med), np.array(f_med)
            ax = axs[0][j]
            ax.errorbar(
                x,
                wm,
                yerr=[wm - np.array(w_lo), np.array(w_hi) - wm],
                color=st["color"],
                linestyle=st["linestyle"] or "-",
                marker="o",
                markersize=3.5,
                capsize=2,
                linewidth=1.2,
                label=st["label"] or v,
            )
            nv = np.array(never)
            if nv.any():
                ax.plot(x[nv], wm[nv], "x", color=st["color"], markersize=8, markeredgewidth=2)
            ax = axs[1][j]
            ax.errorbar(
                x,
                fm,
                yerr=[fm - np.array(f_lo), np.array(f_hi) - fm],
                color=st["color"],
                linestyle=st["linestyle"] or "-",
                marker="o",
                markersize=3.5,
                capsize=2,
                linewidth=1.2,
            )
        axs[0][j].set_title(t)
        axs[0][j].set_ylim(0, updates * 1.04)
        axs[1][j].set_yscale("log")
        axs[1][j].set_xlabel("λ_init (Σ_init = λ_init·I)")
        for ax in (axs[0][j], axs[1][j]):
            ax.set_xscale("log")
            ax.grid(True, which="major", alpha=0.3)
    axs[0][0].set_ylabel(f"first update within 1 % of J* (× : never in {updates})")
    axs[1][0].set_ylabel("final cost / J* − 1")
    axs[0][0].legend(fontsize=8)
    fig.suptitle(
        f"The paper's variants across λ_init: median of seeds {', '.join(map(str, seeds))} (bars: best to worst seed)"
    )
    path = Path(path)
    fig.savefig(path, dpi=90)
    return path
