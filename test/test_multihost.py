"""Multi-host for real: the learner, coordinator and recorder in one network namespace ("the learning
host"), one executor in each of two others ("robot hosts"), joined by veth pairs through a bridge,
talking DDS over UDP only.  The run completes, its costs equal a single-host run's and the in-process
runner's bit for bit, the recording is complete, the DDS traffic demonstrably crossed the veth links
(not shared memory), and nothing could leave the namespaces.

Skipped, saying which step failed, where the machine cannot make network namespaces (not root, no
iproute2, no veth/bridge support, ``ip netns exec`` cannot mount).  Namespace names carry the pid and
a random tag; the namespaces, and every process inside them, are removed in teardown whatever happens.

Why UDP only: network namespaces do not separate Fast DDS's shared-memory transport (``/dev/shm``), so
with it the executors could reach the learning host without any packet on the veth links.  Every
process in the namespaces gets ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``; measured with these wheels, Fast DDS
honours it with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (no ``/dev/shm/fastrtps_*`` segment is mapped)
but not with LOCALHOST, where rmw_fastrtps sets up its own transports (shared memory included).
The test checks both: no process of the run maps a Fast DDS shared-memory segment, and each executor's
veth carried at least the bytes of the costs it owed.

Who computed what is read from the recording (the coordinator's ``rollout_requests`` name the
executor): both robots must have been given work, between them every rollout of the run, and each
robot's veth must have carried at least the costs of its share.  The test prints the shares, the
byte counts, the kernel's UDP receive-buffer drops in each namespace and the coordinator's retries.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from conftest import run_launcher

from dmp_executor.task import load_task
from pi2_analysis import load_run
from pi2_bringup.launcher import find_executable
from pi2_learner.experiment import run_experiment
from pi2_msgs_py.iteration_msgs import decode_iteration_costs
from pi2_msgs_py.work_msgs import decode_rollout_request
from pi2_recording.reader import iter_raw

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
TASK, VARIANT, SEED, UPDATES = "discrete_2d", "pibb-cma", 3, 8
TASK_FILE = ROOT / "config" / f"{TASK}.yaml"
THE_RUN = ["--task", TASK, "--variant", VARIANT, "--seed", str(SEED), "--updates", str(UPDATES)]  # hub and single host
LEAVES = ("a", "b")  # one executor in each
# s per rollout on the robots: without it the run's 801 rollouts take 0.2 s, and under load one
# robot can be done with all of them before the coordinator has matched the other's requests for work
LATENCY = 0.005


def _netns_helper():
    """test/tools/netns.py, loaded by path (test/tools is not a package)."""
    spec = importlib.util.spec_from_file_location("pi2_test_netns", Path(__file__).parent / "tools" / "netns.py")
    if spec.name in sys.modules:
        return sys.modules[spec.name]
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def star():
    """Three fresh namespaces (hub, a, b) joined through a bridge in the hub; deleted afterwards,
    with every process inside them, also when the test fails."""
    netns = _netns_helper()
    try:
        topology = netns.make_star(f"pi2mh{os.getpid()}_{uuid.uuid4().hex[:6]}", leaves=LEAVES)
    except netns.NetnsUnavailable as exc:
        pytest.skip(str(exc))
    try:
        yield topology
    finally:
        left = topology.delete()
        assert not left, f"namespaces left behind: {left}"


def _fastdds_shm(pid: int) -> set[str]:
    """Fast DDS shared-memory segments (``/dev/shm/fastrtps_*``) mapped by the process."""
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return set()
    return {line.split()[-1] for line in maps.splitlines() if "/dev/shm/fastrtps_" in line}


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


class _Watch(threading.Thread):
    """Samples every process in the namespaces every 0.1 s: which node it is, and which Fast DDS
    shared-memory segments it maps (there must be none)."""

    def __init__(self, star) -> None:
        super().__init__(daemon=True)
        self.star, self.stop = star, threading.Event()
        self.seen: dict[int, tuple[str, str]] = {}  # pid -> (role, command line)
        self.shm: dict[int, set[str]] = {}

    def run(self) -> None:
        while not self.stop.is_set():
            for role, pids in self.star.pids().items():
                for pid in pids:
                    cmd = _cmdline(pid)
                    if cmd:
                        self.seen.setdefault(pid, (role, cmd))
                    segs = _fastdds_shm(pid)
                    if segs:
                        self.shm.setdefault(pid, set()).update(segs)
            self.stop.wait(0.1)

    def nodes(self, role: str) -> set[str]:
        return {
            m.group(1) for r, cmd in self.seen.values() if r == role for m in [re.search(r"__node:=(\w+)", cmd)] if m
        }


def _launch(cmd: list[str], env: dict, timeout: float) -> subprocess.CompletedProcess:
    """Run a launcher (run_pipeline.py) to its end; past ``timeout`` it is stopped with SIGINT (it
    stops every node it started within 5 s) and the test fails with its output."""
    try:
        return run_launcher(cmd, env, timeout)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(
            f"{' '.join(cmd[-24:])}: no end after {timeout} s; its output:\n"
            f"{(exc.output or '')[-6000:]}\n{(exc.stderr or '')[-3000:]}"
        )


def _result(path: Path) -> dict:
    runs = json.loads(path.read_text())["runs"]
    assert len(runs) == 1
    return runs[0]


def test_a_run_across_network_namespaces_gives_the_single_host_costs(star, ros_env, tmp_path):
    assert star.check_sealed() == []  # nothing of ours in the root namespace, no way out
    task = load_task(TASK_FILE)
    run_id = f"mh{uuid.uuid4().hex[:8]}"
    env = _namespace_env(ros_env)
    result, record = tmp_path / "multihost.json", tmp_path / "multihost.mcap"
    before = {role: star.counters(role) for role in LEAVES}
    watch = _Watch(star)
    hub, multihost_s, logs, codes = _run_across_the_namespaces(star, watch, env, run_id, result, record, tmp_path)
    after = {role: star.counters(role) for role in LEAVES}
    assert star.check_sealed() == []
    _check_the_hosts(hub, run_id, logs, codes, watch)
    mh = _result(result)
    given = _who_computed_what(record, run_id, mh["n_rollouts"], hub, logs)
    _check_the_veth_traffic(star, before, after, given, mh["n_rollouts"], task, hub, multihost_s)
    _check_the_single_host_costs(mh, task, run_id, ros_env, tmp_path)
    _check_the_recording(record, mh, run_id)


def _namespace_env(ros_env: dict) -> dict:
    """The environment of every process in the namespaces: the whole environment (the wheels'
    bootstrap needs it), a domain of the test's own, SUBNET discovery (it stays inside: the namespaces
    have no other link) and UDP only."""
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
    env.pop("ROS_STATIC_PEERS", None)
    return env


def _run_across_the_namespaces(star, watch, env, run_id, result, record, tmp_path):
    """One executor in each leaf, then the learning host's launcher in the hub to the run's end,
    ``watch`` sampling the namespaces' processes meanwhile; the executors (still serving, in their
    namespace, UDP only) are stopped with SIGINT afterwards, whatever happens.  Returns the hub's
    finished launcher, its time, and each executor's log and exit code."""
    watch.start()
    executors: dict[str, subprocess.Popen] = {}
    exe = str(find_executable("dmp_executor", "executor"))
    try:
        for leaf in LEAVES:
            executors[leaf] = _start_executor(star, exe, leaf, env, run_id, tmp_path)
        t0 = time.monotonic()
        hub = _launch_the_hub(star, env, run_id, result, record)
        multihost_s = time.monotonic() - t0
        assert hub.returncode == 0, (
            hub.stdout[-4000:]
            + hub.stderr
            + "".join(
                f"\n[executor_{leaf}] {(tmp_path / f'executor_{leaf}.log').read_text()[-1500:]}" for leaf in LEAVES
            )
        )
        for leaf, p in executors.items():  # they are still serving: in their namespace, UDP only
            assert p.poll() is None, f"executor_{leaf} exited early"
            assert star.owns(leaf, p.pid)
            assert _fastdds_shm(p.pid) == set()
    finally:
        logs, codes = _stop_executors(executors, tmp_path)
        watch.stop.set()
        watch.join(timeout=5)
    return hub, multihost_s, logs, codes


