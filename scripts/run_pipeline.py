#!/usr/bin/env python3
"""Run one learning run through ROS 2: learner, coordinator and executor(s) as separate processes.

    python scripts/run_pipeline.py                                   # discrete_3d, pibb-cma, 1000 updates
    python scripts/run_pipeline.py --task rhythmic_2d --variant pi2-cma --updates 200 --executors 2
    python scripts/run_pipeline.py -p h:=5.0 --params-file my_overrides.yaml
    python scripts/run_pipeline.py --task discrete_2d --robot sim --robots 2     # on two simulated arms

Nodes are started from their installed executables (lib/<pkg>/<exe>), each in its own process
group, with localhost-only discovery and a domain id of the run's own unless told otherwise.
Ctrl-C or SIGTERM stops every node within 5 s.  Exit 0 only for a completed run.
"""

from __future__ import annotations

import os
import signal


def _stopped_before_start(signum, _frame):  # a Ctrl-C while this script imports or checks: one line
    os.write(2, f"interrupted before any node started (signal {signum})\n".encode())
    os._exit(128 + signum)


if __name__ == "__main__":
    signal.signal(signal.SIGINT, _stopped_before_start)
    signal.signal(signal.SIGTERM, _stopped_before_start)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: small matrices, threads only cost

import argparse
import json
import re
import secrets
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dmp_executor.executor_params import ExecutorParams, RobotExecutorParams
from dmp_executor.optimum import known_optimum
from dmp_executor.paper_tasks import PAPER_TASKS
from dmp_executor.paper_tasks import task_file as paper_task_file
from dmp_executor.pose_goals import pose_log_lines
from dmp_executor.task import Task, TaskError, load_task, read_params_file
from pi2_bringup.graph import ROBOT_KINDS, RunConfig, sim_arm_for, task_robot
from pi2_bringup.launcher import DISCOVERY_RANGES, EXIT_COMPLETED, Launcher, run_env
from pi2_bringup.plan import plan_run
from pi2_learner.learning_run import CheckpointError, read_checkpoint, resume_point
from pi2_learner.node_params import LearnerParams
from pi2_learner.paths import PathError, check_output_path, make_missing_directory
from pi2_learner.presets import PRESETS, presets_help
from pi2_learner.summary import summary_table
from pi2_learner.variants import DEFAULT_VARIANT, TASK_FILE_OPTIONS, VARIANTS, learner_settings, unknown_variant
from pi2_msgs_py.params import ParamError, parse_assignment

ROOT = Path(__file__).resolve().parent.parent
RUNS_DIR = Path(os.environ.get("PI2_RUNS_DIR") or ROOT / "runs")  # default place of recordings (tests: a temp dir)


def run_config(args: argparse.Namespace, task_file: Path, result_file: Path, **derived) -> RunConfig:
    """The run the options describe (``derived``: what main found from them and the task: the robot's
    fields, the arm, the counts); pi2_bringup.plan plans its nodes."""
    return RunConfig(
        **derived,
        task_file=task_file,
        result_file=result_file,
        variant=args.variant,
        learner=_given(args, LEARNER_OPTIONS_HERE),
        remote_executors=args.remote_executors,
        robot=args.robot,
        publish_trajectories=args.publish_trajectories,
        params_files=tuple(args.params_file),
        learner_params=tuple(args.param),
        preset=args.preset,
        extra_subscribers=args.extra_subscribers,
        record_trajectories=args.record_trajectories,
        record_intermediate=args.record_intermediate,
        executor_params=tuple(args.executor_param),
        coordinator_params=tuple(args.coordinator_param),
        real_time_factor=args.real_time_factor,
        sim_params=tuple(args.sim_param),
        robot_params=tuple(args.robot_param),
        robot_executor=_given(args, ROBOT_OPTIONS_HERE),
        checkpoint=args.checkpoint,
        resume=args.resume,
        overwrite=args.overwrite,
    )


