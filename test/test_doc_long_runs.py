"""The documentation's long commands, run as written and stopped as a user stops them.

A learning run of 500 or 1000 updates (minutes), the paper's whole reproduction (about 10 min) and a
run across machines are run exactly as their page writes them, each in a temporary copy of the
workspace (doc_commands.workspace; ``runs/`` there is where run_pipeline.py records by default, as in
a checkout), and stopped with SIGINT, as Ctrl-C in its terminal stops it, once its first progress
line appears.  What each test checks is what the page says of the command and of a stop: the exit
code (130), one line saying it was interrupted and no traceback, and the recording finalized (a
seeking reader opens it) and saying how the run ended; then the numbers and lines the page states
(the resumed update, the faster executor's share, the executors' exit code).

Multi-line blocks are run a line at a time in one shell each (after the block's ``source
scripts/env.sh``), because each line of these blocks is a command of its own a user starts and stops.
"""

from __future__ import annotations

import os
import re
import signal
import stat
import subprocess
import time
import uuid
from pathlib import Path

import pytest
from doc_commands import command, run_until, workspace

from pi2_analysis import load_run
from pi2_recording.reader import is_finalized, read_metadata

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PROGRESS = r"\]: update \d+/\d+: cost"  # the learner's progress line, as run_pipeline.py prints it


def _lines(block: str) -> list[str]:
    """A block's commands: continuation lines joined, comment and blank lines left out."""
    text = re.sub(r"\\\n\s*", "", block)
    return [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]


def _env(ros_env: dict, cwd: Path) -> dict:
    """The test's isolated environment, with ``runs/`` of the workspace as the default recordings
    directory (a checkout's runs/; doc_commands.workspace leaves the repository's out)."""
    return dict(ros_env, PI2_RUNS_DIR=str(cwd / "runs"))


def assert_clean_stop(p, recording: Path | None = None) -> dict:
    """A run stopped by SIGINT: exit 130, run_pipeline.py's one line, no traceback; its recording
    finalized and saying the run was interrupted.  Returns the recording's ``pi2_run`` metadata."""
    text = p.stdout + p.stderr
    assert p.interrupted, f"it ended before its progress line: exit {p.returncode}\n{text[-3000:]}"
    assert p.returncode == 128 + signal.SIGINT, f"exit {p.returncode}\n{text[-3000:]}"
    assert "Traceback" not in text, text[-4000:]
    if recording is None:
        return {}
    assert "interrupted (signal 2); every node stopped" in p.stderr, p.stderr[-2000:]
    with open(recording, "rb") as f:
        assert is_finalized(f), f"{recording} is not finalized"
    run = read_metadata(recording)["pi2_run"]
    assert run["end"] == "interrupted" and run["ended_at"], run
    return run


def _recordings(cwd: Path) -> list[Path]:
    return sorted((cwd / "runs").glob("*.mcap"), key=lambda p: p.stat().st_mtime)


def test_resume_after_a_crash_as_written(ros_env, tmp_path):
    """docs/howto/resume_after_a_crash.md, block resume: the first command checkpoints the run (a
    file of mode 0600) and is stopped at its first progress line; the second continues it, saying
    where, with the same run id, into a recording of its own."""
    cwd = workspace(tmp_path / "ws")
    env = _env(ros_env, cwd)
    source, first, again = _lines(command("resume"))
    assert source == "source scripts/env.sh"

    p = run_until(f"{source}\n{first}", cwd, env, PROGRESS, timeout=180)
    (rec1,) = _recordings(cwd)
    run1 = assert_clean_stop(p, rec1)
    ckpt = cwd / "runs" / "my.ckpt"
    assert ckpt.is_file() and stat.S_IMODE(ckpt.stat().st_mode) == 0o600

    p = run_until(f"{source}\n{again}", cwd, env, PROGRESS, timeout=180)
    rec2 = _recordings(cwd)[-1]
    run2 = assert_clean_stop(p, rec2)
    said = re.search(r"resuming run (\w+): (\d+) of 1000 updates done, continuing with update (\d+)", p.stdout)
    assert said, p.stdout[-3000:]
    assert said.group(1) == run1["run_id"] == run2["run_id"] and rec2 != rec1
    assert int(said.group(2)) >= 1 and int(said.group(3)) == int(said.group(2)) + 1
    # both the launcher (its first line) and the learner say it
    assert p.stdout.count(said.group(0)) == 2, p.stdout[-3000:]


