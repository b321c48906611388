"""Bad parameters at start, for every node and the launcher: a non-zero exit and a message that
names the parameter, the value and what is allowed; the launcher reports it and leaves nothing
running."""

from __future__ import annotations

import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from conftest import run_launcher

from pi2_learner.launcher import find_executable

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
D3 = str(ROOT / "config" / "discrete_3d.yaml")
R2 = str(ROOT / "config" / "rhythmic_2d.yaml")

CASES = [  # node, arguments, words the message must contain
    ("learner", ["-p", "variant:=foo"], ["variant", "foo", "pi2, pi2-cma, pibb, pibb-cma, cma-es"]),
    ("learner", ["-p", "n_rollouts:=1"], ["n_rollouts", "got 1", "an integer in [2, 1000000]"]),
    ("learner", ["-p", "task.n_kernels:=0"], ["task.n_kernels", "got 0", "an integer in [1, 1000]"]),
    ("learner", ["-p", "lambda_init:=0.0"], ["lambda_init", "got 0.0", "a number > 0"]),
    ("learner", ["-p", "lambda_init:=-1"], ["lambda_init", "got -1", "a number > 0"]),  # the sign, not the type
    ("learner", ["-p", "updates:=0"], ["updates", "got 0", "an integer in [1, 100000000]"]),
    ("learner", ["-p", "variant:=cma-es", "-p", "n_rollouts:=3"], ["n_rollouts", "3", ">= 4"]),
    ("learner", ["-p", "theta_init:=[1.0, 2.0]"], ["theta_init", "30", "2"]),
    ("learner", ["--params-file", D3, "-p", "task.via_point:=[0.1]"], ["task.via_point", "3 values", "[0.1]"]),
    ("learner", ["--params-file", R2, "-p", "task.amplitude:=[1.0, 0.5, 0.2]"], ["task.amplitude", "2 values", "0.2"]),
    ("learner", ["-p", "task.kind:=spiral"], ["task.kind", "spiral", "discrete, rhythmic"]),
    ("executor", ["--params-file", D3, "-p", "task.goal:=[0.0, 0.0, 0.0]"], ["goal", "start", "DOF"]),
    ("executor", ["-p", "publish_trajectories:=some"], ["publish_trajectories", "some", "all, none"]),
    ("executor", ["-p", "executor_id:=robot 1"], ["executor_id", "'robot 1'", "[A-Za-z0-9_-]"]),
    ("executor", ["-p", "batch:=-1"], ["batch", "got -1", "an integer in [0, 1000000]"]),
    ("executor", ["-p", "latency:=-1"], ["latency", "got -1", "a number in [0, 3600]"]),
    ("coordinator", ["-p", "retry_timeout:=-1.0"], ["retry_timeout", "got -1.0", "a number in [0.01, 3600]"]),
    ("recorder", ["-p", "compression:=gzip"], ["compression", "gzip", "zstd, none"]),
    ("recorder", ["-p", "path:=/proc/no/such/dir/x.mcap"], ["path", "/proc/no/such/dir/x.mcap"]),
    ("learner", ["--params-file", "/no/such/file.yaml"], ["params file", "/no/such/file.yaml"]),
]


@pytest.mark.parametrize("node,args,words", CASES, ids=[f"{n}:{' '.join(a)[-40:]}" for n, a, _ in CASES])
def test_a_node_refuses_a_bad_parameter_at_start(node, args, words, ros_env):
    pkg = {"executor": "dmp_executor", "recorder": "pi2_recording"}.get(node, "pi2_learner")
    p = subprocess.run(
        [str(find_executable(pkg, node)), "--ros-args", *args], env=ros_env, capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    for w in words:
        assert w in p.stderr, (w, p.stderr)


def test_a_malformed_params_file_is_refused(ros_env, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    lambda_init: [oops\n")
    p = subprocess.run(
        [str(find_executable("pi2_learner", "learner")), "--ros-args", "--params-file", str(bad)],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and str(bad) in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize(
    "args,words",
    [
        (["--params-file", "BAD"], ["params file", "bad.yaml", "not valid YAML"]),
        (["-p", "updates:=0"], ["parameter 'updates'", "got 0", "an integer in [1, 100000000]"]),
    ],
)
def test_the_launcher_refuses_a_bad_parameter_before_any_node_starts(args, words, ros_env, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters: {lambda_init: [oops\n")
    ns = f"bad_{uuid.uuid4().hex[:8]}"
    args = [str(bad) if a == "BAD" else a for a in args]
    p = run_launcher(
        [
            sys.executable,
            str(ROOT / "scripts" / "run_pipeline.py"),
            "--task",
            "discrete_2d",
            "--updates",
            "5",
            "--no-record",
            "--namespace",
            ns,
            *args,
        ],
        ros_env,
        timeout=60,
    )
    assert p.returncode == 2
    for w in words:
        assert w in p.stderr, (w, p.stderr)
    assert "run:" not in p.stdout and "[learner]" not in p.stdout  # nothing was started
    left = subprocess.run(["pgrep", "-f", ns], capture_output=True, text=True).stdout.split()
    assert left == []


@pytest.mark.parametrize(
    "args,words",
    [
        (["--task", "/no/such/task.yaml"], ["/no/such/task.yaml", "no such file", "discrete_2d, discrete_3d"]),
        (["--variant", "foo"], ["--variant", "foo", "pibb-cma"]),
        (["--executors", "0"], ["--executors", "0"]),
        (["--domain-id", "250"], ["domain_id", "0..232", "250"]),
    ],
)
def test_the_launcher_refuses_bad_arguments_before_starting_anything(args, words, ros_env):
    p = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "run_pipeline.py"), *args],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2
    for w in words:
        assert w in p.stderr, (w, p.stderr)
