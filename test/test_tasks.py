"""Task construction from plain parameters (task.py): the four reference tasks, validation of bad
input (TaskError naming the field and what is allowed), the to_params round trip, params files."""

from __future__ import annotations

import json
from pathlib import Path

import core_helpers as H
import numpy as np
import pytest

from dmp_executor import DiscreteDmp, RhythmicDmp, Task, TaskError, load_task
from dmp_executor.task import read_params_file

CONFIG = Path(__file__).resolve().parents[1] / "config"


def _mod(name, **changes):
    """Reference task parameters with fields changed (``...`` removes a field)."""
    p = H.task_params(name)
    for k, v in changes.items():
        if v is ...:
            p.pop("task." + k, None)
        else:
            p["task." + k] = v
    return p


# ---------------------------------------------------------------------------------------------
# The four tasks
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", H.TASK_NAMES)
def test_reference_tasks_build_with_the_papers_settings(name):
    task = Task.from_params(H.task_params(name))
    J = int(name[-2])
    assert task.name == name and task.kind == name.split("_")[0]
    assert task.joint_names == tuple(H.TASK_PARAMS[name]["task.joint_names"])
    assert task.dmp.n_dofs == J and task.dmp.n_kernels == 10 and task.n_steps == 100
    assert task.n_params == 10 * J and task.dmp.duration == 1.0 and task.dmp.tau == 1.0
    assert (task.cost.q_e, task.cost.r_e, task.cost.penalty) == (1000.0, 1.0, 1e10)
    if task.kind == "discrete":
        assert isinstance(task.dmp, DiscreteDmp)
        np.testing.assert_array_equal(task.cost.via_point, H.TASK_PARAMS[name]["task.via_point"])
        assert task.dmp.times[task.cost.via_index] == pytest.approx(H.TASK_PARAMS[name]["task.via_time"])
        report = task.constraint_report(task.dmp.rollouts(np.zeros(task.n_params)).positions[0])
        assert set(report) == {"via_point_distance"} and report["via_point_distance"] > 0
    else:
        assert isinstance(task.dmp, RhythmicDmp)
        g = np.array(H.TASK_PARAMS[name]["task.baseline"])
        A = np.array(H.TASK_PARAMS[name]["task.amplitude"])
        np.testing.assert_allclose(task.cost.q_max, g + A / 2)
        np.testing.assert_allclose(task.cost.q_min, g - A / 2)
        report = task.constraint_report(task.dmp.rollouts(np.zeros(task.n_params)).positions[0])
        assert set(report) == {"limit_violation", "extremum_error"}
        assert report["limit_violation"] == 0.0  # it stays on the baseline
        assert report["extremum_error"] == pytest.approx(float(np.max(A / 2)))


def test_unprefixed_mapping_builds_the_same_task():
    p = H.task_params("discrete_3d")
    a = Task.from_params(p)
    b = Task.from_params({k[5:]: v for k, v in p.items()})
    assert a.to_params() == b.to_params()


def test_optional_fields_are_used():
    t = Task.from_params(
        _mod(
            "rhythmic_2d",
            n_kernels=6,
            n_steps=50,
            duration=2.0,
            q_e=10.0,
            r_e=3.0,
            penalty=1e6,
            substeps=4,
            amplitude_scale=[2.0, 0.5],
        )
    )
    assert (t.dmp.n_kernels, t.n_steps, t.dmp.duration, t.dmp.substeps) == (6, 50, 2.0, 4)
    assert (t.cost.q_e, t.cost.r_e, t.cost.penalty) == (10.0, 3.0, 1e6)
    np.testing.assert_array_equal(t.dmp.scale, [2.0, 0.5])
    d = Task.from_params(_mod("discrete_2d", joint_names=...))
    assert d.joint_names == ("joint_0", "joint_1")


@pytest.mark.parametrize("name", H.TASK_NAMES)
def test_to_params_round_trip_rebuilds_an_identical_task(name):
    task = H.cached_task(name)
    params = task.to_params()
    assert all(k.startswith("task.") for k in params)
    params = json.loads(json.dumps(params))  # what a recording stores
    again = Task.from_params(params)
    assert again.to_params() == task.to_params()
    assert (again.name, again.kind, again.joint_names) == (task.name, task.kind, task.joint_names)
    theta = np.random.default_rng(0).normal(0, 100, (5, task.n_params))
    np.testing.assert_array_equal(again.evaluate(theta)[1], task.evaluate(theta)[1])


@pytest.mark.parametrize("name", ["discrete_2d", "rhythmic_3d"])
def test_params_file_round_trip(tmp_path, name):
    yaml = pytest.importorskip("yaml")
    task = H.cached_task(name)
    nested: dict = {}
    for k, v in task.to_params().items():
        nested.setdefault("task", {})[k[5:]] = v
    doc = {"/**": {"ros__parameters": {**nested, "lambda_init": 100.0}}}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc))
    flat = read_params_file(path)
    assert flat["lambda_init"] == 100.0
    again = load_task(path)
    theta = np.random.default_rng(1).normal(0, 100, (3, task.n_params))
    np.testing.assert_array_equal(again.evaluate(theta)[1], task.evaluate(theta)[1])


