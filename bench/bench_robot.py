#!/usr/bin/env python3
"""Learning on simulated arms through ROS 2 (run_pipeline.py --robot sim, as fast as the arms can).

1. rollouts/s on one arm, the 1 s 3-DOF task (discrete_3d, K = 100): target >= 50 rollouts/s;
2. the same with 2 arms (speed-up), and on 1 arm through the FollowJointTrajectory action instead of
   the topic (the ratio, and whether the costs are the same bit for bit);
3. a paper task learned on the arm (discrete_2d, 100 updates, K = 100): wall time, the measured
   final cost, and its ratio to the kinematic optimum J* (dmp_executor.optimum).
4. ``--preset robot``: discrete_2d learned on the arm with run_pipeline's ``--preset robot`` (few
   rollouts per update, reuse), against 3.'s K = 100 run: the rollouts (u·K + 1) and the robot time
   until the measured cost is within 1 % of the best cost 3. measured, the robot time as the robot
   executor measures it on the simulated arm's clock (the arm's exact reset takes none; a real robot
   adds its reset to every rollout).  ``--preset-only`` runs 4. alone, reading 3. from
   bench/results/robot.json (and running it again for its robot time: same costs bit for bit), and
   writes robot_preset.{json,md}.

    python bench/bench_robot.py [--updates-speed 10] [--updates-learn 100] [--paths-only]
    nice -n 10 python bench/bench_robot.py --preset-only [--updates-preset 400]

Writes bench/results/robot.json and robot.md (robot_preset.json and .md for 4.; --paths-only: the
action/topic comparison alone, to robot_paths.json and robot_paths.md).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src" / "dmp_executor"))
from dmp_executor.optimum import exact_optimum  # noqa: E402
from dmp_executor.task import load_task  # noqa: E402
from pi2_learner.machine import machine_line, report_header  # noqa: E402


def run(
    task: str, updates: int, robots: int, k: int = 100, preset: str | None = None, command_path: str = "topic"
) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        res = Path(tmp) / "r.json"
        t0 = time.monotonic()
        p = subprocess.run(
            [
                sys.executable,
                str(ROOT / "scripts" / "run_pipeline.py"),
                "--task",
                task,
                "--robot",
                "sim",
                "--robots",
                str(robots),
                "--updates",
                str(updates),
                *(["--preset", preset] if preset else ["-p", f"n_rollouts:={k}"]),
                "--no-record",
                "--publish-trajectories",
                "none",
                "--result",
                str(res),
                "--robot-param",
                f"command_path:={command_path}",
            ],
            capture_output=True,
            text=True,
        )
        wall = time.monotonic() - t0
        if p.returncode != 0:
            raise SystemExit(p.stdout[-3000:] + p.stderr[-3000:])
        r = json.loads(res.read_text())["runs"][0]
    n = updates * k + 1
    return {
        "task": task,
        "command_path": command_path,
        "robots": robots,
        "updates": updates,
        "K": k,
        "rollouts": n,
        "learning_s": r["wall_time"],
        "command_s": wall,
        "rollouts_per_s": n / r["wall_time"],
        "initial_cost": r["costs"][0],
        "final_cost": r["costs"][-1],
        "costs": r["costs"],
        "robot_time": r.get("robot_time"),
        "cumulative_robot_time": r.get("cumulative_robot_time"),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates-speed", type=int, default=10)
    ap.add_argument("--updates-learn", type=int, default=100)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    ap.add_argument("--paths-only", action="store_true", help="only the action/topic comparison on one arm")
    ap.add_argument("--preset-only", action="store_true", help="only 4.: --preset robot against robot.json's run")
    ap.add_argument("--updates-preset", type=int, default=400)
    args = ap.parse_args()
    if args.preset_only:
        return preset_run(args)
    load_before = os.getloadavg()
    one = run("discrete_3d", args.updates_speed, 1)
    action = run("discrete_3d", args.updates_speed, 1, command_path="action")
    paths = {
        "one_arm_action": action,
        "action_over_topic": action["rollouts_per_s"] / one["rollouts_per_s"],
        "action_same_costs": action["costs"] == one["costs"],
    }
    paths_md = [
        f"| discrete_3d, 1 arm, through the action | {action['rollouts']} | {action['learning_s']:.2f} | "
        f"{action['rollouts_per_s']:.1f} | {paths['action_over_topic']:.2f}x |",
        "",
        f"Through the action and through the topic, same costs bit for bit: {paths['action_same_costs']}.",
    ]
    if args.paths_only:
        load = [round(x, 2) for x in load_before + os.getloadavg()]
        out = {"machine": machine_line(), "load_average_before_after": load, "one_arm": one, **paths}
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "robot_paths.json").write_text(json.dumps(out, indent=1))
        md = [
            "# bench_robot --paths-only",
            "",
            out["machine"],
            "",
            f"Load average (1, 5, 15 min) before: {load[:3]}, after: {load[3:]}.",
            "",
            "| configuration | rollouts | learning (s) | rollouts/s | vs the topic |",
            "|---|---:|---:|---:|---:|",
            f"| discrete_3d, 1 arm, K = 100, {args.updates_speed} updates, through the topic | {one['rollouts']} | "
            f"{one['learning_s']:.2f} | {one['rollouts_per_s']:.1f} | 1.00x |",
            *paths_md,
        ]
        (args.out / "robot_paths.md").write_text("\n".join(md) + "\n")
        print("\n".join(md))
        return 0
    two = run("discrete_3d", args.updates_speed, 2)
    learn = run("discrete_2d", args.updates_learn, 1)
    jstar = exact_optimum(load_task(ROOT / "config" / "discrete_2d.yaml")).cost
    learn["kinematic_J*"] = jstar
    learn["final_over_J*"] = learn["final_cost"] / jstar
    same = one["costs"] == two["costs"]
    load = [round(x, 2) for x in load_before + os.getloadavg()]
    out = {
        "machine": machine_line(),
        "load_average_before_after": load,
        "one_arm": one,
        "two_arms": two,
        "speedup_two_arms": two["rollouts_per_s"] / one["rollouts_per_s"],
        "two_arms_same_costs": same,
        **paths,
        "learned": learn,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "robot.json").write_text(json.dumps(out, indent=1))
    md = [
        *report_header("bench_robot", out["machine"], load),
        "| configuration | rollouts | learning (s) | rollouts/s | speed-up |",
        "|---|---:|---:|---:|---:|",
        f"| discrete_3d, 1 arm, K = 100, {args.updates_speed} updates | {one['rollouts']} | "
        f"{one['learning_s']:.2f} | "
        f"{one['rollouts_per_s']:.1f} | 1.00x |",
        f"| discrete_3d, 2 arms | {two['rollouts']} | {two['learning_s']:.2f} | {two['rollouts_per_s']:.1f} | "
        f"{out['speedup_two_arms']:.2f}x |",
        *paths_md[:1],
        "",
        paths_md[-1],
        "",
        f"1 and 2 arms, same costs bit for bit: {same}.",
        "",
        f"discrete_2d learned on 1 arm, {args.updates_learn} updates, K = 100: {learn['learning_s']:.1f} s learning "
        f"({learn['command_s']:.1f} s whole command), measured cost {learn['initial_cost']:.4g} -> "
        f"{learn['final_cost']:.4g}; kinematic J* {jstar:.4g}; final / J* = {learn['final_over_J*']:.3f}.",
    ]
    (args.out / "robot.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


def _within(costs: list[float], target: float) -> int | None:
    return next((u for u, c in enumerate(costs) if c <= target), None)


def preset_run(args) -> int:
    """4.: the robot preset on the arm against the K = 100 run recorded in robot.json (run again here
    for its measured robot time; the simulator is deterministic, so its costs must equal robot.json's)."""
    from pi2_learner.presets import PRESETS

    recorded = json.loads((args.out / "robot.json").read_text())["learned"]
    best = min(recorded["costs"])
    target = 1.01 * best
    load_before = os.getloadavg()
    long = run("discrete_2d", recorded["updates"], 1, k=recorded["K"])
    same = long["costs"] == recorded["costs"]
    k = PRESETS["robot"]["n_rollouts"]
    mine = run("discrete_2d", args.updates_preset, 1, k=k, preset="robot")
    rows = []
    for name, r in ((f"paper, K = {recorded['K']}", long), (f"--preset robot {PRESETS['robot']}", mine)):
        u = _within(r["costs"], target)
        n = None if u is None else u * r["K"] + 1
        curve = r["cumulative_robot_time"]
        rows.append(
            {
                "configuration": name,
                "updates": u,
                "rollouts": n,
                "robot_s": None if u is None else curve[u],
                "robot_s_per_rollout": r["robot_time"] / r["rollouts"],
                "final_cost": r["costs"][-1],
                "learning_s": r["learning_s"],
                "rollouts_per_s": r["rollouts_per_s"],
            }
        )
    load = [round(x, 2) for x in load_before + os.getloadavg()]
    out = {
        "machine": machine_line(),
        "load_average_before_after": load,
        "target": target,
        "long_run_costs_equal_robot_json": same,
        "rows": rows,
    }
    (args.out / "robot_preset.json").write_text(json.dumps({**out, "preset_run": mine, "long_run": long}, indent=1))

    def f(x, spec):
        return "-" if x is None else format(x, spec)

    md = [
        "# bench_robot --preset-only",
        "",
        out["machine"],
        "",
        f"Load average before: {load[:3]}, after: {load[3:]}. discrete_2d on one simulated arm; target: within 1 % "
        f"of the best measured cost of the K = 100 run in robot.json ({best:.6g}), i.e. ≤ {target:.6g}; that run "
        f"again here: its costs {'equal' if same else 'DIFFER FROM'} robot.json's bit for bit. Robot time: measured "
        "by the robot executor on the simulated arm's clock (reset + movement of every rollout, the result "
        "file's cumulative_robot_time; the simulator's exact reset takes none, a real robot adds its own).",
        "",
        "| configuration | updates to target | rollouts to target | simulated robot time to target | "
        "robot time per rollout | final measured cost | wall time of the run (s) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        md.append(
            f"| {r['configuration']} | {f(r['updates'], 'd')} | {f(r['rollouts'], ',')} | "
            f"{f(r['robot_s'] and r['robot_s'] / 60, '.1f')} min | {r['robot_s_per_rollout']:.3f} s | "
            f"{r['final_cost']:.6g} | {r['learning_s']:.1f} |"
        )
    (args.out / "robot_preset.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