#: options that set a node parameter of the same name (--lambda-init: lambda_init): their type, help and
#: default come from the parameter's spec, but for a learner option a task file may set (TASK_FILE_OPTIONS):
#: not given, the task file's
LEARNER_OPTIONS_HERE = ("updates", "seed", "lambda_init", "progress_every")
ROBOT_OPTIONS_HERE = ("controller", "joint_states_topic", "reset_service")  # --robot external
_ARG_TYPES = {"integer": int, "double": float, "string": str}


def _node_option(ap, struct, name: str, what: str = "") -> None:
    """``--name-with-dashes`` setting ``struct``'s parameter ``name``."""
    spec = struct.SPECS[name]
    default = None if name in TASK_FILE_OPTIONS else spec.default
    text = "default: the task file's" if default is None else f"default {default}" if default != "" else "default: none"
    ap.add_argument(
        "--" + name.replace("_", "-"),
        dest=name,
        type=_ARG_TYPES[spec.type],
        default=default,
        help=f"{what}{spec.description} ({text})",
    )


def _given(args: argparse.Namespace, options: tuple[str, ...]) -> dict:
    """The values of ``options`` the command line gives (None: not given)."""
    return {name: getattr(args, name) for name in options if getattr(args, name) is not None}


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for add in (_learning_options, _recording_options, _node_options, _run_options):
        add(ap)
    return ap


def _learning_options(ap: argparse.ArgumentParser) -> None:
    """The task, the variant, the learner's options and who takes part."""
    ap.add_argument("--task", default="discrete_3d", help=f"a task file or one of {', '.join(PAPER_TASKS)}")
    ap.add_argument("--variant", default=DEFAULT_VARIANT, help=f"one of {', '.join(VARIANTS)}")
    for name in LEARNER_OPTIONS_HERE:
        _node_option(ap, LearnerParams, name)
    ap.add_argument(
        "--executors",
        type=int,
        default=None,
        help="executors started here (default 1; with --robot 0: kinematic ones would beside the robots)",
    )
    ap.add_argument(
        "--remote-executors",
        type=int,
        default=0,
        metavar="N",
        help="executors started elsewhere (other hosts) that the learner waits for before it starts",
    )
    ap.add_argument(
        "--run-id",
        default=None,
        metavar="NAME",
        help="the run's name, 1-64 characters of [A-Za-z0-9_-] starting with a letter (default: random)",
    )
    ap.add_argument(
        "--publish-trajectories",
        default="all",
        choices=ExecutorParams.SPECS["publish_trajectories"].choices,
        help="executors " + ExecutorParams.SPECS["publish_trajectories"].description + " (default all)",
    )
    ap.add_argument("--params-file", action="append", default=[], type=Path, help="more params files for every node")
    ap.add_argument(
        "-p", "--param", action="append", default=[], metavar="NAME:=VALUE", help="a learner parameter (repeatable)"
    )
    ap.add_argument(
        "--preset",
        default=None,
        choices=tuple(PRESETS),
        help=f"a named set of learner parameters ({presets_help()}: docs/howto/learn_in_few_rollouts.md); "
        "-p overrides them",
    )
    ap.add_argument(
        "--extra-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="nodes of your own that must see the run from its first message (watchers): the run "
        "starts once they subscribe to rollouts, rollout_costs, iteration_costs, progress, run_status, "
        "learned_trajectory and learned_cost, and fails if they are not there after the learner's "
        "watcher_timeout (60 s)",
    )


def _recording_options(ap: argparse.ArgumentParser) -> None:
    """The recording and what it holds."""
    ap.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="FILE.mcap",
        help="record the run to this MCAP file, in an existing directory (default: "
        "runs/<task>_<variant>_s<seed>_<time>_<run id>.mcap, or under $PI2_RUNS_DIR); the result "
        "JSON goes beside it (FILE.json) unless --result says otherwise",
    )
    ap.add_argument("--no-record", action="store_true", help="do not record the run")
    ap.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the recording, the result and a checkpoint (not resumed) if they exist "
        "(default: an existing file is refused before anything starts)",
    )
    ap.add_argument(
        "--record-trajectories",
        action="store_true",
        help="also record every rollout's trajectory (large: about 0.7 KB x K x U x J)",
    )
    ap.add_argument(
        "--record-intermediate",
        action="store_true",
        help="also record rollout_costs and noiseless_trajectory (repeats of iteration_costs and "
        "learned_trajectory) and executor_ready (the executors' requests for work)",
    )


