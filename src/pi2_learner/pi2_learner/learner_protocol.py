"""The learner node's protocol as bookkeeping: when to start, what to publish after each update,
when to say how far the run is and that it stalls, the result file, and how the run ends.

No ROS here; times are seconds of any monotonic clock, passed in.  The learner node decodes each
message, hands it to :class:`LearnerProtocol` and carries out the :data:`Action` list it gets
back: :class:`Publish` (encoded already), :class:`~.coordination.Drop`, :class:`Log`,
:class:`Started` (the start gate opened: poll for stalls) and :class:`Linger` (the run is over:
spin :data:`LINGER` s more, then :meth:`LearnerProtocol.end`).  The rules:

* the run starts when :class:`~.start_gate.StartGate` says so (or fails the run);
* iteration costs of another run, of an iteration not open, of the wrong number of rollouts or
  non-finite are dropped; others are told to the run, its progress (and reused rollouts) published,
  the checkpoint saved, the progress logged as :class:`~.learning_run.ProgressPace` paces it, and
  the next iteration's samples published; the last update ends the run ("done", the result written);
* an open iteration without costs for :data:`STALL_WARNING` s, while no robot reports an execution,
  is said, every :data:`STALL_WARNING` s;
* a run failed by another node (its ``run_status`` "failed") or by the start gate ends with exit 1,
  once; robot times and the final evaluation's executed movements that come after the end (within
  the linger) rewrite the result.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from dmp_executor.optimum import known_optimum
from pi2_msgs_py import topics as t
from pi2_msgs_py.iteration_msgs import IterationCosts, encode_rollouts
from pi2_msgs_py.report_msgs import RobotTime, encode_progress, encode_reused_rollouts
from pi2_msgs_py.run_status import PER_STEP_COSTS, encode_status
from pi2_msgs_py.trajectories import Trajectory

from .coordination import Drop
from .learning_run import CheckpointError, LearningRun, ProgressPace, RunResult, format_duration, resume_point
from .node_params import LearnerParams, learner_options
from .paths import PathError, check_output_path
from .start_gate import StartGate

__all__ = [
    "LINGER",
    "STALL_WARNING",
    "Publish",
    "Log",
    "Started",
    "Linger",
    "Action",
    "ResultFile",
    "StartRefused",
    "open_run",
    "LearnerProtocol",
    "converged_text",
]

STALL_WARNING = 10.0
"""Seconds without the open iteration's costs before the learner says so (then every 10 s)."""
LINGER = 0.5
"""Seconds the learner keeps spinning after the end, so that its last messages are delivered."""


@dataclass(frozen=True)
class Publish:
    """Publish ``data`` (encoded) on ``topic``."""

    topic: t.Topic
    data: bytes


@dataclass(frozen=True)
class Log:
    """Log ``text`` at ``level`` ("info", "warning")."""

    level: str
    text: str


@dataclass(frozen=True)
class Started:
    """The start gate opened: stop polling it, poll for stalls."""


@dataclass(frozen=True)
class Linger:
    """The run is over (done or failed): stop the timers, spin LINGER s more, then end."""


Action = Publish | Drop | Log | Started | Linger


def converged_text(update: int | None) -> str:
    """'converged at update 40', or 'not converged' (neither of the paper's criteria met)."""
    return (
        "not converged (no 95 % decrease, never settled below 1 % change)"
        if update is None
        else (f"converged at update {update}")
    )


class ResultFile:
    """``result_file``: reserved (created) before the run, written at its end, removed if the run
    ends without a result."""

    def __init__(self, path: str) -> None:
        self.path, self.reserved, self.written = path, False, False

    def reserve(self, overwrite: bool) -> None:
        """Create the file now, exclusively unless ``overwrite`` (O_EXCL): two runs never write one
        file, and a name taken is refused before the run, not after it.  StartRefused says why not."""
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL), 0o644)
        except FileExistsError:
            raise StartRefused(
                f"parameter 'result_file': {self.path!r} exists already (overwrite:=true replaces it)"
            ) from None
        except OSError as exc:
            raise StartRefused(f"parameter 'result_file': cannot create {self.path!r}: {exc}") from None
        os.close(fd)
        self.reserved = True

    def write(self, record: dict) -> None:
        Path(self.path).write_text(json.dumps({"runs": [record]}, indent=1))  # the file reserved
        self.written = True

    def remove_if_unwritten(self) -> None:
        if self.reserved and not self.written:
            try:
                Path(self.path).unlink()
            except OSError:
                pass


class StartRefused(Exception):
    """The learner cannot start (the message says why)."""