def test_the_readmes_one_screen_as_written(ros_env, tmp_path):
    """README.md, block one-screen, a line at a time: the run through ROS 2 (500 updates, 2
    executors) and the in-process run of every task and variant (60 runs of 1000 updates) are stopped
    at their first progress line, each cleanly (the in-process one writes no result file); the
    analysis then reads the interrupted recording and writes the summary table, the per-update CSV
    and the cost, exploration and trajectory plots."""
    cwd = workspace(tmp_path / "ws")
    env = _env(ros_env, cwd)
    source, pipeline, experiment, analyse = _lines(command("one-screen"))
    assert source.split("#")[0].strip() == "source scripts/env.sh"

    p = run_until(f"{source}\n{pipeline}", cwd, env, PROGRESS, timeout=180)
    assert "2 executor(s) here" in p.stdout, p.stdout[-2000:]
    (rec,) = _recordings(cwd)
    run = assert_clean_stop(p, rec)
    assert rec.name.startswith("rhythmic_2d_pi2-cma_s1_") and run["run_id"] in rec.name  # <task>_<variant>_s<seed>

    p = run_until(f"{source}\n{experiment}", cwd, env, r"^discrete_2d pi2 seed=1 update 1/1000: cost", timeout=120)
    assert_clean_stop(p)
    assert "interrupted (signal 2): no result written" in p.stderr and not (cwd / "runs" / "all.json").exists()

    p = run_until(f"{source}\n{analyse}", cwd, env, lambda out, err: False, timeout=120)
    assert p.returncode == 0 and "Traceback" not in p.stdout + p.stderr, p.stdout[-2000:] + p.stderr[-2000:]
    out = cwd / "runs" / "analysis"
    made = sorted(f.name for f in out.iterdir())
    assert {"summary.md", "summary.csv"} <= set(made), made
    assert any(n.endswith(".csv") and n != "summary.csv" for n in made), made  # the per-update CSV
    for kind in ("cost", "exploration", "trajectory"):
        assert any(kind in n and n.endswith(".png") for n in made), (kind, made)
    assert "rhythmic_2d" in (out / "summary.md").read_text()


def test_two_executors_of_different_speeds_as_written(ros_env, tmp_path):
    """docs/howto/run_across_machines.md, block executors-latency: 1000 updates with executors of 10
    and 50 ms per rollout, stopped at the first progress line, which says the time left (the page:
    about 16 min; here within a factor of 2.5, the machine being shared); the recording holds both
    executors' latencies, and the faster executor was handed most of the rollouts (more than twice
    the slower one's)."""
    cwd = workspace(tmp_path / "ws")
    (cmd,) = _lines(command("executors-latency"))
    assert "about 16 min" in command("executors-latency")
    p = run_until(cmd, cwd, _env(ros_env, cwd), PROGRESS, timeout=180)
    (rec,) = _recordings(cwd)
    assert_clean_stop(p, rec)
    left = re.search(r"update 1/1000: cost .*, ~(\d+) min \d+ s left", p.stdout)
    assert left and 16 / 2.5 <= int(left.group(1)) <= 16 * 2.5, p.stdout[-2000:]
    meta = read_metadata(rec)
    latency = {meta[f"parameters:/executor_{i}"]["latency"] for i in (0, 1)}
    assert latency == {"0.01", "0.05"} and meta["parameters:/executor_0"]["latency"] == "0.01"
    shares = load_run(rec).rollouts_per_executor()
    fast = sum(n for e, n in shares.items() if e.startswith("executor_0"))
    slow = sum(n for e, n in shares.items() if e.startswith("executor_1"))
    assert fast > 2 * slow > 0, shares


def _first_run_progressed(runs: Path):
    """True once a run's log (run_pipeline.py's output), written from now on, has a progress line."""
    since = time.time()

    def ready(_out: str, _err: str) -> bool:
        logs = [log for log in runs.glob("*.log") if log.stat().st_mtime > since]
        return any(re.search(PROGRESS, log.read_text(errors="replace")) for log in logs)

    return ready


def test_the_papers_reproduction_as_written(ros_env, tmp_path):
    """docs/tutorials/reproduce_the_paper.md, block paper-reproduce, a line at a time (each about 10
    min, the second more): stopped with SIGINT once its first run's progress line appears, it stops
    that run (SIGTERM to its launcher, which stops its nodes), says so, writes no report and exits
    130; the run's recording in runs/reproduction/ is finalized and says it was interrupted, and its
    log has no traceback.  Its ROS domain is the environment's (scripts/env.sh), not a fixed one."""
    cwd = workspace(tmp_path / "ws")
    env = _env(ros_env, cwd)
    runs = cwd / "runs" / "reproduction"
    lines = _lines(command("paper-reproduce"))
    assert [line.split("#")[0].split() for line in lines] == [
        ["python", "scripts/reproduce_paper.py"],
        ["python", "scripts/reproduce_paper.py", "--lambda-sweep"],
    ]
    for line in lines:
        p = run_until(f"source scripts/env.sh\n{line}", cwd, env, _first_run_progressed(runs), timeout=180)
        assert_clean_stop(p)
        assert f"recordings in {runs}; report in {runs / 'report'}" in p.stdout, p.stdout[-2000:]
        assert f"[1/20] discrete_2d pi2: started (domain {env['ROS_DOMAIN_ID']})" in p.stdout, p.stdout[-2000:]
        assert "reproduce_paper: interrupted; no report written" in p.stderr, p.stderr[-2000:]
        assert not (runs / "report" / "report.md").exists()
        log = (runs / "discrete_2d_pi2.log").read_text()
        assert "Traceback" not in log and "every node stopped" in log, log[-3000:]
        with open(runs / "discrete_2d_pi2.mcap", "rb") as f:
            assert is_finalized(f)
        assert read_metadata(runs / "discrete_2d_pi2.mcap")["pi2_run"]["end"] == "interrupted"


