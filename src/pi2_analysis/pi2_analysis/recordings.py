"""Reading a run's recording into a :class:`RecordedRun` (see the package's docstring for what is read);
several files of one resumed run merged into one."""

from __future__ import annotations

import functools
import json
import os
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dmp_executor.optimum import known_optimum
from dmp_executor.task import Task, TaskError
from pi2_learner.robot_time import RobotTimeLedger
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.iteration_msgs import decode_rollouts
from pi2_msgs_py.report_msgs import Progress, decode_progress, decode_robot_time
from pi2_msgs_py.run_status import decode_status
from pi2_msgs_py.topics import ROBOT_TIME
from pi2_msgs_py.trajectories import Trajectory, decode_trajectory
from pi2_msgs_py.work_msgs import decode_rollout_request
from pi2_recording import format as fmt
from pi2_recording.reader import MCAP_MAGIC, channel_topics, iter_raw, read_metadata

RUN_METADATA = fmt.RUN_METADATA
PARAMETERS_PREFIX = fmt.PARAMETERS_PREFIX
ENDS = fmt.ENDS
_READ = fmt.ANALYSED_TOPICS
_PROJECT_TOPICS = fmt.PROJECT_TOPICS


class RecordingError(ValueError):
    """The file is not a readable recording of a run of this project; the message says why."""


# --------------------------------------------------------------------------------------------------
# the run