def _node_options(ap: argparse.ArgumentParser) -> None:
    """The executors', robots', simulated arms' and coordinator's parameters."""
    ap.add_argument(
        "--executor-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="an executor parameter, e.g. latency:=0.05, for every executor; I:NAME:=VALUE for "
        "executor I (0-based) only, e.g. 0:latency:=0.01 (repeatable)",
    )
    ap.add_argument(
        "--robot",
        default="none",
        choices=ROBOT_KINDS,
        help="execute the rollouts on robots: sim = simulated arms (MuJoCo) started here, each with a "
        "robot executor; external = robot executors only, for robots already running",
    )
    ap.add_argument("--robots", type=int, default=1, metavar="N", help="robots (and robot executors) with --robot")
    ap.add_argument(
        "--real-time-factor",
        type=float,
        default=0.0,
        help="--robot sim: simulated s per wall s (1: real time; 0, the default: as fast as it can)",
    )
    ap.add_argument(
        "--sim-model",
        default=None,
        help="--robot sim: arm_2dof, arm_3dof or an MJCF or URDF file (default: the task's robot_model, "
        "else by the task's number of joints)",
    )
    ap.add_argument(
        "--sim-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="a sim_arm parameter for every arm, or I:NAME:=VALUE for arm I (repeatable)",
    )
    ap.add_argument(
        "--robot-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="a robot_executor parameter, e.g. position_tolerance:=0.005; I:NAME:=VALUE for robot I",
    )
    for name in ROBOT_OPTIONS_HERE:
        _node_option(ap, RobotExecutorParams, name, "--robot external ({i}: the robot's index): ")
    ap.add_argument(
        "--coordinator-param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="a coordinator parameter, e.g. retry_timeout:=0.5 (repeatable)",
    )


def _run_options(ap: argparse.ArgumentParser) -> None:
    """Checkpoint and resume, DDS, the namespace, the result file."""
    ap.add_argument(
        "--checkpoint",
        type=Path,
        default=None,
        metavar="FILE",
        help="the learner saves its state here after every update",
    )
    ap.add_argument(
        "--resume",
        action="store_true",
        help="continue the run saved in --checkpoint (after a crash or a kill): same run id, "
        "same random stream, so the same costs as an undisturbed run",
    )
    ap.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: one of the run's own)")
    ap.add_argument(
        "--discovery-range",
        default="LOCALHOST",
        choices=DISCOVERY_RANGES,
        help="ROS_AUTOMATIC_DISCOVERY_RANGE; anything but LOCALHOST lets DDS leave this machine",
    )
    ap.add_argument("--namespace", default="", help="run all nodes in this namespace")
    ap.add_argument(
        "--result",
        type=Path,
        default=None,
        help="write the run's result JSON here (default: beside the recording; with --no-record, "
        "nowhere: a temporary file removed at the end)",
    )


