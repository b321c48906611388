"""Step 1, the runs through ROS 2: one ``scripts/run_pipeline.py`` process per task × variant.

Each run: recorder, coordinator, executor and learner as separate processes, localhost-only discovery,
the domain id of the job's slot (--domain-base + slot), recorded to ``RUNS_DIR/<task>_<variant>.mcap``
with ``--publish-trajectories none``; its stdout goes to ``<task>_<variant>.log`` and its timing to
``<task>_<variant>.run.json``.  A run that ends normally but leaves an incomplete recording is run
again (--retries); every attempt is kept beside the recording.
"""

from __future__ import annotations

import argparse
import json
import queue
import re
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

from pi2_analysis import RecordingError, load_run

from .common import ROOT, loadavg, now, rel, size, task_name

__all__ = ["Job", "Runner", "make_jobs", "reuse_existing", "run_jobs", "check_recording"]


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
        return task_name(self.task), self.variant


def make_jobs(tasks: list[str], variants: list[str], runs_dir: Path) -> list[Job]:
    jobs = []
    for t in tasks:
        for v in variants:
            stem = f"{task_name(t)}_{v}"
            jobs.append(Job(t, v, runs_dir / f"{stem}.mcap", runs_dir / f"{stem}.log", runs_dir / f"{stem}.run.json"))
    return jobs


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
        return [
            sys.executable,
            str(ROOT / "scripts" / "run_pipeline.py"),
            "--task",
            job.task,
            "--variant",
            job.variant,
            "--updates",
            str(a.updates),
            "--seed",
            str(a.seed),
            "--record",
            str(job.mcap),
            "--publish-trajectories",
            "none",
            "--domain-id",
            str(domain_id),
            "--result",
            str(job.mcap.with_suffix(".result.json")),
            "--progress-every",
            "100",
            "--overwrite",  # the reproduction owns its runs directory: a job run again replaces its files
        ]

    def run(self, job: Job, n: int, total: int) -> Job:
        if self.stopping:
            job.status = "interrupted"
            return job
        domain_id = self.slots.get()
        try:
            attempts = []
            for attempt in range(1, self.args.retries + 2):
                info = self._attempt(job, domain_id, n, total)
                ok, why = check_recording(job.mcap) if info["exit_code"] == 0 else (False, "run failed")
                info["recording_ok"], info["recording_problem"] = ok, why
                if ok or self.stopping or info["exit_code"] != 0 or attempt > self.args.retries:
                    break
                # keep the evidence beside the recording, and run again
                kept = job.mcap.with_name(f"{job.mcap.stem}.attempt{attempt}.mcap")
                job.mcap.replace(kept)
                job.log.replace(job.log.with_name(f"{job.log.stem}.attempt{attempt}.log"))
                info["kept_as"] = kept.name
                attempts.append(info)
                print(
                    f"[{n}/{total}] {job.key[0]} {job.variant}: recording incomplete ({why}); kept as "
                    f"{kept.name}, running again",
                    flush=True,
                )
            info["earlier_attempts"] = attempts
            job.info = info
            code = info["exit_code"]
            job.status = (
                "done"
                if code == 0 and info["recording_ok"]
                else "interrupted"
                if self.stopping or code > 128
                else "failed"
            )
            job.meta.write_text(json.dumps(info, indent=1), encoding="utf-8")
            return job
        finally:
            self.slots.put(domain_id)

    def _attempt(self, job: Job, domain_id: int, n: int, total: int) -> dict[str, Any]:
        cmd = self.command(job, domain_id)
        for p in (job.mcap, job.mcap.with_suffix(".result.json")):
            p.unlink(missing_ok=True)
        info = {
            "task": job.key[0],
            "variant": job.variant,
            "updates": self.args.updates,
            "seed": self.args.seed,
            "domain_id": domain_id,
            "command": shlex.join(cmd),
            "started_at": now(),
            "loadavg_start": loadavg(),
        }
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
        info.update(
            ended_at=now(),
            loadavg_end=loadavg(),
            exit_code=code,
            wall_time=wall,
            learner_loop_time=learner_time(job.log),
            recording_bytes=job.mcap.stat().st_size if job.mcap.exists() else None,
        )
        print(
            f"[{n}/{total}] {job.key[0]} {job.variant}: exit {code} in {wall:.1f} s, learner loop "
            f"{info['learner_loop_time'] or '?'} s, recording {size(info['recording_bytes'])}",
            flush=True,
        )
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


def learner_time(log: Path) -> float | None:
    """The learner's own loop time, from its 'run … done: U updates in X s' line."""
    try:
        text = log.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return None
    m = re.findall(r"done: \d+ updates in ([0-9.]+) s", text)
    return float(m[-1]) if m else None


def check_recording(path: Path) -> tuple[bool, str]:
    """The recording holds the whole run: complete (final evaluation, end 'completed') and nothing
    missing or odd (``RecordedRun.notes``)."""
    if not path.exists():
        return False, "no recording"
    try:
        r = load_run(path)
    except (RecordingError, OSError) as exc:
        return False, str(exc)
    if r.complete and not r.notes:
        return True, ""
    return False, "; ".join(r.notes) or "incomplete"


def _reusable(job: Job, updates: int, seed: int) -> bool:
    """A complete recording of exactly this run (task, variant, updates, seed)."""
    if not job.mcap.exists():
        return False
    try:
        r = load_run(job.mcap)
    except (RecordingError, OSError):
        return False
    return (
        r.complete
        and r.task.name == job.key[0]
        and r.variant == job.variant
        and r.updates_planned == updates
        and r.seed == seed
    )


def reuse_existing(jobs: list[Job], updates: int, seed: int) -> list[Job]:
    """Mark the jobs whose complete recording exists 'reused'; the others are returned, to be run."""
    todo = []
    for j in jobs:
        if _reusable(j, updates, seed):
            j.status = "reused"
            try:
                j.info = json.loads(j.meta.read_text())
            except (OSError, ValueError):
                j.info = {}
            print(f"{j.key[0]} {j.variant}: reusing {j.mcap.name}", flush=True)
        else:
            todo.append(j)
    return todo


def run_jobs(todo: list[Job], args: argparse.Namespace) -> bool:
    """Run ``todo`` (--jobs at once); SIGINT/SIGTERM stop them.  False when interrupted."""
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
    return not interrupted


def run_problems(jobs: list[Job]) -> list[str]:
    """What went wrong with the runs themselves (failed, interrupted, repeated attempts)."""
    problems: list[str] = []
    for j in jobs:
        if j.status == "failed" and j.info.get("exit_code") == 0:
            problems.append(
                f"{j.key[0]} {j.variant}: every attempt ({1 + len(j.info.get('earlier_attempts') or [])}) "
                f"ended normally but left an incomplete recording — {j.info.get('recording_problem')}; "
                "it is analysed as far as it goes"
            )
        elif j.status in ("failed", "interrupted"):
            tail = j.log.read_text(errors="replace").strip().splitlines()[-3:] if j.log.exists() else []
            problems.append(
                f"{j.key[0]} {j.variant}: run {j.status} (exit {j.info.get('exit_code')}); "
                f"log {rel(j.log)}: {' / '.join(tail)}"
            )
    for j in jobs:
        for k, a in enumerate(j.info.get("earlier_attempts") or [], 1):
            problems.append(
                f"{j.key[0]} {j.variant}: attempt {k} ended normally (exit {a['exit_code']}, "
                f"{a['wall_time']:.0f} s) but its recording was incomplete — {a['recording_problem']} "
                f"— so it was run again (kept as {rel(j.runs_dir / a['kept_as'])})."
            )
    return problems