@dataclass(eq=False)
class RecordedRun:
    """One recorded run.  Arrays are aligned: ``costs[i]`` is the noiseless cost of iteration
    ``iterations[i]`` (θ after that many updates); the last entry of a complete run is the final
    evaluation, iteration U = ``updates_planned`` (its best rollout cost is the cost itself)."""

    path: Path
    run_id: str
    config: dict[str, Any]
    variant: str
    task: Task
    iterations: np.ndarray  # int, sorted, unique
    costs: np.ndarray
    exploration: np.ndarray
    best_rollout_cost: np.ndarray
    complete: bool  # final iteration U present and end == 'completed'
    end: str | None  # 'completed' | 'interrupted' | 'failed', None: no final metadata (crash)
    metadata: dict[str, dict[str, str]]  # the file's metadata records, raw strings
    updates_planned: int | None = None  # U of the config
    state: str | None = None  # the last run_status state
    started_at: str | None = None
    ended_at: str | None = None
    finalized: bool = True  # the file has its summary and footer (False: read by scanning)
    topics: dict[str, str] = field(default_factory=dict)  # short name -> stored topic name
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)  # node -> {name: value}
    notes: list[str] = field(default_factory=list)  # what is missing or odd, for the reader
    parts: list[Path] = field(default_factory=list)  # the files of a resumed run (merge_resumed); else []
    _raw_trajectories: dict[str, list[bytes]] = field(default_factory=dict, repr=False)
    _trajectories: dict[str, dict[int, Trajectory]] = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        """The file's stem (used for output file names; a resumed run's: its first file's)."""
        return self.path.stem

    @property
    def file(self) -> str:
        """The file's name, or the names of a resumed run's files joined by '+'."""
        return "+".join(p.name for p in self.parts) if self.parts else self.path.name

    @property
    def seed(self) -> Any:
        return self.config.get("seed")

    @property
    def updates_done(self) -> int:
        """Updates performed: the recorded iterations below U (each was followed by an update)."""
        u_max = self.updates_planned
        return int(np.count_nonzero(self.iterations < u_max)) if u_max is not None else len(self.iterations)

    @property
    def has_final(self) -> bool:
        """The final evaluation (iteration U) is in the file."""
        return self.updates_planned is not None and bool(np.any(self.iterations == self.updates_planned))

    @property
    def n_rollouts(self) -> int | None:
        """K, the rollouts executed per update (from the run's configuration; None if unknown)."""
        k = self.config.get("n_rollouts")
        return int(k) if isinstance(k, (int, float)) and k >= 1 else None

    @property
    def measured_on_robot(self) -> bool:
        """The costs were measured on a robot (robot executors served the run, their parameters are
        recorded, or their robot time is), not integrated from the DMP: J* is then the kinematic
        reference only, and "within 1 %" is of the best recorded cost (``convergence.reference``)."""
        return any("joint_states_topic" in params for params in self.parameters.values()) or (
            self.robot_time is not None
        )

    @functools.cached_property
    def optimum(self) -> float | None:
        """J*: the exact optimum of the task (``dmp_executor.optimum``), cached; None when the
        task's cost has none (a plug-in)."""
        return _optimum(json.dumps(self.task.to_params(), sort_keys=True, default=str))

    @property
    def trajectory_iterations(self) -> list[int]:
        """Iterations for which a learned (or noiseless) trajectory is recorded."""
        return sorted(set(self._decoded("learned_trajectory")) | set(self._decoded("noiseless_trajectory")))

    def rollouts_per_executor(self) -> dict[str, int]:
        """Rollouts the coordinator handed to each executor (its ``rollout_requests``: shares and
        retries), by executor id, read from the file on each call; empty when none is recorded."""
        base = self.topics.get("progress") or self.topics.get("run_status")
        if base is None:
            return {}
        counts: Counter[str] = Counter()
        for path in self.parts or [self.path]:
            for _topic, _type, _t, data in iter_raw(path, topics=[_namespace(base) + "/rollout_requests"]):
                try:
                    req = decode_rollout_request(data)
                except MessageError:
                    continue
                if not self.run_id or req.run == self.run_id:
                    counts[req.executor] += len(req.rollouts)
        return dict(sorted(counts.items()))

    @functools.cached_property
    def robot_time(self) -> RobotTimeLedger | None:
        """The robot time of the run (``robot_time``: every execution on a robot, its reset and movement
        seconds on the robot's clock), read from the file once; None when none is recorded (not run on
        a robot).  Every recorded execution counts: faulted ones, and a resumed run's repeated ones."""
        base = self.topics.get("progress") or self.topics.get("run_status")
        if base is None:
            return None
        ledger, bad = RobotTimeLedger(), 0
        for path in self.parts or [self.path]:
            for _topic, _type, _t, data in iter_raw(path, topics=[_namespace(base) + "/" + ROBOT_TIME.name]):
                try:
                    m = decode_robot_time(data)
                except MessageError:
                    bad += 1
                    continue
                if not self.run_id or m.run == self.run_id:
                    ledger.add(m.iteration, m.rollout, m.seconds, m.executor)
        if bad:
            self.notes.append(f"{bad} malformed robot_time message(s) skipped")
        return ledger if ledger else None

    def _decoded(self, topic: str) -> dict[int, Trajectory]:
        if topic not in self._trajectories:
            out: dict[int, Trajectory] = {}
            bad = 0
            for data in self._raw_trajectories.get(topic, ()):
                try:
                    tr = decode_trajectory(data, n_joints=len(self.task.joint_names))
                except MessageError:
                    bad += 1
                    continue
                if tr.rollout == 0 and (not self.run_id or tr.run == self.run_id):
                    out[tr.iteration] = tr  # a repeated (latched) message: the last one counts
            if bad:
                self.notes.append(f"{bad} malformed {topic} message(s) skipped")
            self._trajectories[topic] = out
        return self._trajectories[topic]

    def learned_trajectory(self, iteration: int | None = None) -> Trajectory:
        """The mean's trajectory of ``iteration`` (default: the last recorded one), from
        ``learned_trajectory``, else ``noiseless_trajectory``.  LookupError if there is none."""
        learned = self._decoded("learned_trajectory")
        if iteration is None:
            if learned:
                return learned[max(learned)]
            noiseless = self._decoded("noiseless_trajectory")
            if noiseless:
                return noiseless[max(noiseless)]
            raise LookupError(f"{self.path}: no learned_trajectory or noiseless_trajectory message")
        it = int(iteration)
        if it in learned:
            return learned[it]
        noiseless = self._decoded("noiseless_trajectory")
        if it in noiseless:
            return noiseless[it]
        have = self.trajectory_iterations
        span = f"{have[0]}..{have[-1]} ({len(have)} iterations)" if have else "none"
        raise LookupError(f"{self.path}: no trajectory of iteration {it}; recorded: {span}")

    @functools.cached_property
    def learned_goals(self) -> dict[int, np.ndarray] | None:
        """The goal of the mean per iteration, {iteration: g (J,)}, for a task that learns its goal
        (``task.learn_goal``): the last J columns of rollout 0 of the recorded ``rollouts`` (the θ
        samples the learner published, [θ, g] per rollout); read from the file once; None for a task
        with a fixed goal."""
        if self.task.goal_learning is None:
            return None
        base = self.topics.get("progress") or self.topics.get("run_status")
        out: dict[int, np.ndarray] = {}
        if base is None:
            return out
        p, n = self.task.n_params, self.task.n_theta
        for path in self.parts or [self.path]:
            for _topic, _type, _t, data in iter_raw(path, topics=[_namespace(base) + "/rollouts"]):
                try:
                    msg = decode_rollouts(data, n_params=p, n_steps=self.task.n_steps)
                except MessageError:
                    continue
                if not self.run_id or msg.run == self.run_id:
                    row = msg.samples[0] if msg.samples.ndim == 2 else msg.samples[0, 0]
                    out[msg.iteration] = row[n:].copy()
        return dict(sorted(out.items()))

    @property
    def learned_goal(self) -> np.ndarray | None:
        """The goal of the last recorded iteration (the final evaluation's in a complete run), or None
        (a fixed goal, or no ``rollouts`` message recorded)."""
        goals = self.learned_goals
        return goals[max(goals)] if goals else None

    def executed_trajectory(self, iteration: int) -> Trajectory | None:
        """What the robot did with the mean of ``iteration`` (rollout 0, measured and resampled onto
        the step times: ``executed_trajectories``), read from the file on each call; None when the
        run was not measured on a robot or the file does not hold it."""
        base = self.topics.get("progress") or self.topics.get("run_status")
        if base is None:
            return None
        found = None
        for path in self.parts or [self.path]:
            for _topic, _type, _t, data in iter_raw(path, topics=[_namespace(base) + "/executed_trajectories"]):
                try:
                    tr = decode_trajectory(data, n_joints=len(self.task.joint_names))
                except MessageError:
                    continue
                if tr.rollout == 0 and tr.iteration == int(iteration) and (not self.run_id or tr.run == self.run_id):
                    found = tr  # a re-executed rollout: the last one counts
        return found

    def __repr__(self) -> str:
        return (
            f"RecordedRun({str(self.path)!r}, run {self.run_id!r}, {self.variant} on {self.task.name}, "
            f"{self.updates_done}/{self.updates_planned} updates, "
            f"{'complete' if self.complete else 'incomplete'})"
        )


