"""The task as ROS 2 parameters (``task.*``), declared with descriptors by every node that needs
it.  Defaults are the paper's discrete 3-D task (config/discrete_3d.yaml) for the discrete
fields and the rhythmic 3-D task for the rhythmic ones; ``--params-file config/<task>.yaml``
sets them all.  Only the fields of ``task.kind`` are used.
"""
from __future__ import annotations

from rclpy.node import Node
from rclpy.parameter import Parameter

from pi2_msgs_py.ros_io import StartupError, declare

from .task import TASK_KINDS, Task, TaskError

__all__ = ["declare_task"]

_SPECS = [  # name, default, description, low, high
    ("name", "discrete_3d", "task name (for logs and recordings)", None, None),
    ("joint_names", ["joint_x", "joint_y", "joint_z"], "one joint name per DOF (J)", None, None),
    ("start", [0.0, 0.0, 0.0], "discrete: start position y0, J values", None, None),
    ("goal", [1.0, 0.5, 0.8], "discrete: goal g, J values (must differ from start)", None, None),
    ("via_point", [0.3, 0.7, 0.2], "discrete: via-point q_v of eq. (1), J values", None, None),
    ("via_time", 0.3, "discrete: via-point time t_v (s), a sample time", 0.0, 1e6),
    ("baseline", [0.0, 0.5, -0.5], "rhythmic: baseline g of the oscillation, J values", None, None),
    ("amplitude", [1.0, 0.6, 0.4], "rhythmic: amplitude A (peak to peak) of eq. (2), J values", None, None),
    ("amplitude_scale", None, "rhythmic: amplitude scaling r of the forcing, J values (default all 1)", None, None),
    ("n_kernels", 10, "D, kernels per DOF", 1, 1000),
    ("n_steps", 100, "N, time steps of the movement", 2, 100000),
    ("duration", 1.0, "movement duration T (s)", 1e-6, 1e6),
    ("q_e", 1000.0, "Q_e, weight of the squared acceleration", 0.0, 1e300),
    ("r_e", 1.0, "R_e, weight of θᵀθ", 0.0, 1e300),
    ("penalty", 1e10, "weight of the via-point / amplitude penalties", 0.0, 1e300),
    ("substeps", 10, "RK4 substeps per time step", 1, 10000),
    ("position_min", None, "joint position lower limits, J values (default: none)", None, None),
    ("position_max", None, "joint position upper limits, J values (default: none)", None, None),
    ("velocity_max", None, "joint speed limits |q̇|, J values (default: none)", None, None),
    ("acceleration_max", None, "joint acceleration limits |q̈|, J values (default: none)", None, None),
]
_ONLY = {"discrete": {"start", "goal", "via_point", "via_time"},
         "rhythmic": {"baseline", "amplitude", "amplitude_scale"}}


def declare_task(node: Node) -> Task:
    """Declare every ``task.*`` parameter on ``node`` and build the task; StartupError if invalid."""
    kind = declare(node, "task.kind", "discrete", "discrete (eq. 1) or rhythmic (eq. 2)", choices=TASK_KINDS)
    fields = {"kind": kind}
    for name, default, desc, low, high in _SPECS:
        value = declare(node, f"task.{name}", default, desc, low=low, high=high,
                        type_=Parameter.Type.DOUBLE_ARRAY if default is None else None)
        if value is None:
            continue
        if any(name in only for only in _ONLY.values()) and name not in _ONLY[kind]:
            continue
        fields[name] = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value
    try:
        return Task.from_params(fields)
    except TaskError as exc:
        raise StartupError(str(exc)) from None