def _check_before_start(ap, args, task, task_file: Path, derived: dict):
    """The checkpoint to resume from, the output paths and every node's parameters (the run's plan,
    checked once), before anything starts; returns (the saved checkpoint or None, the missing
    directories to make, the result file or None for a temporary one)."""
    saved = None
    if args.resume:
        if not args.checkpoint:
            ap.error("--resume needs --checkpoint FILE")
        saved = read_checkpoint(args.checkpoint)
        derived["run_id"] = saved["run_id"]
    new_dirs = []  # at most one missing level each (runs/ of a fresh checkout), made once all is checked

    def check_path(path, what, *, own_on_resume=False):  # an existing file is refused unless --overwrite
        exists_ok = args.overwrite or (own_on_resume and args.resume)  # a resumed run's result is its own
        try:
            return check_output_path(path, what, exists_ok=exists_ok, one_new_directory=True)
        except PathError as exc:
            raise PathError(f"{exc} (--overwrite replaces it)" if "exists already" in str(exc) else str(exc)) from None

    if args.checkpoint and not args.resume:
        new_dirs.append(("--checkpoint", check_path(args.checkpoint, "--checkpoint")))
    record = None if args.no_record else args.record
    if record is None and not args.no_record:  # unique per run: two runs started in one second differ by run id
        stamp = time.strftime("%Y%m%d_%H%M%S")
        record = RUNS_DIR / f"{task.name}_{args.variant}_s{args.seed}_{stamp}_{derived['run_id']}.mcap"
        new_dirs.append(("the recording", check_path(record, "the default recording (runs/ or $PI2_RUNS_DIR)")))
    elif record is not None:
        new_dirs.append(("--record", check_path(record, "--record")))
    derived["record"] = record
    new_dirs.append(("--result", check_path(args.result, "--result", own_on_resume=True)))
    # the result beside the recording, else a temporary directory removed at the end
    result_file = args.result or (record.with_suffix(".json") if record else None)
    if result_file is not None and not args.result:
        check_path(result_file, "the result beside the recording", own_on_resume=True)
    plan_run(run_config(args, task_file, result_file or Path("result.json"), **derived)).check()
    return saved, new_dirs, result_file


