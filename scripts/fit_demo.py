#!/usr/bin/env python3
"""Fit a DMP to a demonstration and write a task file whose theta_init is the fit, ready for
``run_pipeline.py --task`` and ``run_experiment.py --task`` (dmp_executor/demo_fit.py says how).

    python scripts/fit_demo.py demo.csv --out config/mine.yaml                      # discrete, D = 10
    python scripts/fit_demo.py wave.csv --kind rhythmic --period 0.5 --out config/wave.yaml
    python scripts/fit_demo.py config/demos/reach_demo.csv --like config/reach_around_2d.yaml \
        --cost-param control_weight:=0.0 --out config/reach_around_2d_demo.yaml
    python scripts/fit_demo.py robot.mcap --topic /joint_states --joints shoulder elbow --out config/mine.yaml
    python scripts/fit_demo.py runs/last.mcap --topic learned_trajectory --like runs/last.mcap --out config/next.yaml

--like FILE keeps a task (a task file, or the task of a recording's pi2_run metadata): its cost,
start, goal or baseline and times; only θ is fitted.  The fit error (RMS and maximum per joint,
relative to the joint's amplitude) is printed and stored in the task (task.demo_*), so it goes
into the recording of every run from the file.  Exit 2 on a bad demonstration or option.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
for pkg in ("dmp_executor", "pi2_msgs_py", "pi2_learner"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

import yaml  # noqa: E402

from dmp_executor.demo_fit import METHODS, fit_discrete, fit_rhythmic, fit_to_task, fitted_task_fields  # noqa: E402
from dmp_executor.demonstration import DemoError, read_demonstration  # noqa: E402
from dmp_executor.discrete_dmp import DEFAULT_FORCING_SCALING, FORCING_SCALINGS  # noqa: E402
from dmp_executor.task import Task, TaskError, read_params_file  # noqa: E402
from pi2_learner.variants import DEFAULT_LAMBDA_INIT, learner_settings  # noqa: E402


def recorded_task(path: Path) -> tuple[dict, dict]:
    """(task params, learner config) of a recording's pi2_run metadata."""
    from mcap.reader import make_reader

    found = None
    with open(path, "rb") as f:
        for rec in make_reader(f).iter_metadata():  # the last pi2_run record with a config counts
            if rec.name == "pi2_run":
                config = json.loads(rec.metadata.get("config") or "null")
                if isinstance(config, dict) and config.get("task"):
                    found = (dict(config["task"]), config)
    if found:
        return found
    raise TaskError(f"{path}: no pi2_run metadata with a task (not a recording of this project?)")


def base_task(like: str) -> tuple[dict, dict]:
    """(task params, learner params) of --like: a task file or a recording."""
    p = Path(like)
    if p.suffix == ".mcap" or p.is_dir():
        task, config = recorded_task(p if p.suffix == ".mcap" else sorted(p.glob("*.mcap"))[0])
        return task, {k: config[k] for k in ("lambda_init",) if config.get(k) is not None}
    flat = read_params_file(p)
    return {k: v for k, v in flat.items() if k.startswith("task.")}, learner_settings(p)


