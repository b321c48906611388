"""The sim_arm node's parameters as data (no rclpy, no mujoco): declared by the node
(its struct, ``param_struct``: ``declare``) and checked by the launcher before anything starts
(``pi2_bringup.preflight``, which also builds the simulator from them: the model loads, the joints exist)."""

from __future__ import annotations

from pi2_msgs_py.param_struct import param_struct
from pi2_msgs_py.params import ParamSpec

__all__ = ["SIM_ARM_PARAMS", "SimArmParams", "MODELS", "COMMAND_INTERFACES", "INTERFACE_CHOICES", "simulator_options"]

MODELS = ("arm_2dof", "arm_3dof")  # the package's own arms (models/<name>.xml)
COMMAND_INTERFACES = ("effort", "position")
INTERFACE_CHOICES = ("auto",) + COMMAND_INTERFACES
MESH_CHOICES = ("error", "drop")

SIM_ARM_PARAMS = {
    s.name: s
    for s in (
        ParamSpec(
            "model", "string", "arm_3dof", f"the arm: one of {', '.join(MODELS)} or a path to an MJCF or URDF file"
        ),
        ParamSpec(
            "controller",
            "string",
            "joint_trajectory_controller",
            "controller name: the trajectory topic is <controller>/joint_trajectory",
        ),
        ParamSpec(
            "joints",
            "string_array",
            None,
            "the joints the controller drives (the task's; default: the model's joints with an actuator, or all "
            "its hinge and slide joints when it has none); the model's other joints are simulated as it says, "
            "or held where it has an actuator for them",
        ),
        ParamSpec(
            "command_interface",
            "string",
            "auto",
            "effort (inverse dynamics + PD onto motors or joint torques), position (the model's position "
            "servos, else an ideal position interface), or auto: position when every driven joint has a "
            "position servo, else effort",
            choices=INTERFACE_CHOICES,
        ),
        ParamSpec(
            "gains_frequency",
            "double",
            10.0,
            "effort interface: the PD loop's natural frequency f (Hz), K_p = M_jj (2πf)², K_d = 2 M_jj 2πf",
            0.1,
            100.0,
        ),
        ParamSpec(
            "meshes",
            "string",
            "error",
            "a URDF collision mesh that is missing: error, or drop its geometry",
            choices=MESH_CHOICES,
        ),
        ParamSpec("rate", "double", 100.0, "joint_states (and /clock) per second of simulated time", 1.0, 1000.0),
        ParamSpec(
            "real_time_factor",
            "double",
            0.0,
            "simulated seconds per wall second (1: real time); 0: as fast as it can, simulated "
            "time advancing only while there is something to do",
            0.0,
            1000.0,
        ),
        ParamSpec(
            "initial_positions",
            "double_array",
            None,
            "joint positions of reset_simulation (default: the model's reference pose), one per hinge and "
            "slide joint of the model",
        ),
        ParamSpec(
            "joint_state_order",
            "string_array",
            None,
            "the order of the joints in joint_states, and extra names published with zeros "
            "(default: the model's order)",
        ),
        ParamSpec(
            "joint_state_noise",
            "double",
            0.0,
            "measurement noise of joint_states: the standard deviation (rad or m) of independent Gaussian "
            "noise on every published position of the model's joints (extra names stay 0; the simulation, "
            "its controller and the action's feedback keep the exact state); 0: exact",
            0.0,
            finite=True,
        ),
        ParamSpec(
            "joint_state_noise_velocity",
            "double",
            0.0,
            "measurement noise of joint_states: the standard deviation (rad/s or m/s) of independent Gaussian "
            "noise on every published velocity of the model's joints; 0: exact. Above 0 no state is at rest "
            "exactly: a robot executor's reset_service needs reset_service_rest tolerance",
            0.0,
            finite=True,
        ),
        ParamSpec(
            "noise_seed",
            "integer",
            0,
            "seed of the numpy Generator of the joint_states noise, one draw per stamp: the same seed, the "
            "same noise at the same stamps (a state published again at its stamp has the same noise)",
            0,
            2**63 - 1,
        ),
        # FollowJointTrajectory: the defaults of the tolerances a goal leaves at 0, and its feedback rate
        ParamSpec(
            "path_tolerance", "double", 0.0, "default path position tolerance of a goal (rad; 0: none)", 0.0, 100.0
        ),
        ParamSpec(
            "goal_tolerance", "double", 0.0, "default goal position tolerance of a goal (rad; 0: none)", 0.0, 100.0
        ),
        ParamSpec(
            "stopped_velocity_tolerance",
            "double",
            0.01,
            "default goal velocity tolerance: at rest below this (rad/s; 0: none)",
            0.0,
            100.0,
        ),
        ParamSpec("goal_time", "double", 0.0, "default goal_time_tolerance (s; 0: no time limit)", 0.0, 3600.0),
        ParamSpec("action_monitor_rate", "double", 20.0, "goal feedback per second of simulated time", 0.1, 1000.0),
    )
}


#: the simulated arm's parameters as one typed value
SimArmParams = param_struct("SimArmParams", SIM_ARM_PARAMS, node="sim_arm (sim_robot/sim_arm)")


def simulator_options(params) -> dict:
    """The ArmSimulator keyword arguments of the sim_arm's parameters (a :data:`SimArmParams`)."""
    full = params.as_dict()
    initial = full["initial_positions"]
    return {
        "model": full["model"],
        "initial_positions": None if initial is None or len(initial) == 0 else list(initial),
        "joints": None if not full["joints"] else list(full["joints"]),
        "command_interface": "" if full["command_interface"] == "auto" else full["command_interface"],
        "gains_frequency": full["gains_frequency"],
        "meshes": full["meshes"],
    }