@pytest.fixture
def star():
    """The learning host and two robot hosts as network namespaces joined through a bridge, sealed
    (test_multihost.py's; skipped, saying why, where namespaces cannot be made)."""
    from test_multihost import _netns_helper

    netns = _netns_helper()
    try:
        topology = netns.make_star(f"pi2dc{os.getpid()}_{uuid.uuid4().hex[:6]}", leaves=("a", "b"))
    except netns.NetnsUnavailable as exc:
        pytest.skip(str(exc))
    try:
        yield topology
    finally:
        left = topology.delete()
        assert not left, f"namespaces left behind: {left}"


def test_a_run_across_machines_as_written(star, ros_env, tmp_path):
    """docs/howto/run_across_machines.md, block across-machines: the learning host's command in one
    network namespace, the robot host's in each of two others (the second host's names robot2 for
    robot1), every host with the page's settings (ROS_DOMAIN_ID=42, SUBNET discovery; UDP only, so
    that no Fast DDS shared memory joins them past the namespaces, which reach nothing else).  The
    learning host waits for both executors, learns, and is stopped at its first progress line:
    cleanly, into runs/myrun.mcap, finalized, in which both robots were handed rollouts; the
    executors then stop on Ctrl-C with exit 130."""
    cwd = workspace(tmp_path / "ws")
    env = dict(_env(ros_env, cwd), ROS_DOMAIN_ID="42", ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    env.pop("ROS_STATIC_PEERS", None)
    learning, robot = _lines(command("across-machines"))
    robots = {"a": robot, "b": robot.replace("robot1", "robot2")}
    assert robots["a"] != robots["b"] and "runs/myrun.mcap" in learning
    assert star.check_sealed() == []
    executors, logs = {}, {}
    try:
        for leaf, cmd in robots.items():
            logs[leaf] = tmp_path / f"robot_{leaf}.log"
            with open(logs[leaf], "w") as log:  # a file: a full pipe would block it
                executors[leaf] = subprocess.Popen(
                    star.exec(leaf, ["bash", "-c", f"set -euo pipefail\nsource scripts/env.sh\n{cmd}"]),
                    cwd=cwd,
                    env=env,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,
                )
        p = run_until(
            f"source scripts/env.sh\n{learning}", cwd, env, PROGRESS, timeout=180, prefix=star.exec("hub", [])
        )
        robot_logs = "".join(f"\n[{leaf}] {log.read_text()[-1500:]}" for leaf, log in logs.items())
        assert p.interrupted, p.stdout[-3000:] + p.stderr[-2000:] + robot_logs
        assert_clean_stop(p, cwd / "runs" / "myrun.mcap")
        assert "0 executor(s) here, 2 elsewhere" in p.stdout and "ROS_DOMAIN_ID=42" in p.stdout, p.stdout[-3000:]
        assert "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET" in p.stdout
        shares = load_run(cwd / "runs" / "myrun.mcap").rollouts_per_executor()
        for name in ("robot1", "robot2"):
            assert sum(n for e, n in shares.items() if e.startswith(name)) > 0, shares
        for leaf, e in executors.items():
            assert e.poll() is None, f"robot host {leaf} exited: {logs[leaf].read_text()[-2000:]}"
    finally:
        for e in executors.values():
            if e.poll() is None:
                os.killpg(e.pid, signal.SIGINT)
        codes = {}
        for leaf, e in executors.items():
            try:
                codes[leaf] = e.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(e.pid, signal.SIGKILL)
                codes[leaf] = e.wait()
    assert star.check_sealed() == []
    for leaf, log in logs.items():
        text = log.read_text()
        assert codes[leaf] == 128 + signal.SIGINT and "Traceback" not in text, (leaf, codes[leaf], text[-2000:])
        assert f"executor robot{'1' if leaf == 'a' else '2'}" in text and "ready" in text, text[-2000:]
