"""Shared helpers of the ROS 2 pipeline tests (test_pipeline_costs, test_pipeline_startup,
test_pipeline_faults, and the learners' own): the launcher's and the spy's command lines, ``run`` (the
launcher to its end, never recording into runs/), ``alive`` (the processes still running under a
test's namespace) and ``through_ros_and_in_process`` (one run both ways)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from conftest import run_launcher

from dmp_executor.task import load_task
from pi2_learner.experiment import run_experiment

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
SPY = [sys.executable, str(ROOT / "test" / "tools" / "ros_spy.py")]


def alive(marker: str) -> list[str]:
    """Processes whose command line contains ``marker`` (a namespace unique to the test)."""
    out = subprocess.run(["pgrep", "-af", marker], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if "pgrep" not in line and str(os.getpid()) != line.split()[0]]


def run(args, env, timeout=120):
    """``scripts/run_pipeline.py args`` to its end (conftest.run_launcher); --no-record unless the
    arguments say how to record."""
    if "--record" not in args and "--no-record" not in args:  # the default is runs/…: tests write to tmp only
        args = [*args, "--no-record"]
    return run_launcher(RUN + args, env, timeout)


def through_ros_and_in_process(variant, options, *, env, result, updates, seed, extra=(), task="discrete_2d"):
    """``variant`` with learner ``options`` (-p NAME:=VALUE) for ``updates`` updates of ``task`` through
    run_pipeline.py (its result file ``result``; ``extra``: more arguments) and in process
    (run_experiment, λ_init 100, the task files'): (the pipeline's result run, the in-process result)."""
    args = ["--task", task, "--variant", variant, "--updates", str(updates), "--seed", str(seed)]
    for name, value in options.items():
        args += ["-p", f"{name}:={str(value).lower() if isinstance(value, bool) else value}"]
    p = run([*args, *extra, "--result", str(result)], env)
    assert p.returncode == 0, p.stdout + p.stderr
    ref = run_experiment(
        load_task(ROOT / "config" / f"{task}.yaml"),
        variant,
        seed=seed,
        updates=updates,
        lambda_init=100.0,
        with_optimum=False,
        **options,
    )
    return json.loads(Path(result).read_text())["runs"][0], ref