def open_run(p: LearnerParams, task, assigned, *, log: Callable[[str], None]) -> tuple[LearningRun, ResultFile | None]:
    """The run ``p`` asks for on ``task`` (``assigned``: the parameters given on the command line),
    resumed from ``p.checkpoint`` with ``p.resume`` (``log`` says where), and its result file
    reserved; StartRefused says why not."""
    try:  # an option given on the command line that the variant does not take is an error, a task
        options = learner_options(p, assigned)  # file's setting for other variants is not
    except ValueError as exc:
        raise StartRefused(str(exc)) from None
    exists_ok = p.overwrite or p.resume  # a resumed run continues its own files
    for name, path in (("result_file", p.result_file), ("checkpoint", p.checkpoint)):
        try:
            check_output_path(path, f"parameter {name!r}", exists_ok=exists_ok)
        except PathError as exc:
            raise StartRefused(f"{exc}{'' if exists_ok else ' (overwrite:=true replaces it)'}") from None
    try:
        run = LearningRun(task, p.variant, updates=p.updates, options=options, run_id=p.run_id or secrets.token_hex(4))
    except ValueError as exc:
        raise StartRefused(str(exc)) from None
    if p.resume:  # continue after the last completed update of checkpoint (a trusted local file)
        if not p.checkpoint:
            raise StartRefused("parameter 'resume' needs parameter 'checkpoint' (the file to resume from)")
        try:
            run.resume(p.checkpoint)
        except CheckpointError as exc:
            raise StartRefused(f"parameter 'checkpoint': cannot resume from {p.checkpoint!r}: {exc}") from None
        log(f"resuming run {run.run_id}: {resume_point(run.completed_updates, run.updates)}")
    result = ResultFile(p.result_file) if p.result_file else None
    if result is not None:
        result.reserve(p.overwrite or p.resume)
    return run, result


