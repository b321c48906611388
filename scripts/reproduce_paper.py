#!/usr/bin/env python3
"""Reproduce the paper (André, Santos, Costa): 4 tasks × the PI² variants (and cma-es) through the pipeline.

    python scripts/reproduce_paper.py                                # everything: 4 × 5 runs, 1000 updates, seed 1
    python scripts/reproduce_paper.py --skip-existing                # reuse complete recordings, redo the report
    python scripts/reproduce_paper.py --tasks discrete_2d --variants pibb pibb-cma --updates 100 --out /tmp/r

Every run is one ``scripts/run_pipeline.py`` process (recorder, coordinator, executor and learner as
separate ROS 2 processes, localhost-only discovery, a domain id of the job's own: --domain-base + the
job's slot), recorded to ``RUNS_DIR/<task>_<variant>.mcap`` with ``--publish-trajectories none``: the
executors do not publish every rollout's trajectory (the analysis reads only the learned, noiseless
one, which is always published).  The recorder has no option to leave out the ``rollouts`` topic (the
θ samples), so every recording is full; vanilla pi2 explores per time step, so its θ samples are
K × N × P doubles per iteration and its recordings are GBs — the report gives every file's size and
read time.  The run's stdout goes to ``<task>_<variant>.log`` and its timing to
``<task>_<variant>.run.json`` beside the recording.

Then every recording is read with ``pi2_learner.analysis``; the in-process runner
(``pi2_learner.experiment.run_experiment`` with the task file's learner parameters) is run again for
the runs of --verify and its costs, exploration and best-rollout costs compared bit for bit with the
recorded ones; and --out gets: ``report.md`` (how it was made, the figures, the table, the paper's
claims beside the measurements, the differences from the paper), ``fig1_costs_2d.png`` and
``fig2_costs_3d.png`` (the paper's Figures 1 and 2), ``exploration.png``,
``trajectories_pibb-cma.png`` (the learned movement of pibb-cma per task) and ``summary.csv``.

Exit status: 0 every run complete and every verified run identical; 1 otherwise (the report is still
written, with what failed); 2 bad usage; 130 interrupted.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: small matrices, threads only cost

import argparse
import datetime as dt
import json
import math
import platform
import queue
import shlex
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PAPER_TASKS = ("discrete_2d", "discrete_3d", "rhythmic_2d", "rhythmic_3d")
ALL_VARIANTS = ("pi2", "pi2-cma", "pibb", "pibb-cma", "cma-es")
PI2_FAMILY = ("pi2", "pi2-cma", "pibb", "pibb-cma")  # the paper's four; cma-es is our baseline
NAMES = {"pi2": "PI²", "pi2-cma": "PI²-CMA", "pibb": "PI^BB", "pibb-cma": "PI^BB-CMA", "cma-es": "CMA-ES"}
#: "learning successful": the learned movement's via-point distance, or its largest excursion beyond
#: the limits and its largest extremum error, at most this much more than the optimum θ*'s own
#: (task units; the movements span 0.4–1 unit): the cost's optimum itself does not meet them exactly
SUCCESS_TOL = 0.01
#: final costs closer than this (as a fraction of J*) are a tie
TIE = 1e-4
RISE = 0.01  # a "rise" of the noiseless cost: c_u > (1 + RISE)·c_{u−1}


def _now() -> str:
    return dt.datetime.now().astimezone().isoformat(timespec="seconds")


def _loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def _git_state() -> dict[str, Any]:
    """The code the runs used: HEAD and the modified files under src/, config/ (read-only git calls)."""
    def git(*a: str) -> str:
        try:
            return subprocess.run(["git", "--no-optional-locks", *a], cwd=ROOT, capture_output=True, text=True,
                                  timeout=20).stdout.rstrip("\n")
        except (OSError, subprocess.SubprocessError):
            return ""
    return {"head": git("rev-parse", "--short=10", "HEAD").strip() or "?",
            "modified": [ln[3:] for ln in git("status", "--porcelain", "--", "src", "config",
                                                "scripts/run_pipeline.py").splitlines() if ln.strip()]}


def _code(g: dict[str, Any] | None) -> str:
    if not g:
        return "?"
    return f"commit `{g['head']}`" + (f" with local changes to {', '.join(g['modified'])}" if g["modified"]
                                     else " (src/, config/ and scripts/run_pipeline.py unmodified)")


def _size(n: int | None) -> str:
    if n is None:
        return "-"
    for unit, f in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n} B"


def _rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(ROOT))
    except ValueError:
        return str(p)


def _task_file(task: str) -> Path:
    return ROOT / "config" / f"{task}.yaml" if task in PAPER_TASKS else Path(task)


def _task_name(task: str) -> str:
    return task if task in PAPER_TASKS else Path(task).stem


# --------------------------------------------------------------------------------------------------
# running


@dataclass
class Job:
    task: str  # a paper task name or a task file
    variant: str
    mcap: Path
    log: Path
    meta: Path
    status: str = "pending"  # pending | reused | done | failed | interrupted
    info: dict[str, Any] = field(default_factory=dict)  # the .run.json content

    @property
    def runs_dir(self) -> Path:
        return self.mcap.parent

    @property
    def key(self) -> tuple[str, str]:
        return _task_name(self.task), self.variant


class Runner:
    """Runs jobs in --jobs worker threads, each job one run_pipeline.py process with its slot's domain id."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.slots: queue.SimpleQueue[int] = queue.SimpleQueue()
        for i in range(args.jobs):
            self.slots.put(args.domain_base + i)
        self.procs: dict[int, subprocess.Popen] = {}
        self.lock = threading.Lock()
        self.stopping = False

    def command(self, job: Job, domain_id: int) -> list[str]:
        a = self.args
        return [sys.executable, str(ROOT / "scripts" / "run_pipeline.py"), "--task", job.task,
                "--variant", job.variant, "--updates", str(a.updates), "--seed", str(a.seed),
                "--record", str(job.mcap), "--publish-trajectories", "none", "--domain-id", str(domain_id),
                "--result", str(job.mcap.with_suffix(".result.json")), "--progress-every", "100"]

    def run(self, job: Job, n: int, total: int) -> Job:
        if self.stopping:
            job.status = "interrupted"
            return job
        domain_id = self.slots.get()
        try:
            attempts = []
            for attempt in range(1, self.args.retries + 2):
                info = self._attempt(job, domain_id, n, total)
                ok, why = (_check_recording(job.mcap) if info["exit_code"] == 0 else (False, "run failed"))
                info["recording_ok"], info["recording_problem"] = ok, why
                if ok or self.stopping or info["exit_code"] != 0 or attempt > self.args.retries:
                    break
                # keep the evidence beside the recording, and run again
                kept = job.mcap.with_name(f"{job.mcap.stem}.attempt{attempt}.mcap")
                job.mcap.replace(kept)
                job.log.replace(job.log.with_name(f"{job.log.stem}.attempt{attempt}.log"))
                info["kept_as"] = kept.name
                attempts.append(info)
                print(f"[{n}/{total}] {job.key[0]} {job.variant}: recording incomplete ({why}); kept as "
                      f"{kept.name}, running again", flush=True)
            info["earlier_attempts"] = attempts
            job.info = info
            code = info["exit_code"]
            job.status = ("done" if code == 0 and info["recording_ok"] else
                          "interrupted" if self.stopping or code > 128 else "failed")
            job.meta.write_text(json.dumps(info, indent=1), encoding="utf-8")
            return job
        finally:
            self.slots.put(domain_id)

    def _attempt(self, job: Job, domain_id: int, n: int, total: int) -> dict[str, Any]:
        cmd = self.command(job, domain_id)
        for p in (job.mcap, job.mcap.with_suffix(".result.json")):
            p.unlink(missing_ok=True)
        info = {"task": _task_name(job.task), "variant": job.variant, "updates": self.args.updates,
                "seed": self.args.seed, "domain_id": domain_id, "command": shlex.join(cmd),
                "started_at": _now(), "loadavg_start": _loadavg()}
        print(f"[{n}/{total}] {job.key[0]} {job.variant}: started (domain {domain_id})", flush=True)
        t0 = time.perf_counter()
        with open(job.log, "w", encoding="utf-8") as log:
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True)
            with self.lock:
                self.procs[proc.pid] = proc
            try:
                code = proc.wait(timeout=self.args.timeout)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGTERM)  # run_pipeline stops every node within 5 s
                try:
                    code = proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    code = proc.wait()
                info["timeout"] = self.args.timeout
            finally:
                with self.lock:
                    self.procs.pop(proc.pid, None)
        wall = time.perf_counter() - t0
        info.update(ended_at=_now(), loadavg_end=_loadavg(), exit_code=code, wall_time=wall,
                    learner_loop_time=_learner_time(job.log),
                    recording_bytes=job.mcap.stat().st_size if job.mcap.exists() else None)
        print(f"[{n}/{total}] {job.key[0]} {job.variant}: exit {code} in {wall:.1f} s, learner loop "
              f"{info['learner_loop_time'] or '?'} s, recording {_size(info['recording_bytes'])}", flush=True)
        return info

    def stop(self) -> None:
        self.stopping = True
        with self.lock:
            procs = list(self.procs.values())
        for p in procs:  # only the run_pipeline processes this script started; they stop their nodes
            try:
                p.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                pass


