"""learner: the ask/tell learner of one variant, driven over topics.

Publishes ``rollouts`` (latched θ samples of the current iteration), ``progress`` (per update:
noiseless cost, exploration λ = trace(Σ)/P, best rollout cost), ``reused_rollouts`` (with reuse: the
earlier rollouts each update reused) and ``run_status`` (latched JSON);
subscribes ``iteration_costs`` (the K × N costs the coordinator closed) and ``robot_time`` (robot
executors' timed executions, summed into the result's robot time; a run without robots has none).  Iteration u = 0 … U−1
samples K rollouts around θ_u and updates; iteration U evaluates the final mean alone.  It
starts once ``expected_subscribers`` nodes subscribe to ``rollouts`` and a coordinator
publishes ``iteration_costs`` (after ``start_timeout`` s it starts with the coordinator and the
watchers alone: executors pull their work, so one that comes late, or never, only makes the run
slower), then exits 0 after the last update.  It logs its progress after update 0, every
``progress_every`` updates and, on a robot run, at least every ``progress_seconds`` of wall time
(mid-iteration too: the executions the robots reported so far).

    ros2 run pi2_learner learner --ros-args -p variant:=pi2-cma
    ros2 run pi2_learner learner --ros-args --params-file config/rhythmic_2d.yaml -p updates:=200
"""

from __future__ import annotations

from pi2_msgs_py.quiet_start import quiet_start

quiet_start("learner", __name__)  # first: a stop while this node imports prints one line, no traceback

import json
import math
import os
import secrets
import time
from dataclasses import asdict
from pathlib import Path

from rclpy.node import Node

from dmp_executor.optimum import known_optimum
from dmp_executor.task_params import declare_task
from pi2_msgs_py import topics as t
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.iteration_msgs import decode_iteration_costs, encode_rollouts
from pi2_msgs_py.params import CommandLine
from pi2_msgs_py.report_msgs import decode_robot_time, encode_progress, encode_reused_rollouts
from pi2_msgs_py.ros_io import (
    OTHER_RUN,
    DropCounter,
    LatchedPublisher,
    StartupError,
    flush,
    publisher,
    run_node,
    subscription,
)
from pi2_msgs_py.run_status import PER_STEP_COSTS, decode_status, encode_status
from pi2_msgs_py.trajectories import decode_trajectory

from .learning_run import CheckpointError, LearningRun, ProgressPace, RunResult, format_duration, resume_point
from .node_params import LearnerParams, learner_options
from .paths import PathError, check_output_path
from .start_gate import StartGate

STALL_WARNING = 10.0  # s without the open iteration's costs before the learner says so (then every 10 s)
LINGER = 0.5  # s the learner keeps spinning after the end, so that its last messages are delivered


def converged_text(update: int | None) -> str:
    """'converged at update 40', or 'not converged' (neither of the paper's criteria met)."""
    return (
        "not converged (no 95 % decrease, never settled below 1 % change)"
        if update is None
        else (f"converged at update {update}")
    )