def nested(fields: dict) -> dict:
    """task fields with cost_params.* as a mapping (the params-file layout)."""
    out: dict = {}
    for k, v in fields.items():
        if k.startswith("cost_params."):
            out.setdefault("cost_params", {})[k.split(".", 1)[1]] = v
        elif v is not None:
            out[k] = v
    return out


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("demo", help="a CSV (time,<joint>,…) or an MCAP file / rosbag2 directory (with --topic)")
    ap.add_argument("--topic", help="the topic of sensor_msgs/JointState or trajectory_msgs/JointTrajectory")
    ap.add_argument("--joints", nargs="+", help="the joints to fit, by name, in this order (default: all)")
    ap.add_argument("--message", type=int, default=-1, help="which JointTrajectory message (default -1, the last)")
    ap.add_argument("--kind", choices=("discrete", "rhythmic"), default="discrete")
    ap.add_argument("--kernels", type=int, default=None, help="D, kernels per joint (default 10, or --like's)")
    ap.add_argument("--steps", type=int, default=100, help="N, the DMP's time steps (default 100)")
    ap.add_argument("--start", type=float, nargs="+", help="discrete: y0 when the demonstration has no sample at t=0")
    ap.add_argument("--goal", type=float, nargs="+", help="discrete: g (default: the last position)")
    ap.add_argument("--period", type=float, help="rhythmic: the period in s (default: the dominant one)")
    ap.add_argument("--baseline", type=float, nargs="+", help="rhythmic: g (default: the mean position)")
    ap.add_argument(
        "--time-origin",
        type=float,
        default=None,
        help="t = 0 of the movement in the demonstration's clock (default: its first sample; "
        "0 for a JointTrajectory, whose times are time_from_start)",
    )
    ap.add_argument(
        "--method",
        choices=METHODS,
        default="forcing",
        help="forcing: least squares on the forcing term (default); trajectory: on the positions",
    )
    ap.add_argument("--regularisation", type=float, default=0.0, help="ridge λ on ‖θ_j‖² (default 0)")
    ap.add_argument(
        "--forcing-scaling",
        choices=tuple(FORCING_SCALINGS),
        default=DEFAULT_FORCING_SCALING,
        help="discrete without --like: how the forcing is scaled (task.forcing_scaling; pastor2009 fits "
        "joints that end where they start; default %(default)s)",
    )
    ap.add_argument("--like", help="keep this task (a task file or a recording): fit θ only")
    ap.add_argument(
        "--cost-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="set task.cost_params.NAME in the file written (a YAML value; repeatable)",
    )
    ap.add_argument("--name", help="task name (default: the output file's stem)")
    ap.add_argument("--lambda-init", type=float, default=None, help="λ_init written beside the task (default 100)")
    ap.add_argument("--out", required=True, help="the task file to write")
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        demo = read_demonstration(args.demo, topic=args.topic, joints=args.joints, message=args.message)
        origin = args.time_origin  # None: the demonstration's (0 for a JointTrajectory, else its first sample)
        learner = {}
        if args.like:
            base, learner = base_task(args.like)
            fit = fit_to_task(
                demo,
                base,
                n_kernels=args.kernels,
                time_origin=origin,
                regularisation=args.regularisation,
                method=args.method,
            )
        else:
            base = None
            common = dict(
                n_kernels=args.kernels or 10,
                n_steps=args.steps,
                time_origin=origin,
                regularisation=args.regularisation,
                method=args.method,
            )
            if args.kind == "discrete":
                fit = fit_discrete(
                    demo, start=args.start, goal=args.goal, forcing_scaling=args.forcing_scaling, **common
                )
            else:
                fit = fit_rhythmic(demo, period=args.period, baseline=args.baseline, **common)
        fields = fitted_task_fields(fit, base, name=args.name or (None if base else Path(args.out).stem))
        for item in args.cost_param:
            key, sep, value = item.partition(":=")
            if not sep or not key:
                raise ValueError(f"--cost-param must be NAME:=VALUE, got {item!r}")
            fields[f"cost_params.{key}"] = yaml.safe_load(value)
        task = Task.from_params({f"task.{k}": v for k, v in fields.items()})  # the file must load
    except (DemoError, TaskError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    import numpy as np

    params = {
        "task": nested(task.params | {k: v for k, v in fields.items() if k.startswith("demo_")}),
        "lambda_init": float(args.lambda_init or learner.get("lambda_init", DEFAULT_LAMBDA_INIT)),
        "theta_init": [float(x) for x in fit.theta],
    }
    for k in ("eigenvalue_floor", "eigenvalue_floor_relative", "h", "decay"):
        if k in learner:
            params[k] = learner[k]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    head = (
        f"# Task fitted by scripts/fit_demo.py to {fit.source} ({fit.kind} DMP, D = {fit.dmp.n_kernels}, "
        f"method {args.method}).\n# Fit error relative to each joint's amplitude: RMS "
        f"{', '.join(f'{x:.3g}' for x in fit.rms_error)}; max {', '.join(f'{x:.3g}' for x in fit.max_error)}.\n"
    )
    out.write_text(head + yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=False, width=110))
    print(fit.report())
    _, c = task.evaluate(np.asarray(fit.theta)[None])
    print(f"wrote {out}: task {task.name} (cost {task.cost_name}), initial cost {float(c.sum()):.6g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
