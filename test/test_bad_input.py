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

from pi2_bringup.launcher import find_executable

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
        (["--robot", "sim", "--sim-model", "/nonexistent"], ["--sim-model", "the file '/nonexistent' does not exist"]),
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


@pytest.mark.parametrize("script", ["run_pipeline.py", "run_experiment.py"])
def test_a_number_that_yaml_reads_as_text_says_how_to_write_it(script, ros_env, tmp_path):
    """PyYAML (YAML 1.1) reads ``1e4`` as the string '1e4': the message says to write 1.0e+4."""
    task = tmp_path / "task.yaml"
    text = (ROOT / "config" / "discrete_2d.yaml").read_text()
    task.write_text(text.replace("lambda_init: 100.0", "lambda_init: 1e4"))
    args = ["--no-record"] if script == "run_pipeline.py" else ["--quiet", "--out", str(tmp_path / "o.json")]
    p = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / script), "--task", str(task), "--updates", "1", *args],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2, p.stdout + p.stderr
    assert "lambda_init" in p.stderr and "(YAML reads 1e4 as a string, not a number: write 1.0e+4)" in p.stderr


HAND_STARTED = [  # package, executable, a misspelled parameter, the name it should suggest
    ("pi2_learner", "learner", "lamda_init:=10", "lambda_init"),
    ("pi2_learner", "coordinator", "retry_timout:=1.0", "retry_timeout"),
    ("dmp_executor", "executor", "latensy:=0.1", "latency"),
    ("dmp_executor", "robot_executor", "position_tolerence:=0.01", "position_tolerance"),
    ("pi2_recording", "recorder", "compresion:=none", "compression"),
    ("sim_robot", "sim_arm", "real_time_factr:=1.0", "real_time_factor"),
]


@pytest.mark.parametrize("pkg,exe,param,near", HAND_STARTED, ids=[h[1] for h in HAND_STARTED])
def test_a_node_started_by_hand_refuses_an_unknown_parameter_with_the_launchers_words(pkg, exe, param, near, ros_env):
    """``lib/<pkg>/<exe> --ros-args -p lamda_init:=10`` (as ``ros2 run`` starts it): exit 2 and the
    launcher's message, word for word (rclpy alone would ignore the name)."""
    from pi2_bringup.preflight import NODE_TABLES, check_node_args
    from pi2_msgs_py.params import ParamError

    # the learner as the docs show it; the others with a task file, whose /** section holds the
    # learner's lambda_init too (another node's name there is fine)
    args = ["--params-file", D3, "-p", param] if exe not in ("learner", "sim_arm") else ["-p", param]
    p = subprocess.run(
        [str(find_executable(pkg, exe)), "--ros-args", *args], env=ros_env, capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    line = f"error: unknown parameter {param.split(':=')[0]!r} of the {exe} ({pkg}/{exe}); did you mean {near!r}?"
    assert line in p.stderr.splitlines(), p.stderr
    if (pkg, exe) in NODE_TABLES:  # the launcher checks this node: its words are these
        with pytest.raises(ParamError) as refused:
            check_node_args(pkg, exe, exe, args)
        assert f"error: {refused.value}" == line


def test_a_name_in_a_nodes_own_params_file_section_must_be_its_own(ros_env, tmp_path):
    """A ``learner:`` section is the learner's alone: a name it does not take is refused by the node
    and by the launcher alike; a ``/**`` section may hold other nodes' names (lambda_init for all)."""
    from pi2_bringup.preflight import check_node_args
    from pi2_msgs_py.params import ParamError

    own = tmp_path / "own.yaml"
    own.write_text("learner:\n  ros__parameters:\n    retry_timeout: 1.0\n")
    args = ["--params-file", D3, "--params-file", str(own)]
    p = subprocess.run(
        [str(find_executable("pi2_learner", "learner")), "--ros-args", *args],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2, p.stdout + p.stderr
    with pytest.raises(ParamError) as refused:
        check_node_args("pi2_learner", "learner", "learner", args)
    assert f"error: {refused.value}" in p.stderr.splitlines(), p.stderr
    assert str(own) in str(refused.value) and "'retry_timeout'" in str(refused.value)
    check_node_args("pi2_learner", "coordinator", "coordinator", args)  # the coordinator takes it


def test_the_documented_bad_variant_command_says_what_the_page_says(ros_env):
    """docs/howto/run_beside_other_nodes.md: block bad-variant as written exits 2 with the line of block
    bad-variant-says."""
    from doc_commands import command, run

    p = run("bad-variant", ROOT, ros_env, timeout=60)
    assert p.returncode == 2, p.stdout + p.stderr
    assert command("bad-variant-says").strip() in p.stderr.splitlines(), p.stderr
    assert "Traceback" not in p.stderr