def _shrink_png(path: Path) -> None:
    """Re-save a plot as a 256-colour palette PNG (line plots look the same; a third of the size)."""
    try:
        from PIL import Image
    except ImportError:
        return
    with Image.open(path) as im:
        q = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    q.save(path, optimize=True)


def _learner_time(log: Path) -> float | None:
    """The learner's own loop time, from its 'run … done: U updates in X s' line."""
    import re

    try:
        text = log.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return None
    m = re.findall(r"done: \d+ updates in ([0-9.]+) s", text)
    return float(m[-1]) if m else None


def _check_recording(path: Path) -> tuple[bool, str]:
    """The recording holds the whole run: complete (final evaluation, end 'completed') and nothing
    missing or odd (``RecordedRun.notes``)."""
    from pi2_learner.analysis import RecordingError, load_run

    if not path.exists():
        return False, "no recording"
    try:
        r = load_run(path)
    except (RecordingError, OSError) as exc:
        return False, str(exc)
    if r.complete and not r.notes:
        return True, ""
    return False, "; ".join(r.notes) or "incomplete"


def _reusable(job: Job, args: argparse.Namespace) -> bool:
    """A complete recording of exactly this run (task, variant, updates, seed)."""
    from pi2_learner.analysis import RecordingError, load_run

    if not job.mcap.exists():
        return False
    try:
        r = load_run(job.mcap)
    except (RecordingError, OSError):
        return False
    return (r.complete and r.task.name == job.key[0] and r.variant == job.variant
            and r.updates_planned == args.updates and r.seed == args.seed)


# --------------------------------------------------------------------------------------------------
# analysis


def _in_process(task: str, variant: str, updates: int, seed: int):
    from dmp_executor.task import load_task
    from pi2_learner.experiment import run_experiment
    from pi2_learner.variants import task_file_options

    path = _task_file(task)
    params = task_file_options(path, variant)
    k = params.pop("n_rollouts", 100)
    return run_experiment(load_task(path), variant, seed=seed, updates=updates, n_rollouts=k,
                          with_optimum=False, **params)


def _compare(run, res) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, rec, mine in (("costs", run.costs, res.costs), ("exploration", run.exploration, res.exploration),
                            ("best_rollout_cost", run.best_rollout_cost[:-1], res.best_rollout_cost)):
        a, b = np.asarray(rec, dtype=float), np.asarray(mine, dtype=float)
        same_shape = a.shape == b.shape
        out[name] = {"identical": bool(same_shape and np.array_equal(a, b)),
                     "max_abs_diff": float(np.max(np.abs(a - b))) if same_shape and a.size else None,
                     "n": int(a.size), "n_in_process": int(b.size)}
    out["identical"] = all(v["identical"] for v in out.values() if isinstance(v, dict))
    out["in_process_time"] = res.wall_time
    return out


def _rises(costs: np.ndarray, start: int = 0) -> int:
    c = np.asarray(costs, dtype=float)[start:]
    return int(np.count_nonzero(c[1:] > (1.0 + RISE) * c[:-1]))


def _rebound(costs: np.ndarray) -> float:
    """Largest c_u / min_{v ≤ u} c_v − 1: how far the curve climbs back above its best so far."""
    c = np.asarray(costs, dtype=float)
    return float(np.max(c / np.minimum.accumulate(c)) - 1.0) if c.size else math.nan


def _success(row: dict[str, Any], opt: dict[str, float]) -> bool | None:
    """Via-point passed, or limits kept and extrema reached, as closely as θ* (within SUCCESS_TOL)."""
    if row.get("via_point_distance") is not None:
        return row["via_point_distance"] <= opt["via_point_distance"] + SUCCESS_TOL
    if row.get("limit_violation") is not None:
        return (row["limit_violation"] <= opt["limit_violation"] + SUCCESS_TOL
                and row["extremum_error"] <= opt["extremum_error"] + SUCCESS_TOL)
    return None


def _lower(a: float, b: float) -> bool | None:
    """a below b (final/J* values); None when they tie (closer than TIE)."""
    return None if abs(a - b) < TIE else a < b


def _constraint(row: dict[str, Any]) -> str:
    if row.get("via_point_distance") is not None:
        return f"via dist {row['via_point_distance']:.3g}"
    if row.get("limit_violation") is not None:
        return f"limit viol {row['limit_violation']:.3g}, extremum err {row['extremum_error']:.3g}"
    return "-"


def _optimum_constraints(task) -> dict[str, float]:
    from dmp_executor.optimum import exact_optimum

    opt = exact_optimum(task)
    r, _ = task.evaluate(opt.theta[None])
    return task.constraint_report(r.positions[0])


# --------------------------------------------------------------------------------------------------
# the report


