"""Errors that leaked before: a cost constructor raising anything, a CSV demonstration with a
missing value or text in a number or another header, a misspelt variant, a learner saying "None"."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import run_launcher

from dmp_executor.demonstration import DemoError, read_csv

ROOT = Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "scripts" / "run_pipeline.py")]
EXPERIMENT = [sys.executable, str(ROOT / "scripts" / "run_experiment.py")]


@pytest.fixture
def broken_cost_task(tmp_path):
    (tmp_path / "broken_cost.py").write_text(
        textwrap.dedent(
            """
            class Broken:
                PARAMS = ()
                TASK_FIELDS = ("via_point", "via_time")  # the discrete_2d file's

                def __init__(self, context):
                    raise RuntimeError("no licence server")

                def __call__(self, rollouts, theta):
                    raise AssertionError("never called")
            """
        )
    )
    task = tmp_path / "broken.yaml"
    task.write_text(
        (ROOT / "config" / "discrete_2d.yaml").read_text().replace("cost: via_point", "cost: broken_cost:Broken")
    )
    return task, os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])  # the plug-in's directory first


def test_run_experiment_refuses_a_cost_whose_constructor_raises_anything(broken_cost_task, tmp_path):
    task, path = broken_cost_task
    p = subprocess.run(
        EXPERIMENT + ["--task", str(task), "--updates", "1", "--out", str(tmp_path / "o.json")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": path},
    )
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "cost 'broken_cost:Broken'" in lines[0] and "RuntimeError: no licence server" in lines[0]


@pytest.mark.ros
def test_run_pipeline_refuses_a_cost_whose_constructor_raises_anything(broken_cost_task, ros_env):
    task, path = broken_cost_task
    p = run_launcher(RUN + ["--task", str(task), "--updates", "1", "--no-record"], {**ros_env, "PYTHONPATH": path}, 60)
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "cost 'broken_cost:Broken'" in lines[0] and "RuntimeError: no licence server" in lines[0]
    assert "[learner]" not in p.stdout  # refused before any node started


@pytest.mark.parametrize(
    "text,message",
    [
        ("time,a,b\n0.0,1.0,2.0\n0.1,,2.0\n", r"line 3 \(sample 1\), column 2 \('a'\): a missing value"),
        ("time,a,b\n0.0,1.0,2.0\n0.1,1.5,abc\n", r"line 3 \(sample 1\), column 3 \('b'\): 'abc' is not a number"),
        ("# a comment\ntime,a\n0.0,1.0\n0.1\n", r"line 4: 1 values, the header has 2"),
        ("s,a\n0.0,1.0\n0.1,1.1\n", r"line 1: the header must be 'time,<joint>,…'.*time or t\), got 's,a'"),
        ("a,time\n0.0,1.0\n0.1,1.1\n", r"line 1: the header must be 'time,<joint>,…'"),
    ],
)
def test_a_bad_csv_demonstration_names_the_line_and_the_column(text, message, tmp_path):
    path = tmp_path / "demo.csv"
    path.write_text(text)
    with pytest.raises(DemoError, match=message):
        read_csv(path)


@pytest.mark.parametrize("script", [RUN, EXPERIMENT])
def test_a_misspelt_variant_gets_a_did_you_mean(script):
    p = subprocess.run(script + ["--variant", "pibbcma"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "got 'pibbcma' (did you mean 'pibb-cma'?)" in p.stderr, p.stderr


@pytest.mark.ros
def test_the_learner_says_not_converged_instead_of_none(ros_env):
    p = run_launcher(RUN + ["--task", "discrete_2d", "--updates", "1", "--no-record"], ros_env, 90)
    assert p.returncode == 0, p.stdout[-2000:]
    done = [line for line in p.stdout.splitlines() if "[learner]" in line and " done: " in line]
    assert len(done) == 1 and "not converged" in done[0] and "None" not in done[0], done