class LearnerNode(Node):
    def __init__(self, command_line: CommandLine | None = None) -> None:
        super().__init__("learner")
        given = (command_line or CommandLine()).given(self.get_name())
        p = LearnerParams.declare(self, given)
        task = declare_task(self, given)
        given.refuse_unknown(f"{self.get_name()} (pi2_learner/learner)")
        variant, updates, seed = p.variant, p.updates, p.seed
        self.progress_every, self.result_file, self.checkpoint = p.progress_every, p.result_file, p.checkpoint
        self.progress_seconds = p.progress_seconds
        self._pace = ProgressPace(self.progress_every, self.progress_seconds, time.monotonic())
        try:  # an option given on the command line that the variant does not take is an error, a task
            options = learner_options(p, given.assigned)  # file's setting for other variants is not
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        run_id = p.run_id or secrets.token_hex(4)
        exists_ok = p.overwrite or p.resume  # a resumed run continues its own files
        for name, path in (("result_file", p.result_file), ("checkpoint", p.checkpoint)):
            try:
                check_output_path(path, f"parameter {name!r}", exists_ok=exists_ok)
            except PathError as exc:
                raise StartupError(f"{exc}{'' if exists_ok else ' (overwrite:=true replaces it)'}") from None
        try:
            self.run = LearningRun(task, variant, updates=updates, options=options, run_id=run_id)
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        if p.resume:
            self._resume()
        self._reserved = False  # this node created result_file (empty until the end)
        if self.result_file:
            self._reserve_result(p.overwrite or p.resume)
        self.failure: str | None = None  # run_node's hook: the run failed (exit 1, "error: …")
        self.exit_code = 0
        self.drops = DropCounter(self)
        self._rollouts = LatchedPublisher(self, t.ROLLOUTS)
        self._progress = publisher(self, t.PROGRESS)
        self._reused = publisher(self, t.REUSED_ROLLOUTS)
        self._status = LatchedPublisher(self, t.RUN_STATUS)
        # before iteration_costs: an executor sends a rollout's robot time before its cost, and a
        # robot_time ready together with the costs it preceded is taken first
        subscription(self, t.ROBOT_TIME, self._on_robot_time)
        subscription(self, t.ITERATION_COSTS, self._on_costs)
        subscription(self, t.RUN_STATUS, self._on_status)  # a coordinator that fails the run
        subscription(self, t.EXECUTED_TRAJECTORIES, self._on_executed)  # the measured figures of the result
        self.finished = False  # run_node's hook: the node is done
        expected = p.expected_subscribers
        self._gate = StartGate(
            expected=expected,
            watchers=p.watchers,
            start_timeout=p.start_timeout,
            watcher_timeout=p.watcher_timeout,
            now=time.monotonic(),
        )
        self._iteration_sent = self._stall_said = 0.0
        self._executed_at = -math.inf  # the last robot_time row's arrival
        self._result_written = False
        self._optimum: float | None = None  # J*, known at the end
        self._result_rows = -1  # robot time executions in the result file written
        self._send_status("waiting")
        self._gate_timer = self.create_timer(0.2, self._try_start)
        self._stall_timer = self._end_timer = None
        lr = self.run.learner
        self.get_logger().info(
            f"run {self.run.run_id}: {variant} on {task.name}, K={lr.n_rollouts}, U={updates}, "
            f"λ_init={lr.lambda_init:g}, seed={seed}; waiting for {expected} subscriber(s) of "
            f"'{t.ROLLOUTS.name}' and a coordinator"
        )

    def _resume(self) -> None:
        """Continue after the last completed update of ``checkpoint`` (a trusted local file)."""
        if not self.checkpoint:
            raise StartupError("parameter 'resume' needs parameter 'checkpoint' (the file to resume from)")
        try:
            self.run.resume(self.checkpoint)
        except CheckpointError as exc:
            raise StartupError(f"parameter 'checkpoint': cannot resume from {self.checkpoint!r}: {exc}") from None
        self.get_logger().info(
            f"resuming run {self.run.run_id}: {resume_point(self.run.completed_updates, self.run.updates)}"
        )

    # -- start: when the peers are there --------------------------------------------------------
    def _try_start(self) -> None:
        watched = min(
            [self.count_subscribers(tp.name) for tp in (t.LEARNED_TRAJECTORY, t.LEARNED_COST)]
            + [
                self._progress.get_subscription_count(),
                self._status.get_subscription_count(),
                self.count_subscribers(t.ITERATION_COSTS.name) - 1,
            ]
        )
        decision = self._gate.check(
            subscribers=self._rollouts.get_subscription_count(),
            coordinators=self.count_publishers(t.ITERATION_COSTS.name),
            watchers=watched,
            now=time.monotonic(),
        )
        if decision.failure:
            self._gate_timer.cancel()
            return self._fail(decision.failure)
        if decision.message:
            log = self.get_logger().warning if decision.start else self.get_logger().info
            log(decision.message)
        if decision.start:
            self._gate_timer.cancel()
            self._send_status("running")
            self._publish_next()
            self._pace = ProgressPace(self.progress_every, self.progress_seconds, time.monotonic())
            self._stall_timer = self.create_timer(1.0, self._warn_if_stalled)

    def _warn_if_stalled(self) -> None:
        now = time.monotonic()
        run = self.run
        if self._pace.between_updates(bool(run.robot_time), now):
            self.get_logger().info(
                f"{run.progress_line() if run.costs else 'no update yet'}; iteration {run.iteration} open: "
                f"{run.robot_time.executions_in(run.iteration)} execution(s) on the robot(s) so far"
            )
        waited = now - self._iteration_sent
        executing = now - self._executed_at < STALL_WARNING  # a robot reported an execution: not stalled
        if waited > STALL_WARNING and now - self._stall_said > STALL_WARNING and not executing:
            self._stall_said = now
            self.get_logger().warning(
                f"iteration {self.run.iteration}: no costs for {waited:.0f} s; waiting "
                f"({self._rollouts.get_subscription_count()} subscriber(s) of "
                f"'{t.ROLLOUTS.name}': is an executor running?)"
            )

    # -- the loop: messages in, the run's calls, messages out --------------------------------------
    def _publish_next(self) -> None:
        samples = self.run.next_samples()
        self._rollouts.publish(encode_rollouts(run=self.run.run_id, iteration=self.run.iteration, samples=samples))
        self._iteration_sent = time.monotonic()

    def _on_costs(self, data: bytes) -> None:
        run = self.run
        if self.failure is not None:
            return
        try:
            msg = decode_iteration_costs(data, n_steps=run.task.n_steps)
        except MessageError as exc:
            return self.drops.drop(t.ITERATION_COSTS.name, "malformed", str(exc))
        if msg.run != run.run_id:
            return self.drops.drop(t.ITERATION_COSTS.name, OTHER_RUN, msg.run)
        if msg.iteration != run.iteration or run.samples is None:
            return self.drops.drop(
                t.ITERATION_COSTS.name,
                "stale or unknown iteration",
                f"{msg.run}/{msg.iteration}, open: {run.run_id}/{run.iteration}",
            )
        if msg.costs.shape[0] != run.samples.shape[0]:
            return self.drops.drop(t.ITERATION_COSTS.name, "wrong number of rollouts")
        try:
            step = run.tell(msg.costs)
        except ValueError as exc:  # non-finite costs: never part of an update
            return self.drops.drop(t.ITERATION_COSTS.name, "invalid costs", str(exc))
        self._progress.publish(
            encode_progress(
                run=run.run_id,
                iteration=step.iteration,
                cost=step.cost,
                exploration=step.exploration,
                best_cost=step.best_cost,
            )
        )
        if step.reused_origins is not None:
            self._reused.publish(
                encode_reused_rollouts(
                    run=run.run_id, iteration=step.iteration, origins=step.reused_origins, costs=step.reused_costs
                )
            )
        if step.final:
            return self._finish()
        if self.checkpoint:
            run.save_checkpoint(self.checkpoint)
        if self._pace.after_update(run.completed_updates, step.iteration, bool(run.robot_time), time.monotonic()):
            self.get_logger().info(run.progress_line())
        self._publish_next()

    def _on_robot_time(self, data: bytes) -> None:
        try:
            msg = decode_robot_time(data)
        except MessageError as exc:
            return self.drops.drop(t.ROBOT_TIME.name, "malformed", str(exc))
        if msg.run != self.run.run_id:
            return self.drops.drop(t.ROBOT_TIME.name, OTHER_RUN, msg.run)
        try:
            self.run.record_robot_time(msg.iteration, msg.rollout, msg.seconds, msg.executor)
        except ValueError as exc:
            return self.drops.drop(t.ROBOT_TIME.name, "unknown iteration or rollout", str(exc))
        self._executed_at = time.monotonic()
        if self._result_written and self.run.robot_time.executions != self._result_rows:
            self._write_result()  # a row that came after the end's costs (within the linger)

    def _on_executed(self, data: bytes) -> None:
        """A robot executor's measured movement: the final evaluation's gives the result's measured figures."""
        try:
            tr = decode_trajectory(data)
        except MessageError as exc:
            return self.drops.drop(t.EXECUTED_TRAJECTORIES.name, "malformed", str(exc))
        if tr.run != self.run.run_id:
            return self.drops.drop(t.EXECUTED_TRAJECTORIES.name, OTHER_RUN, tr.run)
        if tr.iteration != self.run.updates:
            return  # a movement before the final evaluation: the recorder keeps it, the result does not need it
        self.run.record_executed(tr.iteration, tr.rollout, tr.positions)
        if self._result_written:
            self._write_result()  # it came after the end's costs (within the linger)

    def _write_result(self, result: RunResult | None = None) -> None:
        """Write the run's result (``result``, if the caller has just made it, else made anew)."""
        run = self.run
        result = result or run.result(optimum=self._optimum)
        record = {**asdict(result), "run_id": run.run_id, "dropped": self.drops.as_dict()}
        Path(self.result_file).write_text(json.dumps({"runs": [record]}, indent=1))  # the file reserved
        self._result_written, self._result_rows = True, run.robot_time.executions

    def _reserve_result(self, overwrite: bool) -> None:
        """Create result_file now, exclusively unless ``overwrite`` (O_EXCL): two runs never write
        one file, and a name taken is refused before the run, not after it."""
        try:
            fd = os.open(self.result_file, os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL), 0o644)
        except FileExistsError:
            raise StartupError(
                f"parameter 'result_file': {self.result_file!r} exists already (overwrite:=true replaces it)"
            ) from None
        except OSError as exc:
            raise StartupError(f"parameter 'result_file': cannot create {self.result_file!r}: {exc}") from None
        os.close(fd)
        self._reserved = True

    def _on_status(self, data: bytes) -> None:
        try:
            status = decode_status(data)
        except MessageError:
            return
        if (
            status["run"] == self.run.run_id
            and status["state"] == "failed"
            and status.get("by") not in (None, "learner")
        ):
            self._fail(f"{status.get('by')}: {status.get('reason') or 'failed the run'}")

    def _fail(self, reason: str) -> None:
        """The run can no longer finish: say why once, publish run_status "failed" with the reason
        (the recorder marks its file failed), and end with exit 1 (run_node prints the reason)."""
        if self.failure is not None or self.finished:
            return
        self.failure, self.exit_code = f"run {self.run.run_id} failed: {reason}", 1
        for timer in (self._stall_timer, self._gate_timer):
            if timer is not None:
                timer.cancel()
        self._send_status("failed", reason=reason)
        self._end_timer = self.create_timer(LINGER, self._end)

    def on_shutdown(self) -> None:
        """A run that ends without its result leaves no empty result file behind."""
        if self._reserved and self.result_file and not self._result_written:
            try:
                Path(self.result_file).unlink()
            except OSError:
                pass

    def _finish(self) -> None:
        run = self.run
        self._stall_timer.cancel()
        self._optimum = known_optimum(run.task)  # J* of the paper's costs (a few ms), None for others
        result = run.result(optimum=self._optimum)
        conv = result.convergence
        robot = "" if result.robot_time is None else f", {format_duration(result.robot_time)} of robot time"
        self.get_logger().info(
            f"run {run.run_id} done: {run.updates} updates in {run.wall_time:.1f} s{robot}, cost {run.costs[0]:.6g} "
            f"-> {run.costs[-1]:.6g}, {converged_text(conv['converged_at'])}; dropped messages: {self.drops.total}"
        )
        if self.result_file:
            self._write_result(result)
        self._send_status("done")
        self._end_timer = self.create_timer(LINGER, self._end)

    def _end(self) -> None:
        self._end_timer.cancel()
        flush(self._rollouts, self._status, self._progress, self._reused)
        self.finished = True

    def _send_status(self, state: str, *, reason: str = "") -> None:
        run = self.run
        status = {
            "run": run.run_id,
            "state": state,
            "by": "learner",
            "variant": run.variant,
            PER_STEP_COSTS: run.learner.per_step_costs,
            "task": run.task.name,
            "iteration": max(run.iteration, 0),
            "updates": run.updates,
            "config": {**run.config, "run_id": run.run_id},
        }
        if run.costs:
            status["cost"] = run.costs[-1]
        if reason:
            status["reason"] = reason
        self._status.publish(encode_status(status))


def main(args=None) -> int:
    return run_node(LearnerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