def _f(v: Any, spec: str = ".6g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return format(v, spec)


def _u(v: Any) -> str:
    return "never" if v is None else str(v)


def _conv_key(v: Any) -> float:
    return math.inf if v is None else float(v)


def _checks(rows: dict[tuple[str, str], dict], tasks: list[str]) -> dict[str, list[tuple[str, bool]]]:
    """Every testable part of the paper's claims: name -> [(task, holds)].  ``rows[(task, variant)]``
    needs final_over_optimum, converged_at and within_1pct_at (and rises, success when present)."""
    disc = [t for t in tasks if t.startswith("discrete")]
    rhy = [t for t in tasks if t.startswith("rhythmic")]
    have = lambda t, vs: all((t, v) in rows for v in vs)  # noqa: E731
    fin = lambda t, v: rows[(t, v)]["final_over_optimum"]  # noqa: E731
    conv = lambda t, v: _conv_key(rows[(t, v)]["converged_at"])  # noqa: E731
    w1 = lambda t, v: _conv_key(rows[(t, v)]["within_1pct_at"])  # noqa: E731
    c: dict[str, list[tuple[str, bool]]] = {}
    c["1a"] = [(t, _lower(fin(t, "pi2-cma"), fin(t, "pibb"))) for t in tasks if have(t, ("pi2-cma", "pibb"))]
    c["1b"] = [(t, conv(t, "pi2-cma") > conv(t, "pibb")) for t in disc if have(t, ("pi2-cma", "pibb"))]
    c["2a"] = [(t, max(PI2_FAMILY, key=lambda v: fin(t, v)) == "pibb") for t in rhy if have(t, PI2_FAMILY)]
    if all("rises" in r for r in rows.values()):
        c["2b"] = [(t, rows[(t, "pibb")]["rises"] > 0 and rows[(t, "pibb")]["rises"]
                    == max(rows[(t, v)]["rises"] for v in PI2_FAMILY)) for t in rhy if have(t, PI2_FAMILY)]
    for cv in ("pibb-cma", "pi2-cma"):
        ts = [t for t in tasks if have(t, (cv, "pibb", "pi2"))]
        c[f"3a:{cv}"] = [(t, conv(t, cv) < math.inf and conv(t, cv) <= min(conv(t, "pibb"), conv(t, "pi2")))
                         for t in ts]
        c[f"3b:{cv}"] = [(t, _lower(fin(t, cv), min(fin(t, "pibb"), fin(t, "pi2")))) for t in ts]
        gd = [min(fin(t, "pibb"), fin(t, "pi2")) / fin(t, cv) for t in ts if t in disc]
        gr = [min(fin(t, "pibb"), fin(t, "pi2")) / fin(t, cv) for t in ts if t in rhy]
        if gd and gr:
            c[f"3c:{cv}"] = [("rhythmic vs discrete", min(gr) > max(gd))]
    ts = [t for t in tasks if have(t, PI2_FAMILY)]
    c["4a"] = [(t, conv(t, "pibb-cma") < math.inf and all(conv(t, "pibb-cma") <= conv(t, v) for v in PI2_FAMILY))
               for t in ts]
    c["4b"] = [(t, _lower(fin(t, "pibb-cma"), min(fin(t, v) for v in PI2_FAMILY if v != "pibb-cma")))
               for t in ts]
    c["4c"] = [(t, w1(t, "pibb-cma") < math.inf and all(w1(t, "pibb-cma") <= w1(t, v) for v in PI2_FAMILY))
               for t in ts]
    if all(r.get("success") is not None for r in rows.values()):
        c["5"] = [(f"{t} {v}", bool(rows[(t, v)]["success"])) for t in tasks for v in PI2_FAMILY if (t, v) in rows]
    return c


CHECK_NAMES = {
    "1a": "PI²-CMA ends lower than PI^BB (all tasks)",
    "1b": "PI²-CMA converges later than PI^BB (discrete tasks, paper's criteria)",
    "2a": "PI^BB ends highest of the four (rhythmic tasks)",
    "2b": "PI^BB's cost oscillates most of the four (rhythmic tasks)",
    "3a:pibb-cma": "PI^BB-CMA converges no later than PI^BB and PI²",
    "3b:pibb-cma": "PI^BB-CMA ends lower than PI^BB and PI²",
    "3c:pibb-cma": "PI^BB-CMA's gap to PI^BB/PI² larger on the rhythmic tasks",
    "3a:pi2-cma": "PI²-CMA converges no later than PI^BB and PI²",
    "3b:pi2-cma": "PI²-CMA ends lower than PI^BB and PI²",
    "3c:pi2-cma": "PI²-CMA's gap to PI^BB/PI² larger on the rhythmic tasks",
    "4a": "PI^BB-CMA converges first of the four (paper's criteria)",
    "4b": "PI^BB-CMA ends lowest of the four",
    "4c": "PI^BB-CMA first within 1 % of J* of the four",
    "5": f"via-point passed / limits kept as closely as by θ* (+{SUCCESS_TOL}), every variant of the four, every task",
}


def _verdict(ok: list[tuple[str, bool | None]] | list[bool | None]) -> str:
    """agrees / partly (n of m) / does not agree; None cases are ties, counted apart."""
    allv = [o[1] if isinstance(o, tuple) else o for o in ok]
    vals = [v for v in allv if v is not None]
    ties = len(allv) - len(vals)
    tie = f"; {ties} tie{'s' if ties > 1 else ''} within {TIE:g} J*" if ties else ""
    if not allv:
        return "**not measured** (runs missing)"
    if not vals:
        return f"**neither** (a tie within {TIE:g} J* in every case)"
    if all(vals) and not ties:
        return "**agrees**"
    if any(vals):  # a tie does not bear the claim out either
        return f"**partly** ({sum(vals)} of {len(allv)} cases{tie})"
    return "**does not agree**" + (f" (0 of {len(allv)} cases{tie})" if ties else "")


def _claims(rows: dict[tuple[str, str], dict], tasks: list[str], checks: dict) -> list[str]:
    """The paper's claims (Results section), each beside what was measured, with a verdict."""
    disc = [t for t in tasks if t.startswith("discrete")]
    rhy = [t for t in tasks if t.startswith("rhythmic")]
    have = lambda t, *vs: all((t, v) in rows for v in vs)  # noqa: E731
    fin = lambda t, v: rows[(t, v)]["final_over_optimum"]  # noqa: E731
    conv = lambda t, v: rows[(t, v)]["converged_at"]  # noqa: E731
    w1 = lambda t, v: rows[(t, v)]["within_1pct_at"]  # noqa: E731
    V = lambda k: _verdict(checks.get(k, []))  # noqa: E731
    out: list[str] = []

    # 1
    out.append('### 1. PI²-CMA vs PI^BB: "the latter achieves a lower cost in all cases, despite showing '
               'slower convergence speed in discrete problems"\n')
    out.append(f"*PI²-CMA lower final cost than PI^BB, all tasks* — {V('1a')}.")
    for t in tasks:
        if have(t, "pi2-cma", "pibb"):
            lo = _lower(fin(t, "pi2-cma"), fin(t, "pibb"))
            out.append(f"- {t}: final/J* PI²-CMA {fin(t, 'pi2-cma'):.6f} vs PI^BB {fin(t, 'pibb'):.6f} — "
                       f"PI²-CMA {'lower' if lo else 'a tie' if lo is None else 'higher'}")
    out.append("")
    out.append(f"*PI²-CMA slower to converge than PI^BB on the discrete tasks (paper's criteria)* — {V('1b')}.")
    for t in disc:
        if have(t, "pi2-cma", "pibb"):
            out.append(f"- {t}: convergence update PI²-CMA {_u(conv(t, 'pi2-cma'))} vs PI^BB {_u(conv(t, 'pibb'))}; "
                       f"first within 1 % of J*: PI²-CMA {_u(w1(t, 'pi2-cma'))} vs PI^BB {_u(w1(t, 'pibb'))}")
    out.append("")
    if checks.get("1a") and not all(o for _, o in checks["1a"]):
        ts = [t for t in tasks if have(t, "pi2-cma", "pibb")]
        out.append("PI²-CMA's cost falls fast at first (hence its early convergence by the paper's criteria, "
                   "which are relative to c_0), then stalls above J* — on the discrete tasks it even climbs back "
                   "in the second half — while its exploration stays large instead of shrinking to its floor "
                   "(exploration figure): "
                   + "; ".join(f"{t}: best {rows[(t, 'pi2-cma')]['best_over_optimum']:.4f} J* at update "
                               f"{rows[(t, 'pi2-cma')]['best_at']}, final {fin(t, 'pi2-cma'):.4f} J*, final λ "
                               f"{rows[(t, 'pi2-cma')]['final_exploration']:.3g} (floor "
                               f"{_f(rows[(t, 'pi2-cma')]['eigenvalue_floor'], '.3g')})" for t in ts)
                   + ". PI^BB's exploration decays geometrically and it gets to J*.\n")

    # 2
    out.append('### 2. "the PI^BB variant showed particularly poor results in rhythmic movement learning '
               '[...] suggested by the large cost oscillations visible in the results"\n')
    out.append(f"*PI^BB the worst of the four on the rhythmic tasks (final cost)* — {V('2a')}.")
    for t in rhy:
        if have(t, *PI2_FAMILY):
            order = sorted(PI2_FAMILY, key=lambda v: fin(t, v))
            out.append(f"- {t}: PI^BB final/J* {fin(t, 'pibb'):.6f}, rank {order.index('pibb') + 1} of 4 "
                       f"(best first: {', '.join(f'{NAMES[v]} {fin(t, v):.6f}' for v in order)})")
    out.append("")
    tall = [t for t in tasks if have(t, *PI2_FAMILY)]
    if tall:
        out.append(f"*Large cost oscillations of PI^BB on the rhythmic tasks* — {V('2b')}. Per run: the number of "
                   f"updates (after update 10) at which the noiseless cost rises by more than {RISE:.0%} / the "
                   "largest climb of the cost above its best so far (c_u / min_{v≤u} c_v − 1):\n")
        out.append("| task | " + " | ".join(NAMES[v] for v in PI2_FAMILY) + " |")
        out.append("|---|" + "---:|" * len(PI2_FAMILY))
        for t in tall:
            out.append(f"| {t} | " + " | ".join(f"{rows[(t, v)]['rises']} / {rows[(t, v)]['rebound']:.3g}"
                                                 for v in PI2_FAMILY) + " |")
        out.append("")
        most = [(t, max(PI2_FAMILY, key=lambda v: rows[(t, v)]["rises"])) for t in rhy if have(t, *PI2_FAMILY)]
        if most:
            out.append("On the rhythmic tasks the cost oscillates most for " + "; ".join(
                f"{NAMES[v]} on {t} ({rows[(t, v)]['rises']} rises)" for t, v in most)
                + f"; PI^BB's noiseless cost rises by more than {RISE:.0%} "
                + ", ".join(f"{rows[(t, 'pibb')]['rises']} times on {t}" for t, _ in most) + ".\n")

    # 3
    out.append('### 3. "PI^BB-CMA and PI²-CMA [...] exhibit not only a very fast convergence, but also a lower '
               'cost in all cases, with the gap to both PI^BB and vanilla PI² increasing significantly in '
               'rhythmic movements"\n')
    for cv in ("pibb-cma", "pi2-cma"):
        ts = [t for t in tasks if have(t, cv, "pibb", "pi2")]
        if not ts:
            continue
        out.append(f"*{NAMES[cv]}*: converges no later than PI^BB and PI² (paper's criteria) — {V('3a:' + cv)}; "
                   f"ends lower than both — {V('3b:' + cv)}; gap larger on the rhythmic tasks — {V('3c:' + cv)}.")
        for t in ts:
            gap = min(fin(t, "pibb"), fin(t, "pi2")) / fin(t, cv)
            out.append(f"- {t}: conv {NAMES[cv]} {_u(conv(t, cv))} / PI^BB {_u(conv(t, 'pibb'))} / PI² "
                       f"{_u(conv(t, 'pi2'))}; final/J* {fin(t, cv):.6f} / {fin(t, 'pibb'):.6f} / "
                       f"{fin(t, 'pi2'):.6f}; gap (the better of PI^BB and PI²) / {NAMES[cv]} = {gap:.4f}")
        gaps = [min(fin(t, "pibb"), fin(t, "pi2")) / fin(t, cv) for t in ts]
        if checks.get(f"3c:{cv}") and checks[f"3c:{cv}"][0][1] and max(abs(g - 1) for g in gaps) < 0.01:
            out.append(f"- the gap does grow on the rhythmic tasks, but it stays below "
                       f"{max(abs(g - 1) for g in gaps):.2%} of the cost: hardly \"significantly\"")
        out.append("")

    # 4
    out.append('### 4. "the proposed PI^BB-CMA algorithm outperforms all of the other variants of the PI² method '
               'in all the learning trials conducted, in terms of both convergence speed and final cost"\n')
    ts = [t for t in tasks if have(t, *PI2_FAMILY)]
    out.append(f"*First to converge of the four (paper's criteria)* — {V('4a')}; *lowest final cost of the four* — "
               f"{V('4b')}; (*first within 1 % of J** — {V('4c')}).")
    for t in ts:
        fc = min(PI2_FAMILY, key=lambda v: (_conv_key(conv(t, v)), v != "pibb-cma"))
        ff = min(PI2_FAMILY, key=lambda v: (fin(t, v), v != "pibb-cma"))
        fw = min(PI2_FAMILY, key=lambda v: (_conv_key(w1(t, v)), v != "pibb-cma"))
        me = lambda v, txt: "" if v == "pibb-cma" else f"; PI^BB-CMA {txt}"  # noqa: E731
        bc_txt = f"{fin(t, 'pibb-cma'):.6f} J*"
        tie = " — a tie" if ff != "pibb-cma" and _lower(fin(t, "pibb-cma"), fin(t, ff)) is None else ""
        out.append(f"- {t}: first to converge {NAMES[fc]} ({_u(conv(t, fc))}{me(fc, _u(conv(t, 'pibb-cma')))}); "
                   f"lowest final cost {NAMES[ff]} ({fin(t, ff):.6f} J*{me(ff, bc_txt)}"
                   f"{tie}); first within 1 % of J* {NAMES[fw]} ({_u(w1(t, fw))}{me(fw, _u(w1(t, 'pibb-cma')))})")
    tc = [t for t in ts if (t, "cma-es") in rows]
    if tc:
        ce = "cma-es"
        out.append(f"- not in the paper's comparison, our CMA-ES baseline: final/J* "
                   f"{', '.join(f'{t} {fin(t, ce):.6f}' for t in tc)}; converged at "
                   f"{', '.join(f'{t} {_u(conv(t, ce))}' for t in tc)}; first within 1 % of J* "
                   f"{', '.join(f'{t} {_u(w1(t, ce))}' for t in tc)}")
    out.append("")

    # 5
    out.append('### 5. "learning was successful in all learning problems, with trajectories being able to properly '
               'adjust their path to travel through the viapoint (discrete movements), and keeping the amplitude '
               'constraints (rhythmic movements)"\n')
    out.append("The exact optimum θ* of the cost does not meet the constraints exactly itself (the acceleration "
               "and θ terms pull against the 10^10 penalties), so a learned movement is judged against θ*'s own "
               f"values: *via-point distance, or excursion beyond the limits and extremum error, at most "
               f"{SUCCESS_TOL} (task units; the movements span 0.4–1) above θ*'s, by all four variants on all "
               f"tasks* — {V('5')} (✗ marks a miss).")
    for t in tasks:
        vs = [v for v in PI2_FAMILY if (t, v) in rows]
        if not vs:
            continue
        opt = rows[(t, vs[0])]["optimum_constraints"]
        ref = (f"via dist {opt['via_point_distance']:.3g}" if "via_point_distance" in opt else
               f"limit viol {opt['limit_violation']:.3g}, extremum err {opt['extremum_error']:.3g}")
        out.append(f"- {t} (the optimum θ* itself: {ref}): " + "; ".join(
            f"{NAMES[v]} {_constraint(rows[(t, v)])}{'' if rows[(t, v)]['success'] else ' ✗'}" for v in vs))
    via = [rows[k]["via_point_distance"] for k in rows if k[1] in PI2_FAMILY and rows[k].get("via_point_distance") is not None]
    lim = [rows[k]["limit_violation"] for k in rows if k[1] in PI2_FAMILY and rows[k].get("limit_violation") is not None]
    ext = [rows[k]["extremum_error"] for k in rows if k[1] in PI2_FAMILY and rows[k].get("extremum_error") is not None]
    ext_opt = [rows[k]["optimum_constraints"]["extremum_error"] for k in rows
               if "extremum_error" in rows[k]["optimum_constraints"]]
    if via or lim:
        out.append("")
        out.append("In absolute terms: " + "; ".join(x for x in (
            f"every learned discrete movement passes within {max(via):.3g} of its via-point" if via else "",
            f"the rhythmic movements exceed their limits by at most {max(lim):.3g}" if lim else "",
            f"and miss the required extrema (q_max at phase 0, q_min at phase π) by {min(ext):.3g}–{max(ext):.3g}, "
            f"where θ* itself misses them by {min(ext_opt):.3g}: with our task values and weights, the cost's "
            "optimum does not have the full amplitude — a property of the task, not of the learners"
            if ext and ext_opt else "") if x) + ".")
    out.append("")
    return out


def _bench_agreement(checks: dict, bench_checks: dict[int, dict]) -> list[str]:
    """The verdict of every check here and in the in-process bench (bench/results/quality.json), per seed."""
    seeds = sorted(bench_checks)
    out = ["| check | this reproduction | " + " | ".join(f"bench seed {s}" for s in seeds) + " |",
           "|---|---|" + "---|" * len(seeds)]
    short = lambda ok: _verdict(ok).replace("**", "")  # noqa: E731
    for k, name in CHECK_NAMES.items():
        if k not in checks:
            continue
        out.append(f"| {name} | {short(checks[k])} | " + " | ".join(
            short(bench_checks[s].get(k, [])) if k in bench_checks[s] else "-" for s in seeds) + " |")
    return out


def _bench_rows(updates: int, opt_cons: dict[str, dict[str, float]]) -> dict[int, dict[tuple[str, str], dict]]:
    """The in-process quality bench's runs per seed (only if it ran as many updates)."""
    p = ROOT / "bench" / "results" / "quality.json"
    try:
        runs = json.loads(p.read_text())["runs"]
    except (OSError, ValueError, KeyError):
        return {}
    runs = [r for r in runs if r.get("updates") == updates]
    out: dict[int, dict] = {}
    for r in runs:
        row = {k: r.get(k) for k in ("final_over_optimum", "converged_at", "within_1pct_at", "final_cost")}
        row.update(r.get("constraints") or {})
        row["success"] = _success(row, opt_cons[r["task"]]) if r["task"] in opt_cons else None
        out.setdefault(r["seed"], {})[(r["task"], r["variant"])] = row
    return out


def write_report(out: Path, args, jobs: list[Job], rows: dict, run_rows: list[dict], figures: dict[str, Path],
                 verify: dict, timing: dict, problems: list[str], history: list[dict]) -> Path:
    opt_cons = {k[0]: r["optimum_constraints"] for k, r in rows.items()}
    tasks = [t for t in PAPER_TASKS if any(k[0] == t for k in rows)] + \
        sorted({k[0] for k in rows} - set(PAPER_TASKS))
    L: list[str] = []
    L.append("# Reproduction: Path Integral Learning of Multidimensional Movement Trajectories\n")
    L.append("André, Santos, Costa — PI², PI²-CMA, PI^BB and the proposed PI^BB-CMA learning discrete and "
             "rhythmic 2-D/3-D DMP movements (eqs. 1–2, K = 100 rollouts, D = 10 kernels, N = 100 steps, "
             f"{args.updates} updates), here through the ROS 2 pipeline, with CMA-ES as an added baseline. "
             "Generated by `scripts/reproduce_paper.py`; every number below is computed from the recordings.\n")

    # how -------------------------------------------------------------------------------------
    L.append("## How it was produced\n")
    L.append("```bash\n" + timing["command"] + "\n```\n")
    n_done = sum(j.status == "done" for j in jobs)
    n_reused = sum(j.status == "reused" for j in jobs)
    run_total = sum((j.info.get("wall_time") or 0.0) + sum(a.get("wall_time") or 0.0
                                                           for a in j.info.get("earlier_attempts") or [])
                    for j in jobs)
    n_repeated = sum(len(j.info.get("earlier_attempts") or []) for j in jobs)
    L.append(f"- seed {args.seed}, {args.updates} updates, tasks {', '.join(tasks)}, variants "
             f"{', '.join(args.variants)}; `--jobs {args.jobs}` (runs at once), ROS domain id"
             + (f" {args.domain_base}" if args.jobs == 1 else f"s {args.domain_base}–{args.domain_base + args.jobs - 1}")
             + ", localhost-only discovery.")
    L.append(f"- each run: `scripts/run_pipeline.py --task T --variant V --updates {args.updates} --seed {args.seed} "
             "--record RUNS_DIR/T_V.mcap --publish-trajectories none --domain-id D` — recorder, coordinator, one "
             "executor and the learner as four ROS 2 processes. `--publish-trajectories none`: the executor does "
             "not publish every rollout's trajectory (not needed: the analysis reads the learned — noiseless — "
             "trajectory, which is always published, and the costs).")
    L.append(f"- machine: {os.cpu_count()} cores ({_cpu_model()}), {platform.system()} {platform.release()}, "
             f"Python {platform.python_version()}, numpy {np.__version__}, OPENBLAS_NUM_THREADS="
             f"{os.environ.get('OPENBLAS_NUM_THREADS')}; other work ran on the machine at the same time (load "
             f"average {timing['load_start']} at the start, {timing['load_end']} at the end).")
    rec_inv = [h for h in history if h.get("executed")]
    made = ([timing] if n_done or not rec_inv else
            [{"git_start": h.get("git"), "git_after_runs": h.get("git_after_runs")} for h in rec_inv])
    for m in made:
        g, g2 = m.get("git_start"), m.get("git_after_runs")
        if g:
            L.append(f"- code of the runs: {_code(g)}"
                     + ("" if g2 in (None, g) else f" at the start, {_code(g2)} after the last run (see Problems)")
                     + ".")
    if timing["git_end"] != (made[-1].get("git_after_runs") or made[-1].get("git_start") or timing["git_end"]):
        L.append(f"- the code changed after the last run, while the recordings were analysed: {_code(timing['git_end'])} "
                 "at the end (the recordings are not affected; the in-process check and the analysis ran on that "
                 "tree).")
    if n_reused == 0:
        L.append(f"- date {timing['started_at']} – {timing['ended_at']}; **total wall time of the reproduction "
                 f"{timing['total']:.0f} s ({timing['total'] / 60:.1f} min)**: runs {timing['runs']:.0f} s, reading the "
                 f"recordings {timing['load']:.0f} s, the in-process check {timing['verify']:.0f} s, figures and "
                 f"report {timing['report']:.0f} s.")
    else:
        L.append(f"- this report: {timing['started_at']} – {timing['ended_at']}, {timing['total']:.0f} s "
                 f"({n_reused} of {len(jobs)} recordings reused with `--skip-existing`, {n_done} run now; reading "
                 f"{timing['load']:.0f} s, in-process check {timing['verify']:.0f} s).")
        for h in rec_inv:
            parts = ", ".join(f"{n} {h[k]:.0f} s" for n, k in (("runs", "runs"), ("reading", "load"),
                                                               ("in-process check", "verify")) if k in h)
            L.append(f"- recordings made by the invocation of {h['started_at']} – {h['ended_at']} ({h['executed']} "
                     f"run(s)): **total wall time of that reproduction {h['total']:.0f} s ({h['total'] / 60:.1f} min)**"
                     + (f" ({parts})" if parts else "") + ".")
    L.append(f"- the {len(jobs)} runs took {run_total:.0f} s ({run_total / 60:.1f} min) in all"
             + (f", {n_repeated} repeated attempt(s) included (see Problems)" if n_repeated else "")
             + " (each: the run_pipeline.py process, start-up and shutdown of its nodes included; the learner's own "
             "loop time is in the table below).")
    sizes = [j.mcap.stat().st_size for j in jobs if j.mcap.exists()]
    L.append(f"- recordings: `{_rel(Path(args.runs_dir))}/` (not committed), {_size(sum(sizes))} in all. The recorder "
             "has no option to leave out the `rollouts` topic (the K θ samples of every iteration), so every file is "
             "a full recording; vanilla PI² explores per time step, so its samples are K × N × P = 100 × 100 × "
             "J·10 doubles per iteration (1.6–2.4 MB) and its files are GBs, and reading one takes seconds (the "
             "reader decompresses every chunk; see the table).")
    L.append("")

    # check -----------------------------------------------------------------------------------
    L.append("### Pipeline = in-process runner\n")
    if verify:
        same = [k for k, v in verify.items() if v.get("identical")]
        L.append(f"For {len(verify)} of the {len(rows)} runs the in-process runner "
                 "(`pi2_learner.experiment.run_experiment`, same task file, same learner parameters from "
                 "`dmp_executor.task.learner_params`, same seed) was run again and its noiseless costs c_0 … c_U, "
                 "exploration and best-rollout costs compared with the recording's: "
                 f"**{len(same)} of {len(verify)} bit-identical** (`numpy.array_equal`).")
        diff = [k for k in verify if k not in same]
        for k in diff:
            v = verify[k]
            L.append(f"- {k[0]} {k[1]}: NOT identical — " + ", ".join(
                f"{n}: max |Δ| {_f(v[n]['max_abs_diff'], '.3g')} ({v[n]['n']} vs {v[n]['n_in_process']} values)"
                for n in ("costs", "exploration", "best_rollout_cost") if not v[n]["identical"]))
        bench = _bench_rows(args.updates, opt_cons).get(args.seed, {})
        if bench:
            match = [k for k in rows if k in bench and bench[k]["final_cost"] == rows[k]["final_cost"]]
            L.append(f"The final costs also equal those of seed {args.seed} in `bench/results/quality.json` (the "
                     f"in-process quality bench) for {len(match)} of {sum(k in bench for k in rows)} runs.")
    else:
        L.append("Not checked (`--verify none`).")
    L.append("")

    # figures ---------------------------------------------------------------------------------
    L.append("## Figures\n")
    cap = {"fig1": "**Figure 1** (paper's Figure 1): noiseless cost against update, 2-D tasks. Line styles as in the "
                   "paper — PI² dashed, PI²-CMA solid, PI^BB dotted, PI^BB-CMA solid (thick, red); CMA-ES "
                   "dash-dotted. A dot marks each run's convergence update by the paper's criteria; the grey "
                   "line is the exact optimum J*.",
           "fig2": "**Figure 2** (paper's Figure 2): the same for the 3-D tasks.",
           "exploration": "Exploration magnitude λ = trace(Σ)/P against update (not in the paper; it shows the CMA "
                          "step's shrinking of Σ).",
           "trajectories": "The learned movement of PI^BB-CMA after the last update per task (grey dashed: the "
                           "initial movement, θ = 0 — on the rhythmic tasks it stays at the baseline g), with the "
                           "via-point or the amplitude limits q_min/q_max and the phase-0/π samples."}
    for key, path in figures.items():
        if isinstance(path, list):
            L.append(cap["trajectories"] + "\n")
            for p in path:
                L.append(f"![{p.stem}]({p.name})\n")
        else:
            L.append(cap.get(key, key) + "\n")
            L.append(f"![{key}]({path.name})\n")

    # table -----------------------------------------------------------------------------------
    L.append("## Results\n")
    L.append("J* is the exact optimum of each task's cost (`dmp_executor.optimum`), so final/J* = 1.000000 is the best "
             "possible. conv: the paper's convergence update (the earlier of −95 %: first update with a 95 % decrease "
             "from c_0, and <1 % Δ: first update from which every later change is below 1 %; "
             "`pi2_learner.convergence`). ≤ 5 % / ≤ 1 % J*: first update within that of J*. Constraint: distance "
             "of the learned movement to the via-point at t_v, or its largest excursion beyond [q_min, q_max] and "
             "its largest error at the phase-0/π samples. Run: wall time of the run_pipeline.py process (learner "
             "loop in brackets); read: time to load the recording.\n")
    for t in tasks:
        r0 = next(r for r in run_rows if r["task"] == t)
        L.append(f"**{t}** — J* = {r0['optimum']:.10g}, initial cost c_0 = {r0['initial_cost']:.6g}\n")
        L.append("| variant | final cost | final/J* | conv (−95 % / <1 % Δ) | ≤ 5 % J* | ≤ 1 % J* | constraint | "
                 "recording | run (loop) | read |")
        L.append("|---|---:|---:|---:|---:|---:|---|---:|---:|---:|")
        for r in run_rows:
            if r["task"] != t:
                continue
            note = "" if r["complete"] else " (incomplete)"
            L.append(f"| {NAMES.get(r['variant'], r['variant'])}{note} | {r['final_cost']:.6g} | "
                     f"{r['final_over_optimum']:.6f} | {_u(r['converged_at'])} ({_u(r['decrease_95_at'])} / "
                     f"{_u(r['settled_1pct_at'])}) | {_u(r['within_5pct_at'])} | {_u(r['within_1pct_at'])} | "
                     f"{_constraint(r)} | {_size(r['recording_bytes'])} | {_f(r['run_wall_time'], '.1f')} s "
                     f"({_f(r['learner_loop_time'], '.1f')} s) | {_f(r['read_time'], '.1f')} s |")
        L.append("")
    L.append("The same table, with every digit, is in [summary.csv](summary.csv).\n")

    # claims ----------------------------------------------------------------------------------
    L.append("## The paper's claims beside our measurements\n")
    L.append("Each claim from the paper's Results section, quoted, then what our pipeline runs measured (seed "
             f"{args.seed}; one seed per run, as the paper's figures show one curve per variant). 'Convergence' "
             "is the paper's criterion as implemented in `pi2_learner.convergence`; because it is relative to "
             "c_0 and not to the optimum, a run can 'converge' far from J*, so the first update within 1 % of J* "
             "is given beside it.\n")
    checks = _checks(rows, tasks)
    L += _claims(rows, tasks, checks)
    L.append("### In short, and beside the in-process bench\n")
    groups: dict[str, list[str]] = {"agrees": [], "partly": [], "neither": [], "does not agree": []}
    for k, name in CHECK_NAMES.items():
        if checks.get(k):
            v = _verdict(checks[k]).replace("**", "")
            head = next(g for g in groups if v.startswith(g))
            detail = v[len(head):].strip()
            groups[head].append(f"{name} {detail}" if detail else name)
    L.append("- **Reproduced**: " + ("; ".join(groups["agrees"]) or "none") + ".")
    L.append("- **Partly**: " + ("; ".join(groups["partly"]) or "none") + ".")
    if groups["neither"]:
        L.append("- **Ties**: " + "; ".join(groups["neither"]) + ".")
    L.append("- **Not reproduced**: " + ("; ".join(groups["does not agree"]) or "none") + ".")
    L.append("")
    bench = {s: _checks(r, tasks) for s, r in _bench_rows(args.updates, opt_cons).items()
             if all(k in r for k in rows)}
    if bench:
        same = [s for s, b in bench.items() if all(_verdict(b.get(k, [])) == _verdict(v)
                                                   for k, v in checks.items() if k in b)]
        L.append(f"The pipeline's numbers are the in-process runner's, bit for bit (above), so for seed {args.seed} "
                 "these verdicts are those of the in-process quality bench (`bench/results/quality.md`, "
                 "`quality.json`), which already showed that several of the paper's claims do not hold with this "
                 "implementation. The same checks on the bench's runs of every seed (the oscillation check needs "
                 "the whole cost curve, which the bench does not keep) — verdicts identical to ours for seed(s) "
                 f"{', '.join(map(str, same)) or 'none'} of {', '.join(map(str, sorted(bench)))}:\n")
        L += _bench_agreement(checks, bench)
        L.append("")

    # differences -----------------------------------------------------------------------------
    pc = [r["final_over_optimum"] - 1 for k, r in rows.items() if k[1] == "pi2-cma"]
    pc_range = f"{100 * min(pc):.0f}–{100 * max(pc):.0f} %" if pc else "?"
    pe = [r["final_exploration"] for k, r in rows.items() if k[1] == "pi2-cma"]
    pc_expl = f"{min(pe):.3g}–{max(pe):.3g}" if pe else "?"
    L.append("## Differences from the paper\n")
    L += [
        "- **Task values are ours.** The paper gives no start, goal, via-point, baseline or amplitude; the values in "
        "`config/*.yaml` were chosen by us (discrete: start, goal and a via-point at t_v = 0.3 s off the straight "
        "line; rhythmic: baselines and amplitudes per DOF). The paper's DMP constants, Q_e = 1000, R_e = 1, the 10^10 "
        "penalties, K = 100, D = 10, N = 100, 1 s and λ_init as Σ_init = λ_init·I are kept (λ_init = 100 is ours too: "
        "the paper names no value).",
        "- **Our reading of eq. (2).** As printed, its conditions overlap (\"φ ≠ 0 or φ ≠ π\" is always true). We "
        "read it as: the P_max term at the phase-0 samples and wherever q > q_max, the P_min term at the phase-π "
        "samples and wherever q < q_min, per DOF — so the maximum and minimum are pinned and the limits are "
        "one-sided penalties (`dmp_executor.amplitude_cost`).",
        "- **PI²-CMA's covariance update is time-averaged with the mean's kernel-and-time weights**, not with plain "
        "(N − i) weights (docstring of `pi2_learner/pi2_cma.py`: with the plain weights the covariance grew in "
        "directions the mean does not follow — exploration ×60, costs stalled at 5–30 J* or diverged). Its "
        "eigenvalues are floored (default 1e-3·λ_init; 0.01 on the rhythmic tasks, set in their task files). Our "
        f"PI²-CMA ends {pc_range} above J* with its exploration far above that floor (λ {pc_expl} at the end); "
        "whether this comes from our reading of the time-averaging or from PI²-CMA on these tasks, the paper does "
        "not let us tell. It is the main reason claims 1 and 3 do not reproduce for PI²-CMA.",
        "- **The convergence criterion's second half** (\"a less than 1 % difference between consecutive "
        "iterations\") is read as *from here on every change < 1 %* — read literally it fires at the first flat "
        "step, even before learning has started.",
        "- **CMA-ES (pycma) is added** as a baseline; it is not in the paper and not part of the claims' "
        "comparisons (\"all of the other variants of the PI² method\").",
        "- **J* is available**: the costs are convex in θ, so the exact optimum is computed, and final costs are "
        "judged against it (the paper can only compare variants with each other).",
        "- **One seed** (the paper does not say how many trials its curves show); `bench/results/quality.md` has seeds "
        "1–3 in-process, with the same picture.",
        "- **Through the ROS 2 pipeline**: every rollout travels over DDS (localhost) between separate learner, "
        "coordinator and executor processes; the results are those of the in-process runner (checked above).",
        "",
    ]
    if problems:
        L.append("## Problems\n")
        L += [f"- {p}" for p in problems]
        L.append("")
    if n_repeated:
        L.append("**The incomplete recordings** (kept in the runs directory as `*.attemptN.mcap` / `.log`): the "
                 "learner finished every update (its log says so, and the pipeline exited 0), but the recorder "
                 "missed the last `progress` messages — always a tail, never a gap in the middle; seen here only "
                 "with vanilla PI², whose 1.6–2.4 MB `rollouts` messages share the learner's DDS participant. A "
                 "likely cause: `progress` is reliable, volatile, keep-all (WORK QoS), and the learner lingers "
                 "0.5 s after its last publish without waiting for the readers' acknowledgements (only its "
                 "latched publishers wait), so a sample whose first delivery failed near the end is not repaired "
                 "before the learner exits (Fast DDS repairs on its heartbeat period). A fix belongs in the "
                 "learner (wait_for_all_acked on `progress` before finishing); this script only detects it and "
                 "runs again (`--retries`).\n")
    path = out / "report.md"
    path.write_text("\n".join(L), encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="exit status: 0 all complete and identical, 1 a run failed or differs, "
                                        "2 bad usage, 130 interrupted")
    ap.add_argument("--updates", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS), help=f"paper tasks ({', '.join(PAPER_TASKS)})")
    ap.add_argument("--variants", nargs="+", default=list(ALL_VARIANTS), help=f"of {', '.join(ALL_VARIANTS)}")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "reproduction", help="the report's directory")
    ap.add_argument("--runs-dir", type=Path, default=ROOT / "runs" / "reproduction",
                    help="where the recordings (.mcap), logs and run timings go (not committed)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (each uses 4 processes; the machine has "
                                                        f"{os.cpu_count()} cores)")
    ap.add_argument("--domain-base", type=int, default=100,
                    help="ROS_DOMAIN_ID of job slot 0; slot i uses base + i (default 100)")
    ap.add_argument("--skip-existing", action="store_true",
                    help="reuse a recording that is complete (same task, variant, updates and seed)")
    ap.add_argument("--verify", default="all", metavar="all|none|fast|TASK:VARIANT,...",
                    help="runs to re-run in process and compare bit for bit (fast: all but pi2; default all)")
    ap.add_argument("--retries", type=int, default=4,
                    help="run again when a run ends but its recording is incomplete (default 4; every attempt "
                         "is kept and reported)")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per run before it is stopped")
    args = ap.parse_args(argv)
    for t in args.tasks:
        if t not in PAPER_TASKS and not Path(t).is_file():
            ap.error(f"--tasks: {t!r} is neither a paper task ({', '.join(PAPER_TASKS)}) nor a task file")
    for v in args.variants:
        if v not in ALL_VARIANTS:
            ap.error(f"--variants: {v!r} is not one of {', '.join(ALL_VARIANTS)}")
    if args.updates < 1 or args.jobs < 1:
        ap.error("--updates and --jobs must be >= 1")
    if not (0 <= args.domain_base and args.domain_base + args.jobs - 1 <= 232):
        ap.error("--domain-base .. --domain-base + jobs − 1 must lie in 0..232")
    args.runs_dir = args.runs_dir.resolve()
    args.out = args.out.resolve()
    args.runs_dir.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)

    t_start = time.perf_counter()
    timing: dict[str, Any] = {"started_at": _now(), "load_start": _loadavg(), "git_start": _git_state(),
                              "command": shlex.join(["python", _rel(Path(__file__))] + (sys.argv[1:] if argv is None
                                                                                         else list(argv)))}
    print(f"reproduce_paper: {len(args.tasks)} task(s) × {len(args.variants)} variant(s), {args.updates} updates, "
          f"seed {args.seed}, {args.jobs} job(s); recordings in {args.runs_dir}; load average {timing['load_start']}",
          flush=True)

    jobs = []
    for t in args.tasks:
        for v in args.variants:
            stem = f"{_task_name(t)}_{v}"
            jobs.append(Job(t, v, args.runs_dir / f"{stem}.mcap", args.runs_dir / f"{stem}.log",
                            args.runs_dir / f"{stem}.run.json"))
    todo = []
    for j in jobs:
        if args.skip_existing and _reusable(j, args):
            j.status = "reused"
            try:
                j.info = json.loads(j.meta.read_text())
            except (OSError, ValueError):
                j.info = {}
            print(f"{j.key[0]} {j.variant}: reusing {j.mcap.name}", flush=True)
        else:
            todo.append(j)

    # the runs ----------------------------------------------------------------------------------
    runner = Runner(args)
    interrupted = False
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def on_signal(signum, _frame):
        nonlocal interrupted
        interrupted = True
        print(f"reproduce_paper: signal {signum}: stopping the runs", file=sys.stderr, flush=True)
        runner.stop()

    for s in old:
        signal.signal(s, on_signal)
    t0 = time.perf_counter()
    try:
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            futures = [pool.submit(runner.run, j, i + 1, len(todo)) for i, j in enumerate(todo)]
            while not all(f.done() for f in futures):
                time.sleep(0.2)  # the main thread stays responsive to signals
            for f in futures:
                f.result()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    timing["runs"] = time.perf_counter() - t0
    timing["git_after_runs"] = _git_state()
    if interrupted:
        print("reproduce_paper: interrupted; no report written", file=sys.stderr)
        return 130

    # read --------------------------------------------------------------------------------------
    from dmp_executor.task import load_task
    from pi2_learner.analysis import (RecordingError, load_run, plot_costs, plot_exploration, plot_trajectory,
                                      summary, to_csv)

    problems: list[str] = []
    for j in jobs:
        if j.status == "failed" and j.info.get("exit_code") == 0:
            problems.append(f"{j.key[0]} {j.variant}: every attempt ({1 + len(j.info.get('earlier_attempts') or [])}) "
                            f"ended normally but left an incomplete recording — {j.info.get('recording_problem')}; "
                            "it is analysed as far as it goes")
        elif j.status in ("failed", "interrupted"):
            tail = j.log.read_text(errors="replace").strip().splitlines()[-3:] if j.log.exists() else []
            problems.append(f"{j.key[0]} {j.variant}: run {j.status} (exit {j.info.get('exit_code')}); "
                            f"log {_rel(j.log)}: {' / '.join(tail)}")
    for j in jobs:
        for k, a in enumerate(j.info.get("earlier_attempts") or [], 1):
            problems.append(f"{j.key[0]} {j.variant}: attempt {k} ended normally (exit {a['exit_code']}, "
                            f"{a['wall_time']:.0f} s) but its recording was incomplete — {a['recording_problem']} "
                            f"— so it was run again (kept as {_rel(j.runs_dir / a['kept_as'])}).")
    t0 = time.perf_counter()
    runs = {}
    read_time = {}
    for j in jobs:
        if not j.mcap.exists():
            problems.append(f"{j.key[0]} {j.variant}: no recording")
            continue
        t1 = time.perf_counter()
        try:
            r = load_run(j.mcap)
        except RecordingError as exc:
            problems.append(f"{j.key[0]} {j.variant}: {exc}")
            continue
        read_time[j.key] = time.perf_counter() - t1
        runs[j.key] = r
        for n in r.notes:
            problems.append(f"{j.mcap.name}: {n}")
        print(f"read {j.mcap.name}: {_size(j.mcap.stat().st_size)} in {read_time[j.key]:.1f} s", flush=True)
    timing["load"] = time.perf_counter() - t0

    # verify ------------------------------------------------------------------------------------
    t0 = time.perf_counter()
    if args.verify == "none":
        check = []
    elif args.verify == "all":
        check = list(runs)
    elif args.verify == "fast":
        check = [k for k in runs if k[1] != "pi2"]
    else:
        check = [tuple(x.split(":", 1)) for x in args.verify.split(",")]
        check = [k for k in check if k in runs]
    verify: dict[tuple[str, str], dict] = {}
    task_of = {j.key: j.task for j in jobs}
    for k in check:
        r = runs[k]
        if not r.complete:
            continue
        res = _in_process(task_of[k], k[1], args.updates, args.seed)
        verify[k] = _compare(r, res)
        print(f"in-process {k[0]} {k[1]} ({res.wall_time:.1f} s): "
              f"{'bit-identical' if verify[k]['identical'] else 'DIFFERENT'}", flush=True)
        if not verify[k]["identical"]:
            problems.append(f"{k[0]} {k[1]}: the pipeline's recording differs from the in-process run")
    timing["verify"] = time.perf_counter() - t0

    # tables and figures ------------------------------------------------------------------------
    t0 = time.perf_counter()
    keys = [j.key for j in jobs if j.key in runs]
    srows = summary([runs[k] for k in keys])
    opt_cons = {t: _optimum_constraints(load_task(_task_file(task_of[(t, v)]))) for t, v in keys}
    rows: dict[tuple[str, str], dict] = {}
    run_rows = []
    for k, s in zip(keys, srows):
        j = next(x for x in jobs if x.key == k)
        row = dict(s)
        row.update(recording_bytes=j.mcap.stat().st_size, read_time=read_time[k],
                   run_wall_time=j.info.get("wall_time"), learner_loop_time=j.info.get("learner_loop_time"),
                   run_started_at=j.info.get("started_at"), domain_id=j.info.get("domain_id"),
                   reused=j.status == "reused",
                   rises=_rises(runs[k].costs, 10), rebound=_rebound(runs[k].costs),
                   best_over_optimum=float(runs[k].costs.min() / runs[k].optimum),
                   best_at=int(runs[k].iterations[int(np.argmin(runs[k].costs))]),
                   final_exploration=float(runs[k].exploration[-1]),
                   eigenvalue_floor=runs[k].config.get("eigenvalue_floor"),
                   identical_to_in_process=verify[k]["identical"] if k in verify else None)
        row["success"] = _success(row, opt_cons[k[0]])
        row["optimum_constraints"] = opt_cons[k[0]]
        rows[k] = row
        run_rows.append(row)
        if row["final_over_optimum"] is None:
            problems.append(f"{k[0]} {k[1]}: no cost recorded")
    csv_cols = ["task", "variant", "seed", "updates", "planned", "complete", "initial_cost", "final_cost", "optimum",
                "final_over_optimum", "converged_at", "decrease_95_at", "settled_1pct_at", "within_5pct_at",
                "within_1pct_at", "via_point_distance", "limit_violation", "extremum_error", "success", "rises",
                "rebound", "recording_bytes", "read_time", "run_wall_time", "learner_loop_time",
                "identical_to_in_process", "run_id", "file"]
    to_csv(run_rows, args.out / "summary.csv", columns=csv_cols)

    figures: dict[str, Any] = {}
    order = {t: i for i, t in enumerate(PAPER_TASKS)}
    ordered = sorted(keys, key=lambda k: (order.get(k[0], 99), k[0]))
    for name, dim, title in (("fig1", "2d", "Figure 1: cost evolution, 2-D discrete and rhythmic trajectories"),
                             ("fig2", "3d", "Figure 2: cost evolution, 3-D discrete and rhythmic trajectories")):
        sel = [runs[k] for k in ordered if k[0].endswith(dim)]
        if sel:
            figures[name] = plot_costs(sel, args.out / f"{name}_costs_{dim}.png",
                                       title=f"{title} (seed {args.seed}, through the ROS 2 pipeline)")
    if runs:
        figures["exploration"] = plot_exploration([runs[k] for k in ordered], args.out / "exploration.png")
    traj = []
    for k in ordered:
        if k[1] == "pibb-cma":
            try:
                traj.append(plot_trajectory(runs[k], args.out / f"trajectory_{k[0]}_pibb-cma.png"))
            except LookupError as exc:
                problems.append(f"{k[0]} pibb-cma: no trajectory plot: {exc}")
    if traj:
        figures["trajectories"] = traj
    for p in [v for f in figures.values() for v in (f if isinstance(f, list) else [f])]:
        _shrink_png(p)
    for p in args.out.glob("*.png"):
        if p.stat().st_size > 300_000:
            problems.append(f"{p.name} is {_size(p.stat().st_size)} (over 300 kB)")

    # history of invocations (to say how long the recordings took when they are reused) ---------
    hist_path = args.runs_dir / "reproduce_paper.history.json"
    try:
        history = json.loads(hist_path.read_text())
    except (OSError, ValueError):
        history = []
    executed = sum(j.status in ("done", "failed") for j in jobs)
    timing["report"] = time.perf_counter() - t0
    timing["ended_at"] = _now()
    timing["load_end"] = _loadavg()
    timing["git_end"] = _git_state()
    if executed and timing["git_after_runs"] != timing["git_start"]:
        problems.append(f"the code changed while the runs were made: {_code(timing['git_start'])} at the start, "
                        f"{_code(timing['git_after_runs'])} after the last run — the runs may not all use the same code")
    timing["total"] = time.perf_counter() - t_start
    entry = {"started_at": timing["started_at"], "ended_at": timing["ended_at"], "total": timing["total"],
             "executed": executed, "reused": sum(j.status == "reused" for j in jobs), "updates": args.updates,
             "seed": args.seed, "command": timing["command"], "git": timing["git_start"],
             "git_after_runs": timing["git_after_runs"],
             **{k: timing[k] for k in ("runs", "load", "verify", "report")}}
    history.append(entry)
    hist_path.write_text(json.dumps(history, indent=1))
    # the invocations that made the recordings now in use
    starts = {j.info.get("started_at") for j in jobs if j.info.get("started_at")}
    making = [h for h in history if h.get("executed") and any(h["started_at"] <= s <= h["ended_at"] for s in starts)]
    report = write_report(args.out, args, jobs, rows, run_rows, figures, verify, timing, problems,
                          making if any(j.status == "reused" for j in jobs) else [])
    print(f"\nwrote {report}, summary.csv and {sum(len(v) if isinstance(v, list) else 1 for v in figures.values())} "
          f"figure(s) to {args.out}; total {timing['total']:.0f} s", flush=True)
    for p in problems:
        print(f"problem: {p}", file=sys.stderr)
    ok = all(j.status in ("done", "reused") for j in jobs) and all(r.complete for r in runs.values()) \
        and all(v["identical"] for v in verify.values()) and len(runs) == len(jobs)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