class LearnerProtocol:
    """One run of the learner node; see the module docstring.  ``dropped()`` gives the counts of
    dropped messages (the result records them)."""

    def __init__(
        self,
        run: LearningRun,
        gate: StartGate,
        *,
        progress_every: int,
        progress_seconds: float,
        checkpoint: str,
        result: ResultFile | None,
        dropped: Callable[[], dict[str, int]],
        now: float,
    ) -> None:
        self.run, self.gate, self.checkpoint, self.result, self.dropped = run, gate, checkpoint, result, dropped
        self.progress_every, self.progress_seconds = progress_every, progress_seconds
        self.pace = ProgressPace(progress_every, progress_seconds, now)
        self.failure: str | None = None  # the run failed (exit 1, "error: …")
        self.exit_code = 0
        self.finished = False  # the linger is over
        self._iteration_sent = self._stall_said = 0.0
        self._executed_at = -math.inf  # the last robot_time row's arrival
        self._result_written = False
        self._optimum: float | None = None  # J*, known at the end
        self._result_rows = -1  # robot time executions in the result file written

    @classmethod
    def from_params(
        cls,
        run: LearningRun,
        p: LearnerParams,
        result: ResultFile | None,
        dropped: Callable[[], dict[str, int]],
        now: float,
    ) -> LearnerProtocol:
        """The protocol of ``run`` with the learner's parameters ``p`` (its start gate's among them)."""
        gate = StartGate(
            expected=p.expected_subscribers,
            watchers=p.watchers,
            start_timeout=p.start_timeout,
            watcher_timeout=p.watcher_timeout,
            now=now,
        )
        return cls(
            run,
            gate,
            progress_every=p.progress_every,
            progress_seconds=p.progress_seconds,
            checkpoint=p.checkpoint,
            result=result,
            dropped=dropped,
            now=now,
        )

    # -- start ----------------------------------------------------------------------------------------
    def on_gate(self, *, subscribers: int, coordinators: int, watchers: int, now: float) -> list[Action]:
        """The start gate's poll, with the counts of peers seen."""
        decision = self.gate.check(subscribers=subscribers, coordinators=coordinators, watchers=watchers, now=now)
        if decision.failure:
            return self.fail(decision.failure)
        out: list[Action] = []
        if decision.message:
            out.append(Log("warning" if decision.start else "info", decision.message))
        if decision.start:
            out += [Started(), self.status("running"), self._next(now)]
            self.pace = ProgressPace(self.progress_every, self.progress_seconds, now)
        return out

    def on_timer(self, *, subscribers: int, now: float) -> list[Action]:
        """The running run's poll: progress between updates, and the stall warning."""
        run, out = self.run, []
        if self.pace.between_updates(bool(run.robot_time), now):
            out.append(
                Log(
                    "info",
                    f"{run.progress_line() if run.costs else 'no update yet'}; iteration {run.iteration} open: "
                    f"{run.robot_time.executions_in(run.iteration)} execution(s) on the robot(s) so far",
                )
            )
        waited = now - self._iteration_sent
        executing = now - self._executed_at < STALL_WARNING  # a robot reported an execution: not stalled
        if waited > STALL_WARNING and now - self._stall_said > STALL_WARNING and not executing:
            self._stall_said = now
            out.append(
                Log(
                    "warning",
                    f"iteration {run.iteration}: no costs for {waited:.0f} s; waiting "
                    f"({subscribers} subscriber(s) of '{t.ROLLOUTS.name}': is an executor running?)",
                )
            )
        return out

    # -- the loop: messages in, the run's calls, messages out ---------------------------------------------
    def _next(self, now: float) -> Publish:
        samples = self.run.next_samples()
        self._iteration_sent = now
        return Publish(t.ROLLOUTS, encode_rollouts(run=self.run.run_id, iteration=self.run.iteration, samples=samples))

    def on_costs(self, msg: IterationCosts, *, now: float) -> list[Action]:
        run, name = self.run, t.ITERATION_COSTS.name
        if self.failure is not None:
            return []
        if msg.run != run.run_id:
            return [Drop(name, "unknown run", msg.run)]
        if msg.iteration != run.iteration or run.samples is None:
            detail = f"{msg.run}/{msg.iteration}, open: {run.run_id}/{run.iteration}"
            return [Drop(name, "stale or unknown iteration", detail)]
        if msg.costs.shape[0] != run.samples.shape[0]:
            return [Drop(name, "wrong number of rollouts")]
        try:
            step = run.tell(msg.costs)
        except ValueError as exc:  # non-finite costs: never part of an update
            return [Drop(name, "invalid costs", str(exc))]
        progress = encode_progress(
            run=run.run_id,
            iteration=step.iteration,
            cost=step.cost,
            exploration=step.exploration,
            best_cost=step.best_cost,
        )
        out: list[Action] = [Publish(t.PROGRESS, progress)]
        if step.reused_origins is not None:
            reused = encode_reused_rollouts(
                run=run.run_id, iteration=step.iteration, origins=step.reused_origins, costs=step.reused_costs
            )
            out.append(Publish(t.REUSED_ROLLOUTS, reused))
        if step.final:
            return out + self._finish()
        if self.checkpoint:
            run.save_checkpoint(self.checkpoint)
        if self.pace.after_update(run.completed_updates, step.iteration, bool(run.robot_time), now):
            out.append(Log("info", run.progress_line()))
        return out + [self._next(now)]

    def on_robot_time(self, msg: RobotTime, *, now: float) -> list[Action]:
        name = t.ROBOT_TIME.name
        if msg.run != self.run.run_id:
            return [Drop(name, "unknown run", msg.run)]
        try:
            self.run.record_robot_time(msg.iteration, msg.rollout, msg.seconds, msg.executor)
        except ValueError as exc:
            return [Drop(name, "unknown iteration or rollout", str(exc))]
        self._executed_at = now
        if self._result_written and self.run.robot_time.executions != self._result_rows:
            self._write_result()  # a row that came after the end's costs (within the linger)
        return []

    def on_executed(self, tr: Trajectory) -> list[Action]:
        """A robot executor's measured movement: the final evaluation's gives the result's measured figures."""
        if tr.run != self.run.run_id:
            return [Drop(t.EXECUTED_TRAJECTORIES.name, "unknown run", tr.run)]
        if tr.iteration != self.run.updates:
            return []  # a movement before the final evaluation: the recorder keeps it, the result does not need it
        self.run.record_executed(tr.iteration, tr.rollout, tr.positions)
        if self._result_written:
            self._write_result()  # it came after the end's costs (within the linger)
        return []

    def on_status(self, status: dict) -> list[Action]:
        """A decoded ``run_status``: another node that fails this run fails it here."""
        if (
            status["run"] == self.run.run_id
            and status["state"] == "failed"
            and status.get("by") not in (None, "learner")
        ):
            return self.fail(f"{status.get('by')}: {status.get('reason') or 'failed the run'}")
        return []

    # -- the end ------------------------------------------------------------------------------------
    def _write_result(self, result: RunResult | None = None) -> None:
        """Write the run's result (``result``, if the caller has just made it, else made anew)."""
        run = self.run
        result = result or run.result(optimum=self._optimum)
        self.result.write({**asdict(result), "run_id": run.run_id, "dropped": self.dropped()})
        self._result_written, self._result_rows = True, run.robot_time.executions

    def fail(self, reason: str) -> list[Action]:
        """The run can no longer finish: say why once, publish run_status "failed" with the reason
        (the recorder marks its file failed), and end with exit 1 (run_node prints the reason)."""
        if self.failure is not None or self.finished:
            return []
        self.failure, self.exit_code = f"run {self.run.run_id} failed: {reason}", 1
        return [Linger(), self.status("failed", reason=reason)]

    def _finish(self) -> list[Action]:
        run = self.run
        self._optimum = known_optimum(run.task)  # J* of the paper's costs (a few ms), None for others
        result = run.result(optimum=self._optimum)
        conv = result.convergence
        robot = "" if result.robot_time is None else f", {format_duration(result.robot_time)} of robot time"
        dropped = sum(self.dropped().values())
        log = Log(
            "info",
            f"run {run.run_id} done: {run.updates} updates in {run.wall_time:.1f} s{robot}, cost {run.costs[0]:.6g} "
            f"-> {run.costs[-1]:.6g}, {converged_text(conv['converged_at'])}; dropped messages: {dropped}",
        )
        if self.result is not None:
            self._write_result(result)
        return [Linger(), log, self.status("done")]

    def end(self) -> None:
        """The linger is over."""
        self.finished = True

    def status(self, state: str, *, reason: str = "") -> Publish:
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
        return Publish(t.RUN_STATUS, encode_status(status))
