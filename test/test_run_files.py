"""Two runs never write one file (issue: never lose a run): default names unique per run (the run
id in the name), an existing file refused unless --overwrite, recordings and results created
exclusively (O_EXCL) by the recorder, the learner and run_experiment.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import run_launcher

from pi2_bringup.launcher import find_executable
from pi2_recording.reader import read_metadata
from pi2_recording.writer import BagWriter

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
EXPERIMENT = [sys.executable, str(ROOT / "scripts" / "run_experiment.py")]


def test_an_exclusive_bag_writer_never_opens_an_existing_file(tmp_path):
    path = tmp_path / "a.mcap"
    path.write_bytes(b"someone else's")
    with pytest.raises(FileExistsError):
        BagWriter(path, exclusive=True)
    assert path.read_bytes() == b"someone else's"
    BagWriter(tmp_path / "b.mcap", exclusive=True).close()
    assert read_metadata(tmp_path / "b.mcap") is not None


def test_run_experiment_refuses_an_existing_out_unless_overwrite(tmp_path):
    out = tmp_path / "r.json"
    out.write_text("{}")
    args = ["--task", "discrete_2d", "--updates", "2", "--rollouts", "4", "--quiet", "--out", str(out)]
    p = subprocess.run(EXPERIMENT + args, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "exists already (--overwrite replaces it)" in p.stderr, p.stderr
    assert out.read_text() == "{}"
    p = subprocess.run(EXPERIMENT + args + ["--overwrite"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert len(json.loads(out.read_text())["runs"][0]["costs"]) == 3


@pytest.mark.ros
def test_two_runs_started_at_once_with_the_same_settings_write_two_files(ros_env, tmp_path):
    env = {**ros_env, "PI2_RUNS_DIR": str(tmp_path)}
    args = ["--task", "discrete_2d", "--updates", "3", "--seed", "4"]
    procs = [
        subprocess.Popen(RUN + args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=180)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], "\n".join(o[-2000:] for o in outs)
    files = sorted(tmp_path.glob("discrete_2d_pibb-cma_s4_*.mcap"))
    assert len(files) == 2, files
    ids = {read_metadata(f)["pi2_run"]["run_id"] for f in files}
    assert len(ids) == 2 and all(f.stem.endswith(f"_{read_metadata(f)['pi2_run']['run_id']}") for f in files)
    for f in files:  # each result beside its recording, of its own run
        assert json.loads(f.with_suffix(".json").read_text())["runs"][0]["run_id"] == f.stem.rsplit("_", 1)[1]


@pytest.mark.ros
def test_an_existing_recording_or_result_is_refused_before_anything_starts_unless_overwrite(ros_env, tmp_path):
    rec = tmp_path / "run.mcap"
    rec.write_bytes(b"an earlier run")
    p = run_launcher(RUN + ["--task", "discrete_2d", "--updates", "2", "--record", str(rec)], ros_env, 60)
    assert p.returncode == 2 and p.stderr.strip() == (
        f"error: --record: {str(rec)!r} exists already (--overwrite replaces it)"
    ), p.stderr
    assert rec.read_bytes() == b"an earlier run" and "[learner]" not in p.stdout
    res = tmp_path / "run.json"  # the result beside a recording that does not exist yet
    res.write_text("{}")
    rec.unlink()
    p = run_launcher(RUN + ["--task", "discrete_2d", "--updates", "2", "--record", str(rec)], ros_env, 60)
    assert p.returncode == 2 and "the result beside the recording" in p.stderr and "exists already" in p.stderr
    assert res.read_text() == "{}" and not rec.exists()
    p = run_launcher(
        RUN + ["--task", "discrete_2d", "--updates", "2", "--record", str(rec), "--overwrite"], ros_env, 90
    )
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr
    assert read_metadata(rec)["pi2_run"]["end"] == "completed"
    assert len(json.loads(res.read_text())["runs"][0]["costs"]) == 3


@pytest.mark.ros
@pytest.mark.parametrize("node", ["learner", "recorder"])
def test_a_node_started_by_hand_refuses_a_file_that_exists(node, ros_env, tmp_path):
    """The recorder and the learner create their files exclusively themselves too (O_EXCL): a
    second run given the same name refuses to start, exit 2, and the file stays as it was."""
    path = tmp_path / ("r.json" if node == "learner" else "r.mcap")
    path.write_text("taken")
    param = "result_file" if node == "learner" else "path"
    package = "pi2_learner" if node == "learner" else "pi2_recording"
    cmd = [str(find_executable(package, node)), "--ros-args", "-p", f"{param}:={path}"]
    p = subprocess.run(cmd, env=ros_env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stdout + p.stderr
    assert f"parameter {param!r}: {str(path)!r} exists already" in p.stderr and "overwrite:=true" in p.stderr
    assert path.read_text() == "taken"
    assert not os.path.exists(str(path) + ".tmp")