def _start_executor(star, exe: str, leaf: str, env: dict, run_id: str, tmp_path: Path) -> subprocess.Popen:
    """What a robot host runs (ros2 run dmp_executor executor ...), in the leaf's namespace, its
    output to ``executor_<leaf>.log``."""
    cmd = star.exec(
        leaf,
        [
            exe,
            "--ros-args",
            "-r",
            f"__node:=executor_{leaf}",
            "--params-file",
            str(TASK_FILE),
            "-p",
            f"run_id:={run_id}",
            "-p",
            f"executor_id:=robot_{leaf}",
            "-p",
            f"latency:={LATENCY!r}",
        ],
    )
    with open(tmp_path / f"executor_{leaf}.log", "w") as log:  # a file: a full pipe would block it
        return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _launch_the_hub(star, env: dict, run_id: str, result: Path, record: Path) -> subprocess.CompletedProcess:
    """The learning host: learner, coordinator and recorder in the hub, no executor of its own,
    waiting for the leaves' two."""
    return _launch(
        star.exec(
            "hub",
            RUN
            + THE_RUN
            + [
                "--executors",
                "0",
                "--remote-executors",
                str(len(LEAVES)),
                "--run-id",
                run_id,
                "--discovery-range",
                "SUBNET",
                "--domain-id",
                env["ROS_DOMAIN_ID"],
                "--record",
                str(record),
                "--result",
                str(result),
            ],
        ),
        env,
        timeout=45,
    )