def _robot_limits(args, task, task_file: Path) -> list[str]:
    """The joint-limit checks of a robot run before it starts: ValueError (exit 2) for an external robot
    whose joints have no velocity limit from the model or the task; warnings (returned) for a simulated
    one, and for an initial θ whose noiseless rollout (update 0's) leaves the limits."""
    warnings: list[str] = []
    if args.robot == "none":
        return warnings
    if args.params_file:  # the task the nodes get: the task file's fields, then those of --params-file
        params = read_params_file(task_file)
        for extra in args.params_file:
            params.update({k: v for k, v in read_params_file(extra).items() if k.startswith("task.")})
        task = Task.from_params(params, base_dir=Path(task_file).resolve().parent)
    limits = task.limits
    from_topic = any(p.partition(":=")[0].endswith("robot_description_topic") for p in args.robot_param)
    unbounded = [task.joint_names[j] for j in limits.unbounded_speed()] if limits is not None else []
    if unbounded and not from_topic:
        what = (
            f"joint(s) {', '.join(unbounded)} of task {task.name} have no velocity limit (neither the task's "
            f"task.velocity_max nor its robot model's{'' if task.robot is not None else ': it names none'})"
        )
        if args.robot == "external":
            raise ValueError(
                f"--robot external: {what}, so nothing bounds the speed of what is sent to the robot; "
                f"state task.velocity_max (J values, e.g. the datasheet's joint speeds, in rad/s or m/s)"
            )
        warnings.append(f"{what}: any speed is sent to the simulated arm; state task.velocity_max for a real one")
    if args.resume or limits is None or not limits.bounded:
        return warnings
    theta = learner_settings(task_file).get("theta_init")
    for p in args.param:
        if ":=" in p and parse_assignment(p)[0] == "theta_init":
            theta = parse_assignment(p)[1]
    theta = np.zeros(task.n_params) if theta is None else np.asarray(theta, dtype=float).reshape(-1)
    if theta.size != task.n_params:
        return warnings  # the learner refuses it, naming the option
    worst = limits.worst(task.dmp.rollouts(theta[None, :]), task.dmp.times)
    if worst is not None:
        warnings.append(
            f"the initial θ leaves the task's joint limits: {worst.describe(task.joint_names)}; update 0's "
            f"noiseless rollout and those near it are not sent (their cost: planned + limit penalty, "
            f"docs/explanation/joint_limits.md); remedy: a longer task.duration (now {task.dmp.duration:g} s: a "
            f"slower movement), wider limits (task.velocity_max, acceleration_max, position_min/max) or a "
            f"theta_init within them"
        )
    return warnings


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    if args.variant not in VARIANTS:
        ap.error(unknown_variant(args.variant, "--variant"))
    robots = args.robots if args.robot != "none" else 0
    if args.robot != "none":
        if args.robots < 1:
            ap.error(f"--robots must be >= 1; got {args.robots}")
        if args.real_time_factor < 0:
            ap.error(f"--real-time-factor must be >= 0 (0: as fast as it can); got {args.real_time_factor}")
    executors = args.executors if args.executors is not None else 0 if args.robot != "none" else 1
    if executors < 0 or args.remote_executors < 0 or executors + args.remote_executors + robots < 1:
        ap.error(
            f"--executors plus --remote-executors must be >= 1 (neither negative); "
            f"got {executors} and {args.remote_executors}"
        )
    if args.run_id is not None and not re.fullmatch(r"[A-Za-z][A-Za-z0-9_-]{0,63}", args.run_id):
        ap.error(f"--run-id must be 1-64 characters of [A-Za-z0-9_-] starting with a letter; got {args.run_id!r}")
    try:
        task_file = paper_task_file(args.task, ROOT / "config")
        task = load_task(task_file)
        for line in pose_log_lines(task.params):  # a pose solved by inverse kinematics: the joints used
            print(line)
        env = run_env(domain_id=args.domain_id, discovery_range=args.discovery_range)
        derived = {**task_robot(task), "executors": executors, "robots": robots}
        if args.robot == "sim":
            derived["sim_model"], derived["initial_positions"] = sim_arm_for(task, args.sim_model)
        limit_warnings = _robot_limits(args, task, task_file)
    except (TaskError, ValueError) as exc:
        print(f"error: --task: {exc}" if isinstance(exc, TaskError) else f"error: {exc}", file=sys.stderr)
        return 2
    # every node serves only this run (a letter first: -p would read digits as an integer)
    derived["run_id"] = args.run_id or "r" + secrets.token_hex(4)
    try:  # everything is checked before any file is made or any process started
        saved, new_dirs, result_file = _check_before_start(ap, args, task, task_file, derived)
    except (CheckpointError, PathError, ParamError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if saved is not None:
        print(
            f"resuming run {derived['run_id']}: {resume_point(saved['completed_updates'], saved['config']['updates'])}"
        )
    for text in limit_warnings:
        print(f"warning: {text}", flush=True)
    for what, directory in new_dirs:
        make_missing_directory(directory, what)
    with tempfile.TemporaryDirectory(prefix="pi2_run_") as tmp:
        if result_file is None:
            result_file = Path(tmp) / "result.json"
        config = run_config(args, task_file, result_file, **derived)
        try:
            return _run(args, config, env, task, keep_result=args.result is not None or config.record is not None)
        except KeyboardInterrupt:  # after the run, while the summary is made
            print("interrupted", file=sys.stderr)
            return 128 + signal.SIGINT


def _run(args, config: RunConfig, env, task, *, keep_result: bool) -> int:
    plan = plan_run(config)  # as checked, with the run's result file
    executors, robots, result_file = len(plan.of("executor")), len(plan.of("robot_executor")), config.result_file
    for sig in (signal.SIGINT, signal.SIGTERM):  # from here on the launcher stops the nodes it starts
        signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)
    print(
        f"run: {args.variant} on {task.name}, {args.updates} updates, seed {args.seed}, "
        f"{executors} executor(s) here, {plan.remote_executors} elsewhere"
        f"{f', {robots} robot(s) ({args.robot})' if robots else ''}; run_id {config.run_id}; "
        f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={env['ROS_AUTOMATIC_DISCOVERY_RANGE']}",
        flush=True,
    )
    launcher = Launcher(plan.node_specs(), env=env, namespace=args.namespace, remote_executors=plan.remote_executors)
    code = launcher.run()
    if launcher.failure:
        print(f"error: {launcher.failure}", file=sys.stderr)
    if code != EXIT_COMPLETED:
        if code > 128:
            print(f"interrupted (signal {code - 128}); every node stopped", file=sys.stderr)
        return code
    runs = json.loads(result_file.read_text())["runs"]
    print("\n" + summary_table(runs, {task.name: known_optimum(task)}))
    if keep_result:
        print(f"\nresult: {result_file}")
    if config.record:
        print(f"recording: {config.record}")
    return code


if __name__ == "__main__":
    sys.exit(main())
