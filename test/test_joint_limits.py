"""Joint limits of a task: parsed from the task fields, checked per movement."""

import numpy as np
import pytest
from core_helpers import TASK_PARAMS

from dmp_executor.joint_limits import JointLimits
from dmp_executor.task import Task, TaskError


def _limits(**fields):
    return JointLimits.from_fields(2, fields)


def test_no_fields_no_bounds():
    lim = _limits()
    assert not lim.bounded
    p = np.full((3, 5, 2), 1e9)
    assert not lim.violations(p, p, p).any()


def test_each_bound_flags_only_the_movement_beyond_it():
    lim = _limits(position_min=[-1, -2], position_max=[1, 2], velocity_max=[3, 3], acceleration_max=[10, 10])
    K, N = 5, 4
    p, v, a = np.zeros((K, N, 2)), np.zeros((K, N, 2)), np.zeros((K, N, 2))
    p[1, 2, 0] = -1.0001  # below position_min of DOF 0
    p[2, 3, 1] = 2.0001  # above position_max of DOF 1
    v[3, 0, 1] = -3.5  # |q̇| beyond velocity_max
    a[4, 1, 0] = 10.5  # |q̈| beyond acceleration_max
    assert lim.violations(p, v, a).tolist() == [False, True, True, True, True]
    p[0, 0] = [1.0, 2.0]  # on the bound is inside
    assert not lim.violations(p)[0]
    assert lim.violations(p).tolist() == [False, True, True, False, False]  # positions only


@pytest.mark.parametrize(
    "fields, words",
    [
        ({"position_min": [0.0]}, "task.position_min must have 2"),
        ({"position_min": [1, 0], "position_max": [0, 1]}, "below task.position_max"),
        ({"velocity_max": [1, 0]}, "task.velocity_max must be > 0"),
    ],
)
def test_bad_limits_name_the_field(fields, words):
    with pytest.raises(ValueError, match=words):
        _limits(**fields)


def test_task_carries_its_limits_and_gives_them_back():
    params = {**TASK_PARAMS["discrete_2d"], "task.position_min": [-0.5, -0.5], "task.position_max": [1.5, 1.5]}
    task = Task.from_params(params)
    assert task.limits.position_max.tolist() == [1.5, 1.5] and task.limits.velocity_max is None
    again = Task.from_params(task.to_params())
    assert again.limits.to_fields() == task.limits.to_fields()
    assert not Task.from_params(TASK_PARAMS["discrete_2d"]).limits.bounded
    with pytest.raises(TaskError, match="task.position_max must have 2"):
        Task.from_params({**TASK_PARAMS["discrete_2d"], "task.position_max": [1.0]})