def _stop_executors(executors: dict[str, subprocess.Popen], tmp_path: Path):
    """SIGINT to each executor still running (SIGKILL after 5 s); each one's log and exit code."""
    logs = {leaf: "" for leaf in LEAVES}
    codes: dict[str, int | None] = {}
    for p in executors.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for leaf, p in executors.items():
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        logs[leaf] = (tmp_path / f"executor_{leaf}.log").read_text()
        codes[leaf] = p.returncode
    return logs, codes


def _check_the_hosts(hub, run_id: str, logs: dict[str, str], codes: dict, watch: _Watch) -> None:
    """The hub ran the run with the leaves' executors only, each served it and stopped cleanly on
    SIGINT, and every process of the run ran in the namespaces without Fast DDS shared memory."""
    assert "0 executor(s) here, 2 elsewhere" in hub.stdout and "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET" in hub.stdout
    assert f"run {run_id} done" in hub.stdout, hub.stdout[-3000:]
    for leaf in LEAVES:  # each served the run and stopped cleanly on SIGINT
        assert f"[executor_{leaf}]: executor robot_{leaf} ready" in logs[leaf] and "Traceback" not in logs[leaf], logs[
            leaf
        ]
        assert codes[leaf] == 128 + signal.SIGINT, (leaf, codes[leaf], logs[leaf][-2000:])

    # every process of the run ran in the namespaces, and none used Fast DDS shared memory
    assert watch.nodes("hub") >= {"learner", "coordinator", "recorder"}, watch.seen
    for leaf in LEAVES:
        assert watch.nodes(leaf) == {f"executor_{leaf}"}, watch.seen
    assert watch.shm == {}, {pid: (watch.seen.get(pid), segs) for pid, segs in watch.shm.items()}


def _who_computed_what(record: Path, run_id: str, k: int, hub, logs: dict[str, str]) -> dict[str, set]:
    """The coordinator's answers to the executors' requests for work, as recorded: both robots and
    nobody else worked, and between them on every rollout of the run.  Executor -> its
    (iteration, rollout) pairs."""
    given: dict[str, set[tuple[int, int]]] = {}
    for _, _, _, d in iter_raw(record, topics=["rollout_requests"]):
        req = decode_rollout_request(d)
        assert req.run == run_id
        given.setdefault(req.executor, set()).update((req.iteration, r) for r in req.rollouts)
    assert given, "no rollout_requests in the recording"
    assert set(given) <= {f"robot_{leaf}" for leaf in LEAVES}, sorted(given)  # nobody else worked
    assert set.union(*given.values()) == {(u, r) for u in range(UPDATES) for r in range(k)} | {(UPDATES, 0)}
    assert set(given) == {f"robot_{leaf}" for leaf in LEAVES}, (  # both worked
        [ln for ln in hub.stdout.splitlines() if "handed out" in ln or "[learner]" in ln],
        logs,
    )
    return given