@functools.lru_cache(maxsize=64)
def _optimum(task_json: str) -> float | None:
    return known_optimum(Task.from_params(json.loads(task_json)))


def _short(topic: str) -> str:
    return topic.rstrip("/").rsplit("/", 1)[-1]


def _namespace(topic: str) -> str:
    return topic.rstrip("/").rsplit("/", 1)[0]


def _resolve(candidates: Iterable[str], recorded: Sequence[str]) -> tuple[dict[str, str], list[str]]:
    """short name -> the stored topic to read.  Several namespaces: the recorder's own (its
    ``recorded_topics``), else the one holding ``progress`` (then the most wanted topics)."""
    by_short: dict[str, list[str]] = {}
    for topic in candidates:
        if _short(topic) in _READ:
            by_short.setdefault(_short(topic), []).append(topic)
    notes: list[str] = []
    if all(len(v) == 1 for v in by_short.values()):
        return {k: v[0] for k, v in by_short.items()}, notes
    namespaces = Counter(_namespace(t) for v in by_short.values() for t in v)
    rec_ns = {_namespace(t) for t in recorded if _short(t) in _READ}
    prog_ns = {_namespace(t) for t in by_short.get("progress", [])}
    preferred = sorted(namespaces, key=lambda ns: (ns not in rec_ns, ns not in prog_ns, -namespaces[ns], ns))
    chosen: dict[str, str] = {}
    for short, topics in by_short.items():
        best = min(topics, key=lambda t: preferred.index(_namespace(t)))
        chosen[short] = best
        if len(topics) > 1:
            notes.append(f"several {short} topics ({', '.join(sorted(topics))}); read {best}")
    return chosen, notes


def _json(value: str | None, default: Any = None) -> Any:
    if value is None:
        return default
    try:
        return json.loads(value)
    except (TypeError, ValueError):
        return default


