#!/usr/bin/env python3
"""The 7-DOF example on the simulated arm through ROS 2 (run_pipeline.py --robot sim, as fast as it goes).

1. rollouts/s on one arm against the number of joints: discrete_2d (arm_2dof), discrete_3d
   (arm_3dof), reach_around_7d (arm_7dof), K = 100, a few updates each (1 s movements, 2 ms
   physics steps, 100 Hz joint states); target >= 40 rollouts/s on the 7-DOF arm; and the CPU
   time all processes spend per rollout (less sensitive than wall time to other work on the machine);
2. the example learned on the arm (config/reach_around_7d.yaml, PI^BB-CMA, K = 20, recorded): wall
   time, the measured cost against the same θ's in-process (kinematic) cost at the first and the
   last update, the hand's clearance from the obstacle and its distances to the via-point and goal
   (executed), and the picture of the hand's path (docs/own_task/reach_around_7d_hand_path.png).

    python bench/bench_robot_7dof.py [--updates-speed 3] [--updates-learn 30]

Writes bench/results/robot_7dof.json and robot_7dof.md (robot_7dof_<path>.* with --command-path topic or action).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dmp_executor.task import load_task
from pi2_analysis import load_run, plot_hand_path
from pi2_learner.machine import machine_line, report_header

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "config" / "reach_around_7d.yaml"
BY_JOINTS = (("discrete_2d", 2), ("discrete_3d", 3), (str(EXAMPLE), 7))


def run(task: str, updates: int, k: int, record: Path | None = None, seed: int = 1, path: str = "auto") -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        res = Path(tmp) / "r.json"
        cmd = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py"), "--task", task, "--robot", "sim"]
        cmd += ["--updates", str(updates), "-p", f"n_rollouts:={k}", "--seed", str(seed), "--result", str(res)]
        cmd += ["--record", str(record)] if record else ["--no-record", "--publish-trajectories", "none"]
        cmd += ["--robot-param", f"command_path:={path}"]
        t0, ru0 = time.monotonic(), resource.getrusage(resource.RUSAGE_CHILDREN)
        p = subprocess.run(cmd, capture_output=True, text=True)
        wall, ru1 = time.monotonic() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
        if p.returncode != 0:
            raise SystemExit(p.stdout[-3000:] + p.stderr[-3000:])
        r = json.loads(res.read_text())["runs"][0]
    n = updates * k + 1
    return {
        "task": Path(task).stem,
        "updates": updates,
        "K": k,
        "rollouts": n,
        "learning_s": r["wall_time"],
        "command_s": wall,
        "cpu_s": (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime),  # every process of the run
        "rollouts_per_s": n / r["wall_time"],
        "costs": r["costs"],
        "final_theta": r["final_theta"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates-speed", type=int, default=3)
    ap.add_argument("--updates-learn", type=int, default=30)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument(
        "--command-path",
        choices=("auto", "action", "topic"),
        default="auto",
        help="the robot executor's command_path (auto: the action, which the simulated arm serves)",
    )
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "own_task" / "reach_around_7d_hand_path.png")
    args = ap.parse_args()
    load_before = os.getloadavg()
    speed = []
    for task, joints in BY_JOINTS:
        short = run(task, 1, 100, path=args.command_path)  # the start-up's CPU time cancels in the difference
        r = run(task, args.updates_speed, 100, path=args.command_path)
        r["joints"] = joints
        r["cpu_ms_per_rollout"] = 1e3 * (r["cpu_s"] - short["cpu_s"]) / (r["rollouts"] - short["rollouts"])
        speed.append(r)
        print(f"{r['task']}: {joints} joints, {r['rollouts_per_s']:.1f} rollouts/s", flush=True)
    task = load_task(EXAMPLE)
    with tempfile.TemporaryDirectory() as tmp:
        rec = Path(tmp) / "arm7.mcap"
        learn = run(str(EXAMPLE), args.updates_learn, 20, record=rec, path=args.command_path)
        recorded = load_run(rec)
        executed = recorded.executed_trajectory(args.updates_learn)
        plot_hand_path(recorded, args.figure)
    first = task.evaluate(np.zeros((1, task.n_params)))[1].sum()
    last = task.evaluate(np.array(learn["final_theta"])[None])[1].sum()
    report = task.constraint_report(executed.positions)
    planned = task.constraint_report(task.dmp.rollouts(np.array(learn["final_theta"])).positions[0])
    load = [round(x, 2) for x in load_before + os.getloadavg()]
    out = {
        "machine": machine_line(),
        "command_path": args.command_path,
        "load_average_before_after": load,
        "by_joints": [{k: v for k, v in r.items() if k not in ("costs", "final_theta")} for r in speed],
        "learned": {k: v for k, v in learn.items() if k != "final_theta"},
        "kinematic_first": first,
        "kinematic_last": last,
        "executed_report": report,
        "planned_report": planned,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "robot_7dof" if args.command_path == "auto" else f"robot_7dof_{args.command_path}"
    (args.out / f"{stem}.json").write_text(json.dumps(out, indent=1))
    c = learn["costs"]
    md = [
        *report_header("bench_robot_7dof", out["machine"], load),
        f"Rollouts per second on one simulated arm (K = 100, {args.updates_speed} updates, 1 s movements, 2 ms steps, "
        f"100 Hz joint states; command_path {args.command_path}):",
        "",
        "| task | joints | rollouts | learning (s) | rollouts/s | CPU ms per rollout (all processes) |",
        "|---|---:|---:|---:|---:|---:|",
        *[
            f"| {r['task']} | {r['joints']} | {r['rollouts']} | {r['learning_s']:.1f} | {r['rollouts_per_s']:.1f} "
            f"| {r['cpu_ms_per_rollout']:.1f} |"
            for r in speed
        ],
        "",
        "CPU per rollout: the CPU time of every process of the run (simulator, robot executor, coordinator, "
        f"learner) over {args.updates_speed} updates less that over 1 update, per extra rollout.",
        "",
        f"reach_around_7d learned on the arm, PI^BB-CMA, K = 20, {args.updates_learn} updates: "
        f"{learn['learning_s']:.1f} s learning ({learn['command_s']:.1f} s whole command, "
        f"{learn['rollouts_per_s']:.1f} rollouts/s recorded); measured cost {c[0]:.4g} -> {c[-1]:.4g} "
        f"({c[0] / c[-1]:.1f}x); the same θ in process (kinematic): {first:.4g} -> {last:.4g} "
        f"(measured / kinematic {c[0] / first:.3f} and {c[-1] / last:.3f}).",
        "",
        f"Executed final movement: obstacle clearance {report['obstacle_clearance'] * 100:.1f} cm "
        f"(planned {planned['obstacle_clearance'] * 100:.1f} cm), via-point distance "
        f"{report['hand_via_distance'] * 100:.1f} cm, goal distance {report['hand_goal_distance'] * 100:.2f} cm, "
        f"hand peak speed {report['hand_peak_speed']:.2f} m/s.",
    ]
    (args.out / f"{stem}.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
