#!/usr/bin/env python3
"""Forward kinematics for task-space costs: costing one update of K = 100 rollouts × N = 100 steps of
the 7-DOF arm (sim_robot/models/arm_7dof.xml) in process, target ≤ 20 ms.

Times (median CPU time of repeats, one process): the whole cost ``terms`` with every task-space term on
(hand goal, via-point, a sphere the hand, two link frames and 3 points on each link avoid, the speed
bound) and the joint-space smoothness/control terms; the kinematics alone (positions; positions and
velocities); and the baseline, MuJoCo's own ``mj_kinematics`` once per configuration (10⁴ calls, the
hand's ``site_xpos`` read each time), with the ratio baseline / vectorised.

    python bench/bench_kinematics.py [--repeats 30]

Writes bench/results/kinematics.json and kinematics.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
from dmp_executor.cost_plugins import validated_params
from dmp_executor.discrete_dmp import DiscreteDmp
from dmp_executor.joint_limits import JointLimits
from dmp_executor.transformation_system import Rollouts
from dmp_executor.weighted_terms import WeightedTerms
from pi2_learner.machine import machine_line, report_header
from robot_model.kinematics import ForwardKinematics

K, N, J = 100, 100, 7
JOINTS = tuple(f"joint_{i}" for i in range(1, J + 1))
TERMS = dict(
    acceleration_weight=1000.0,
    control_weight=1.0,
    hand_frame="hand",
    hand_goal_weight=1e6,
    hand_goal=[0.45, 0.25, 0.45],
    hand_via_weight=1e6,
    hand_via_point=[0.35, -0.15, 0.6],
    hand_via_time=0.5,
    obstacle_weight=1e8,
    obstacle_center=[0.45, 0.05, 0.55],
    obstacle_radius=0.08,
    obstacle_margin=0.05,
    obstacle_frames="link_4, link_6",
    obstacle_link_points=3,
    hand_speed_weight=1e4,
    hand_speed_max=2.0,
)


def timed(fn, repeats: int) -> float:
    """Median CPU time of fn() in ms (after one warm-up call): the process's own time, so that the
    other work on a shared machine counts less than in wall time (all of it is one thread)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return 1e3 * statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args()
    load_before = os.getloadavg()
    model = mujoco.MjModel.from_xml_path(str(ROOT / "src" / "sim_robot" / "sim_robot" / "models" / "arm_7dof.xml"))
    dmp = DiscreteDmp(start=np.zeros(J), goal=np.full(J, 0.5), n_kernels=10, n_steps=N, duration=1.0)
    context = SimpleNamespace(
        kind="discrete",
        dmp=dmp,
        joint_names=JOINTS,
        limits=JointLimits.from_fields(J, {}),
        fields={},
        n_dofs=J,
        times=dmp.times,
        robot=SimpleNamespace(model=model, joint_names=JOINTS),
    )
    cost = WeightedTerms(context, **validated_params("terms", WeightedTerms, TERMS))
    rng = np.random.default_rng(0)
    rollouts = Rollouts(*(rng.uniform(-1, 1, (K, N, J)) for _ in range(3)))
    theta = rng.normal(size=(K, J * 10))
    fk = ForwardKinematics(model, JOINTS, ["hand"])
    q, qd = rollouts.positions, rollouts.velocities

    data = mujoco.MjData(model)
    flat = q.reshape(-1, J)
    site = model.site("hand").id

    def per_configuration():
        out = np.empty((flat.shape[0], 3))
        for i, row in enumerate(flat):
            data.qpos[:J] = row
            mujoco.mj_kinematics(model, data)
            out[i] = data.site_xpos[site]
        return out

    np.testing.assert_allclose(per_configuration(), fk.positions(q).reshape(-1, 3), rtol=0, atol=1e-9)
    t_cost = timed(lambda: cost(rollouts, theta), args.repeats)
    t_joint = timed(
        lambda: WeightedTerms(
            context, **validated_params("terms", WeightedTerms, {"acceleration_weight": 1000.0})
        ).__call__(rollouts, theta),
        args.repeats,
    )
    t_pos = timed(lambda: fk.positions(q), args.repeats)
    t_posvel = timed(lambda: fk.positions_and_velocities(q, qd), args.repeats)
    t_mujoco = timed(per_configuration, max(3, args.repeats // 10))
    load = [round(x, 2) for x in load_before + os.getloadavg()]
    out = {
        "machine": machine_line(),
        "load_average_before_after": load,
        "K": K,
        "N": N,
        "J": J,
        "cost_terms_all_task_space_ms": t_cost,
        "cost_terms_joint_space_only_ms": t_joint,
        "fk_positions_ms": t_pos,
        "fk_positions_and_velocities_ms": t_posvel,
        "mujoco_per_configuration_ms": t_mujoco,
        "speedup_positions_vs_mujoco": t_mujoco / t_pos,
        "program_operations": len(fk._positions_tape.program),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "kinematics.json").write_text(json.dumps(out, indent=1))
    md = [
        *report_header("bench_kinematics", out["machine"], load),
        f"One update of K = {K} rollouts × N = {N} steps of the {J}-DOF arm (arm_7dof.xml), median CPU time of "
        f"{args.repeats} in one process:",
        "",
        "| what | ms |",
        "|---|---:|",
        f"| cost `terms`, every task-space term on (target ≤ 20 ms) | {t_cost:.2f} |",
        f"| cost `terms`, joint-space smoothness and control only | {t_joint:.2f} |",
        f"| forward kinematics: hand positions | {t_pos:.2f} |",
        f"| forward kinematics: hand positions and velocities | {t_posvel:.2f} |",
        f"| baseline: MuJoCo mj_kinematics once per configuration ({K * N} calls) | {t_mujoco:.1f} |",
        "",
        f"Vectorised positions: {out['speedup_positions_vs_mujoco']:.1f}x the per-configuration baseline "
        f"({out['program_operations']} elementwise array operations per call; agree to 1e-9 m).",
    ]
    (args.out / "kinematics.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
