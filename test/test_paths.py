"""Files and paths (issue 12 §2): output paths checked at start with exit 2 and nothing computed or
created; the result beside the recording, no pi2_run_* directory left in the temp dir; the default
recordings under PI2_RUNS_DIR (the tests' own directory); stale Fast DDS files removed, files in use
kept; and the resume point said in the same words by the launcher and the learner."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from conftest import run_launcher

from dmp_executor.task import load_task
from pi2_learner.experiment import run_experiment
from pi2_learner.learning_run import LearningRun, resume_point
from pi2_learner.paths import PathError, check_output_path
from pi2_learner.variants import LEARNER_OPTIONS, variant_options

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
EXPERIMENT = [sys.executable, str(ROOT / "scripts" / "run_experiment.py")]
D2 = ROOT / "config" / "discrete_2d.yaml"
sys.path.insert(0, str(ROOT / "test" / "tools"))
import shm  # noqa: E402


def test_check_output_path(tmp_path):
    check_output_path(tmp_path / "x.json", "--out")  # an existing directory: fine
    check_output_path("", "--out")  # not given
    with pytest.raises(PathError, match=r"--record: the directory '.*/no/such' of '.*/no/such/x.mcap' does not exist"):
        check_output_path(tmp_path / "no" / "such" / "x.mcap", "--record")
    with pytest.raises(PathError, match="is a directory"):
        check_output_path(tmp_path, "--result")
    (tmp_path / "f").write_text("")
    with pytest.raises(PathError, match="does not exist"):
        check_output_path(tmp_path / "f" / "x.json", "--result")  # a file is no directory
    with pytest.raises(PathError, match="exists already"):
        check_output_path(tmp_path / "f", "--x", exists_ok=False)
    # one missing level may be made (runs/ of a fresh checkout), by the caller once all is checked
    assert check_output_path(tmp_path / "runs" / "x.mcap", "--record", one_new_directory=True) == tmp_path / "runs"
    with pytest.raises(PathError, match="does not exist"):
        check_output_path(tmp_path / "a" / "b" / "x.mcap", "--record", one_new_directory=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]  # nothing was created


@pytest.mark.parametrize("option", ["--record", "--result", "--checkpoint"])
def test_the_launcher_refuses_an_output_path_in_a_missing_directory(option, ros_env, tmp_path):
    target = tmp_path / "nonexistent_dir" / "sub" / "x.out"
    p = subprocess.run(
        RUN + ["--task", "discrete_2d", "--updates", "3", option, str(target)],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2
    assert p.stderr.startswith(f"error: {option}: the directory ") and "does not exist" in p.stderr
    assert "Traceback" not in p.stderr and "run:" not in p.stdout
    assert list(tmp_path.iterdir()) == []  # no directory made, no recording started


def test_run_experiment_refuses_its_output_before_computing(tmp_path):
    t0 = time.monotonic()
    p = subprocess.run(
        EXPERIMENT
        + [
            "--task",
            "all",
            "--variant",
            "all",
            "--updates",
            "1000",
            "--out",
            str(tmp_path / "missing" / "deeper" / "all.json"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and "error: --out: the directory" in p.stderr and "Traceback" not in p.stderr
    assert p.stdout == "" and time.monotonic() - t0 < 20  # 20 runs x 1000 updates were not computed
    p = subprocess.run(
        EXPERIMENT + ["--task", "discrete2d", "--out", str(tmp_path / "x.json")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and "discrete_2d, discrete_3d, rhythmic_2d, rhythmic_3d" in p.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.ros
def test_the_result_goes_beside_the_recording_and_nothing_stays_in_the_temp_dir(ros_env, tmp_path):
    env = dict(ros_env, TMPDIR=str(tmp_path / "tmp"))  # the launcher's temporary directory, to be seen
    (tmp_path / "tmp").mkdir()
    record = tmp_path / "run.mcap"
    p = run_launcher(
        RUN
        + [
            "--task",
            "discrete_2d",
            "--updates",
            "3",
            "--record",
            str(record),
            "--namespace",
            f"beside_{uuid.uuid4().hex[:6]}",
        ],
        env,
        timeout=120,
    )
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    result = json.loads((tmp_path / "run.json").read_text())["runs"][0]
    assert len(result["costs"]) == 4 and f"result: {tmp_path / 'run.json'}" in p.stdout
    assert "~" in p.stdout and " left" in p.stdout  # the progress line estimates the time left
    p = run_launcher(
        RUN
        + ["--task", "discrete_2d", "--updates", "2", "--no-record", "--namespace", f"notmp_{uuid.uuid4().hex[:6]}"],
        env,
        timeout=120,
    )
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    assert "result:" not in p.stdout  # read from a temporary directory ...
    assert list((tmp_path / "tmp").iterdir()) == []  # ... removed at the end


@pytest.mark.ros
def test_one_missing_directory_level_is_made_and_said(ros_env, tmp_path):
    p = run_launcher(
        RUN
        + [
            "--task",
            "discrete_2d",
            "--updates",
            "2",
            "--record",
            str(tmp_path / "runs" / "x.mcap"),
            "--namespace",
            f"newdir_{uuid.uuid4().hex[:6]}",
        ],
        ros_env,
        timeout=120,
    )
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    assert f"--record: created the directory {str(tmp_path / 'runs')!r}" in p.stdout
    assert sorted(f.name for f in (tmp_path / "runs").iterdir()) == ["x.json", "x.mcap"]


@pytest.mark.ros
def test_default_recordings_go_to_the_tests_own_directory_not_the_checkout(ros_env):
    runs_dir = Path(os.environ["PI2_RUNS_DIR"])
    assert runs_dir != ROOT / "runs" and runs_dir.is_dir()
    before = set(runs_dir.iterdir())
    p = run_launcher(
        RUN + ["--task", "discrete_2d", "--updates", "2", "--namespace", f"default_{uuid.uuid4().hex[:6]}"],
        ros_env,
        timeout=120,
    )
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    new = sorted(p.suffix for p in set(runs_dir.iterdir()) - before)
    assert new == [".json", ".mcap"]


@pytest.mark.ros
def test_a_checkpoint_made_in_process_resumes_through_ros_with_the_same_words_and_costs(ros_env, tmp_path):
    """The one checkpoint format: 3 of 5 updates in this process, the rest through ROS 2, the costs of
    an undisturbed run; launcher and learner describe the resume point alike."""
    task, updates = load_task(D2), 5
    options = variant_options("pibb-cma", {**{n: o.default for n, o in LEARNER_OPTIONS.items()}, "seed": 4})
    run = LearningRun(task, "pibb-cma", updates=updates, options=options, run_id="rckpt")
    while run.completed_updates < 3:
        _, c = task.evaluate(run.next_samples())
        run.tell(c)
    ck = tmp_path / "run.ckpt"
    run.save_checkpoint(ck)
    res = tmp_path / "r.json"
    p = run_launcher(
        RUN
        + [
            "--task",
            "discrete_2d",
            "--updates",
            str(updates),
            "--seed",
            "4",
            "--no-record",
            "--checkpoint",
            str(ck),
            "--resume",
            "--result",
            str(res),
            "--namespace",
            f"ckpt_{uuid.uuid4().hex[:6]}",
        ],
        ros_env,
        timeout=120,
    )
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    words = f"resuming run rckpt: {resume_point(3, updates)}"
    assert words == "resuming run rckpt: 3 of 5 updates done, continuing with update 4"
    lines = p.stdout.splitlines()
    assert words in lines  # the launcher
    assert any(line.startswith("[learner]") and line.endswith(words) for line in lines), p.stdout  # the learner
    ref = run_experiment(task, "pibb-cma", seed=4, updates=updates, lambda_init=100.0, with_optimum=False)
    got = json.loads(res.read_text())["runs"][0]
    assert got["costs"] == ref.costs and got["final_theta"] == ref.final_theta


def test_stale_fast_dds_files_are_removed_and_files_in_use_kept(tmp_path):
    (tmp_path / "fastrtps_old").write_text("")  # there before: never touched
    before = shm.fastdds_files(tmp_path)
    for name in ("fastrtps_dead", "fastrtps_dead_el", "fastrtps_open", "sem.fastrtps_port7411_mutex"):
        (tmp_path / name).write_text("")
    (tmp_path / "unrelated").write_text("")
    held = open(tmp_path / "fastrtps_open")  # in use by this process
    try:
        assert shm.remove_stale(before, tmp_path, min_age=60.0) == []  # too young: perhaps being created
        removed = shm.remove_stale(before, tmp_path, min_age=0.0)
    finally:
        held.close()
    assert removed == ["fastrtps_dead", "fastrtps_dead_el", "sem.fastrtps_port7411_mutex"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fastrtps_old", "fastrtps_open", "unrelated"]