def load_run(path: str | os.PathLike[str]) -> RecordedRun:
    """Read one recording.  FileNotFoundError when it does not exist, RecordingError when it is not
    an MCAP recording of a run of this project (or its configuration cannot be rebuilt)."""
    p = Path(path)
    metadata = _read_metadata(p)
    run_meta = metadata.get(RUN_METADATA, {})
    notes: list[str] = []
    raw, chosen, all_topics, finalized = _read_topics(p, _recorded_topics(run_meta), notes)
    _check_ours(p, run_meta, all_topics, finalized, notes)
    statuses = _statuses(raw.get(chosen.get("run_status", ""), ()), notes)
    config = _config(p, run_meta, statuses)
    run_id = _run_id(run_meta, config, statuses)
    mine = [s for s in statuses if not run_id or s.get("run") == run_id]
    task = _task(p, config)
    planned = _planned_updates(config)
    progress, run_id = _progress(raw.get(chosen.get("progress", ""), ()), run_id, notes)
    its, costs, expl, best = _curves(progress, planned, notes)
    end = run_meta.get("end") or None
    state = mine[-1]["state"] if mine else None
    has_final = planned is not None and bool(np.any(its == planned))
    _completeness_notes(its, planned, has_final, end, state, notes)
    traj_raw = {
        short: raw.get(chosen[short], []) for short in ("learned_trajectory", "noiseless_trajectory") if short in chosen
    }
    return RecordedRun(
        path=p,
        run_id=run_id,
        config=config,
        variant=str(config.get("variant", "?")),
        task=task,
        iterations=its,
        costs=costs,
        exploration=expl,
        best_rollout_cost=best,
        complete=has_final and end == "completed",
        end=end,
        metadata=metadata,
        updates_planned=planned,
        state=state,
        started_at=run_meta.get("started_at"),
        ended_at=run_meta.get("ended_at"),
        finalized=finalized,
        topics=dict(chosen),
        parameters=_parameters(metadata),
        notes=notes,
        _raw_trajectories=traj_raw,
    )