def test_params_file_errors_name_the_file(tmp_path):
    with pytest.raises(TaskError, match="does not exist"):
        read_params_file(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(TaskError, match="not valid YAML"):
        read_params_file(bad)
    nop = tmp_path / "nop.yaml"
    nop.write_text("node:\n  task: {}\n")
    with pytest.raises(TaskError, match="ros__parameters"):
        read_params_file(nop)


@pytest.mark.parametrize("name", H.TASK_NAMES)
def test_config_files_if_present(name):
    path = CONFIG / f"{name}.yaml"
    if not path.exists():
        pytest.skip(f"{path} not written yet")
    task = load_task(path)
    assert task.kind == name.split("_")[0] and task.dmp.n_dofs == int(name[-2])
    assert task.dmp.n_kernels == 10 and task.n_steps == 100 and task.dmp.duration == 1.0


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------
def test_via_point_of_the_wrong_dimension():
    with pytest.raises(TaskError, match=r"via_point must have 2 values \(one per DOF.*\), got 3"):
        Task.from_params(_mod("discrete_2d", via_point=[0.1, 0.2, 0.3]))


def test_unknown_kind_lists_the_allowed_kinds():
    for kind in ("circular", None, ""):
        with pytest.raises(TaskError, match=r"task\.kind must be one of discrete, rhythmic.*got"):
            Task.from_params(_mod("discrete_2d", kind=kind))
    with pytest.raises(TaskError, match=r"task\.kind"):
        Task.from_params(_mod("discrete_2d", kind=...))


@pytest.mark.parametrize(
    "name, missing",
    [
        ("discrete_2d", "start"),
        ("discrete_2d", "goal"),
        ("discrete_2d", "via_point"),
        ("discrete_2d", "via_time"),
        ("rhythmic_2d", "baseline"),
        ("rhythmic_2d", "amplitude"),
    ],
)
def test_missing_required_field_is_named(name, missing):
    with pytest.raises(TaskError, match=rf"missing task field\(s\) task\.{missing}\b"):
        Task.from_params(_mod(name, **{missing: ...}))
    with pytest.raises(TaskError, match=rf"task\.{missing}\b"):
        Task.from_params(_mod(name, **{missing: []}))


def test_unknown_field_lists_the_allowed_fields():
    pattern = r"unknown task field\(s\) task\.via_point.*allowed:.*task\.amplitude"
    with pytest.raises(TaskError, match=pattern):
        Task.from_params(_mod("rhythmic_2d", via_point=[0.0, 0.0]))


def test_goal_equal_to_start_in_a_dof():
    with pytest.raises(TaskError, match=r"goal must differ from start.*DOF\(s\) \[1\]"):
        Task.from_params(_mod("discrete_2d", goal=[1.0, 0.0]))


@pytest.mark.parametrize("t_v", [0.0, 0.004, -0.3, 1.5, 1.01])
def test_via_time_outside_the_movement(t_v):
    with pytest.raises(TaskError, match=r"via_time must lie within .*\[0\.01, 1\] s, got"):
        Task.from_params(_mod("discrete_2d", via_time=t_v))


@pytest.mark.parametrize(
    "field, value, pattern",
    [
        ("goal", [1.0, 1.0, 1.0], r"goal must have 2 values"),
        ("amplitude", [1.0], r"amplitude must have 2 values"),
        ("amplitude", [1.0, -0.5], r"amplitude must be > 0"),
        ("amplitude_scale", [1.0, 1.0, 1.0], r"amplitude_scale must have 2 values"),
        ("joint_names", ["a"], r"joint_names must have 2 names"),
        ("n_kernels", 0, r"n_kernels"),
        ("n_steps", 1, r"n_steps"),
        ("duration", -1.0, r"duration"),
    ],
)
def test_bad_values_name_the_field_and_what_is_allowed(field, value, pattern):
    name = "rhythmic_2d" if field.startswith("amplitude") else "discrete_2d"
    with pytest.raises(TaskError, match=pattern):
        Task.from_params(_mod(name, **{field: value}))


@pytest.mark.parametrize(
    "field, value",
    [
        pytest.param("start", 0.0, id="start-scalar"),
        pytest.param("start", [0.0, 0.0, 0.0], id="start-3-values-for-2-dofs"),  # goal, via_point, names: 2
        pytest.param("via_time", "soon", id="via_time-string"),
        pytest.param("baseline", 0.5, id="baseline-scalar"),
    ],
)
def test_malformed_values_name_the_field(field, value):
    """A wrong type or length must be reported against the field that carries it."""
    name = "rhythmic_2d" if field == "baseline" else "discrete_2d"
    with pytest.raises(TaskError) as info:
        Task.from_params(_mod(name, **{field: value}))
    assert field in str(info.value), f"the message does not name {field!r}: {info.value}"


def test_numpy_arrays_are_accepted_like_lists():
    """Parameters may come from code as numpy arrays (e.g. a θ-sized config built in a script):
    they must build the same task (not fail with numpy's 'truth value of an array is ambiguous'),
    with the same costs and the same canonical parameters."""
    p = H.task_params("discrete_2d")
    arr = {k: (np.asarray(v) if k in ("task.start", "task.goal", "task.via_point") else v) for k, v in p.items()}
    task = Task.from_params(arr)
    assert task.to_params() == H.cached_task("discrete_2d").to_params()
    np.testing.assert_array_equal(
        task.evaluate(np.ones((1, task.n_params)))[1],
        H.cached_task("discrete_2d").evaluate(np.ones((1, task.n_params)))[1],
    )