def _check_the_veth_traffic(star, before, after, given, k: int, task, hub, multihost_s: float) -> None:
    """The traffic went over the veth links: each executor received at least every θ sample
    (8 bytes x P x K x U) and sent at least the per-step costs (8 bytes x N) of every rollout it was
    given (both stay alive, so each computes and sends all of its share)."""
    n, p_ = task.n_steps, task.n_params
    owed_rx = UPDATES * k * p_ * 8
    owed_tx = {leaf: len(given[f"robot_{leaf}"]) * n * 8 for leaf in LEAVES}
    sent = {leaf: after[leaf]["tx_bytes"] - before[leaf]["tx_bytes"] for leaf in LEAVES}
    got = {leaf: after[leaf]["rx_bytes"] - before[leaf]["rx_bytes"] for leaf in LEAVES}
    print(
        f"multi-host run {multihost_s:.1f} s; rollouts given { {e: len(x) for e, x in given.items()} }; "
        f"veth bytes sent {sent} (owed at least {owed_tx}), received {got} (owed at least {owed_rx}); "
        f"UDP receive-buffer drops { ({role: star.udp_errors(role).get('RcvbufErrors') for role in star.names}) }; "
        f"coordinator retries: {hub.stdout.count('missing after')}"
    )
    for leaf in LEAVES:
        assert sent[leaf] >= owed_tx[leaf], (leaf, sent, owed_tx)
        assert got[leaf] >= owed_rx, (leaf, got, owed_rx)
    assert sum(sent.values()) >= (UPDATES * k + 1) * n * 8  # every cost of the run crossed a veth


def _check_the_single_host_costs(mh: dict, task, run_id: str, ros_env: dict, tmp_path: Path) -> None:
    """The costs: bit for bit those of the in-process runner and of a single-host run (root
    namespace, localhost discovery, default transports, a domain of its own)."""
    from conftest import next_domain_id

    ref = run_experiment(task, VARIANT, seed=SEED, updates=UPDATES, lambda_init=100.0, with_optimum=False)
    single = tmp_path / "single.json"
    local_env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(next_domain_id()))
    local_env.pop("FASTDDS_BUILTIN_TRANSPORTS", None)
    t0 = time.monotonic()
    one = _launch(
        RUN
        + THE_RUN
        + [
            "--executors",
            "2",
            "--no-record",
            "--result",
            str(single),
        ],
        local_env,
        timeout=30,
    )
    print(f"single-host run {time.monotonic() - t0:.1f} s")
    assert one.returncode == 0, one.stdout[-3000:] + one.stderr
    sh = _result(single)
    assert len(mh["costs"]) == UPDATES + 1
    for key in ("costs", "exploration", "best_rollout_cost", "final_theta"):
        assert mh[key] == sh[key], key
        assert mh[key] == getattr(ref, key), key
    assert mh["run_id"] == run_id and mh["dropped"] == {}


def _check_the_recording(record: Path, mh: dict, run_id: str) -> None:
    """The recording is complete: every iteration's closed cost matrix, progress equal to the result,
    and both remote executors' parameters (read over the veth links through their parameter services;
    run_id and executor_id as given on their command lines)."""
    k = mh["n_rollouts"]
    rec = load_run(record)
    assert rec.complete and rec.end == "completed" and rec.notes == [], rec.notes
    assert rec.run_id == run_id and rec.costs.tolist() == mh["costs"]
    # pibb-cma: the recording holds each closed iteration's K totals (pi2_recording.format)
    closed = [decode_iteration_costs(d, n_steps=1) for _, _, _, d in iter_raw(record, topics=["iteration_total_costs"])]
    assert [x.iteration for x in closed] == list(range(UPDATES + 1))
    assert all(x.run == run_id for x in closed)
    assert [x.costs.shape[0] for x in closed] == [k] * UPDATES + [1]
    for x in closed:  # the noiseless rollout's total is that iteration's cost
        assert np.sum(x.costs[0]) == pytest.approx(mh["costs"][x.iteration], rel=1e-14)
    for leaf in LEAVES:
        params = rec.parameters.get(f"/executor_{leaf}")
        assert params is not None, sorted(rec.parameters)
        assert (params["executor_id"], params["run_id"]) == (f"robot_{leaf}", run_id)