def _read_metadata(p: Path) -> dict[str, dict[str, str]]:
    """The file's metadata records, once it is known to be an MCAP file."""
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file")
    if not p.is_file():
        raise RecordingError(f"{p}: not a file")
    with open(p, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RecordingError(f"{p}: not an MCAP file (no MCAP magic at the start)")
    try:
        return read_metadata(p)
    except Exception as exc:  # noqa: BLE001
        raise RecordingError(f"{p}: unreadable MCAP file: {exc}") from None


def _recorded_topics(run_meta: Mapping[str, str]) -> list[str]:
    """The recorder's own topics (its ``recorded_topics``), [] when unknown."""
    recorded = _json(run_meta.get("recorded_topics"), []) or []
    return recorded if isinstance(recorded, list) else []


def _read_topics(
    p: Path, recorded: list[str], notes: list[str]
) -> tuple[dict[str, list[bytes]], dict[str, str], list[str], bool]:
    """The raw messages of the analysed topics: (messages by stored topic, short name -> stored topic,
    every topic of the file, finalized).  A finalized file is read through its index (only the
    analysed topics' chunks), an unfinished one in one scan."""
    channels = channel_topics(p)
    raw: dict[str, list[bytes]] = {}
    try:
        if channels is not None:
            chosen, more = _resolve(channels, recorded)
            if chosen:
                for topic, _type, _t, data in iter_raw(p, topics=list(chosen.values())):
                    raw.setdefault(topic, []).append(data)
            all_topics = channels
        else:  # unfinished file: one scan, keep the wanted topics of every namespace
            seen: set[str] = set()
            for topic, _type, _t, data in iter_raw(p):
                seen.add(topic)
                if _short(topic) in _READ:
                    raw.setdefault(topic, []).append(data)
            chosen, more = _resolve(seen | set(raw), recorded)
            all_topics = sorted(seen)
    except Exception as exc:  # noqa: BLE001 - mcap raises many kinds
        raise RecordingError(f"{p}: unreadable MCAP file: {exc}") from None
    notes.extend(more)
    return raw, chosen, all_topics, channels is not None


def _check_ours(p: Path, run_meta: Mapping[str, str], all_topics: list[str], finalized: bool, notes: list[str]) -> None:
    """RecordingError unless the file is a recording of a run of this project."""
    ours = {_short(t) for t in all_topics} & _PROJECT_TOPICS
    if not run_meta and not ({"progress", "run_status"} & ours):
        shown = ", ".join(all_topics[:8]) + (" ..." if len(all_topics) > 8 else "") or "none"
        raise RecordingError(
            f"{p}: not a recording of a pi2 run: no '{RUN_METADATA}' metadata and no "
            f"progress/run_status topic (topics: {shown})"
        )
    if not finalized:
        notes.append(
            "the file has no footer (recorder killed, or still recording): read up to the damage; "
            "scripts/recover_mcap.py makes a finalized copy"
        )


def _statuses(messages: Iterable[bytes], notes: list[str]) -> list[dict]:
    """The decoded run_status messages, in order."""
    statuses: list[dict] = []
    bad = 0
    for data in messages:
        try:
            statuses.append(decode_status(data))
        except MessageError:
            bad += 1
    if bad:
        notes.append(f"{bad} malformed run_status message(s) skipped")
    return statuses


def _config(p: Path, run_meta: Mapping[str, str], statuses: list[dict]) -> dict[str, Any]:
    """The learner's configuration: the metadata's, else the last run_status message's."""
    config = _json(run_meta.get("config"))
    if not isinstance(config, dict):
        config = next((s["config"] for s in reversed(statuses) if isinstance(s.get("config"), dict)), None)
    if not isinstance(config, dict):
        raise RecordingError(
            f"{p}: the run's configuration is missing (no 'config' in the '{RUN_METADATA}' "
            "metadata or in any run_status message)"
        )
    return config


def _run_id(run_meta: Mapping[str, str], config: Mapping[str, Any], statuses: list[dict]) -> str:
    run_id = str(run_meta.get("run_id") or config.get("run_id") or "")
    if not run_id and statuses:
        run_id = str(statuses[-1].get("run", ""))
    return run_id


def _task(p: Path, config: Mapping[str, Any]) -> Task:
    try:
        return Task.from_params(config.get("task") or {})
    except TaskError as exc:
        raise RecordingError(f"{p}: the recorded task cannot be rebuilt: {exc}") from None


def _planned_updates(config: Mapping[str, Any]) -> int | None:
    """U of the configuration (None when it is not a number)."""
    planned = config.get("updates")
    return int(planned) if isinstance(planned, (int, float)) and not isinstance(planned, bool) else None


def _progress(messages: Iterable[bytes], run_id: str, notes: list[str]) -> tuple[dict[int, Progress], str]:
    """The run's progress messages by iteration (a repeated one: the last counts), and the run id
    (with no id anywhere else: the run with the most messages)."""
    progress: dict[int, Progress] = {}
    runs_seen: Counter[str] = Counter()
    bad = 0
    for data in messages:
        try:
            m = decode_progress(data)
        except MessageError:
            bad += 1
            continue
        runs_seen[m.run] += 1
        if not run_id or m.run == run_id:
            progress[m.iteration] = m
    if not run_id and runs_seen:
        run_id = runs_seen.most_common(1)[0][0]
        progress = {k: v for k, v in progress.items() if v.run == run_id}
    if bad:
        notes.append(f"{bad} malformed progress message(s) skipped")
    other = sum(n for r, n in runs_seen.items() if r != run_id)
    if other:
        notes.append(f"{other} progress message(s) of other runs ignored")
    return progress, run_id


def _curves(progress: Mapping[int, Progress], planned: int | None, notes: list[str]):
    """(iterations, costs, exploration, best rollout costs), aligned, iterations beyond U dropped."""
    its = np.array(sorted(progress), dtype=int)
    if planned is not None and its.size and its[-1] > planned:
        notes.append(f"progress iterations beyond U = {planned} ignored")
        its = its[its <= planned]
    costs = np.array([progress[u].cost for u in its], dtype=float)
    expl = np.array([progress[u].exploration for u in its], dtype=float)
    best = np.array([progress[u].best_cost for u in its], dtype=float)
    return its, costs, expl, best


def _completeness_notes(
    its: np.ndarray, planned: int | None, has_final: bool, end: str | None, state: str | None, notes: list[str]
) -> None:
    """Say what is missing: iterations, the final evaluation, the end of the recording."""
    if end is not None and end not in ENDS:
        notes.append(f"unknown end value {end!r}")
    if its.size == 0:
        notes.append("no progress message: the run recorded no iteration")
    elif its[0] != 0 or np.any(np.diff(its) != 1):
        missing = sorted(set(range(int(its[-1]) + 1)) - set(its.tolist()))
        shown = ", ".join(map(str, missing[:10])) + (" ..." if len(missing) > 10 else "")
        notes.append(f"{len(missing)} iteration(s) missing from progress: {shown}")
    if not has_final:
        done = int(np.count_nonzero(its < planned)) if planned is not None else len(its)
        notes.append(
            f"incomplete: {done} of {planned if planned is not None else '?'} updates recorded, no final evaluation"
        )
    if end is None:
        notes.append(f"no end in the '{RUN_METADATA}' metadata (the recorder did not finish the file)")
    elif end != "completed":
        notes.append(f"the run ended {end}" + (f" (last state: {state})" if state else ""))
    elif not has_final:
        notes.append("end says completed, but the final evaluation is missing")


def _parameters(metadata: Mapping[str, Mapping[str, str]]) -> dict[str, dict[str, Any]]:
    """node -> {parameter: value} of the ``parameters:<node>`` records."""
    return {
        name[len(PARAMETERS_PREFIX) :]: {k: _json(v, v) for k, v in values.items()}
        for name, values in metadata.items()
        if name.startswith(PARAMETERS_PREFIX)
    }


def load_runs(paths: Iterable[str | os.PathLike[str]]) -> tuple[list[RecordedRun], list[tuple[Path, str]]]:
    """Every readable recording of ``paths``, a resumed run's files merged (:func:`merge_resumed`),
    and the skipped files with the reason: ``(runs, [(path, reason), ...])``."""
    runs: list[RecordedRun] = []
    skipped: list[tuple[Path, str]] = []
    for path in paths:
        try:
            runs.append(load_run(path))
        except FileNotFoundError:
            skipped.append((Path(path), "no such file"))
        except RecordingError as exc:
            reason = str(exc)
            prefix = f"{Path(path)}: "
            skipped.append((Path(path), reason[len(prefix) :] if reason.startswith(prefix) else reason))
    return merge_resumed(runs), skipped


_PART_NOTES = ("incomplete:", "the run ended", "no end in", "end says completed", "iteration(s) missing")


def merge_resumed(runs: Sequence[RecordedRun]) -> list[RecordedRun]:
    """Recordings of the same run (same run id, e.g. a run resumed with ``--resume`` into a second
    file) as one run: the union of their iterations (where two files hold an iteration, the later
    file's counts: a resumed run repeats the iterations after its last checkpoint, with the same
    numbers), the configuration and end of the file that got furthest, the trajectories of all.
    Its convergence is then that of the whole run.  Other runs are returned as they are, in order."""
    groups: dict[str, list[RecordedRun]] = {}
    out: list[RecordedRun | str] = []
    for r in runs:
        if not r.run_id:
            out.append(r)
        elif r.run_id not in groups:
            groups[r.run_id] = [r]
            out.append(r.run_id)
        else:
            groups[r.run_id].append(r)
    return [item if isinstance(item, RecordedRun) else _merge(groups[item]) for item in out]


def _merge(parts: list[RecordedRun]) -> RecordedRun:
    if len(parts) == 1:
        return parts[0]
    parts = sorted(parts, key=lambda r: (int(r.iterations[-1]) if r.iterations.size else -1, r.started_at or ""))
    last = parts[-1]
    rows: dict[int, tuple[float, float, float]] = {}
    for r in parts:
        rows.update(
            {int(u): (c_, e, b) for u, c_, e, b in zip(r.iterations, r.costs, r.exploration, r.best_rollout_cost)}
        )
    its = np.array(sorted(rows), dtype=int)
    costs, expl, best = (np.array([rows[u][k] for u in its], dtype=float) for k in range(3))
    planned = last.updates_planned
    has_final = planned is not None and bool(np.any(its == planned))
    spans = ", ".join(
        f"{r.path.name}: {r.iterations[0]}..{r.iterations[-1]}" if r.iterations.size else f"{r.path.name}: none"
        for r in parts
    )
    notes = [f"one run in {len(parts)} files (iterations {spans})"]
    notes += [f"{r.path.name}: {n}" for r in parts for n in r.notes if not any(k in n for k in _PART_NOTES)]
    _completeness_notes(its, planned, has_final, last.end, last.state, notes)
    raw: dict[str, list[bytes]] = {}
    for r in parts:
        for topic, messages in r._raw_trajectories.items():
            raw.setdefault(topic, []).extend(messages)
    metadata = {k: v for r in parts for k, v in r.metadata.items()}
    parameters = {k: v for r in parts for k, v in r.parameters.items()}
    return RecordedRun(
        path=parts[0].path,
        run_id=last.run_id,
        config=last.config,
        variant=last.variant,
        task=last.task,
        iterations=its,
        costs=costs,
        exploration=expl,
        best_rollout_cost=best,
        complete=has_final and last.end == "completed",
        end=last.end,
        metadata=metadata,
        updates_planned=planned,
        state=last.state,
        started_at=parts[0].started_at,
        ended_at=last.ended_at,
        finalized=all(r.finalized for r in parts),
        topics=dict(last.topics),
        parameters=parameters,
        notes=notes,
        parts=[r.path for r in parts],
        _raw_trajectories=raw,
    )


def _as_run(run: RecordedRun | str | os.PathLike[str]) -> RecordedRun:
    return run if isinstance(run, RecordedRun) else load_run(run)
