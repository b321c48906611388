"""The simulator on arm models of the tests' own (test/arm_models.py), not the package's planar arms: an
arm standing up in gravity with no actuators, with motors, with position servos, with a gripper finger
and objects beside it, and as a URDF.  Each tracks a smooth movement within the tolerance the robot tutorial states, and
the same movement from the reset gives the same motion bit for bit (objects included)."""

from __future__ import annotations

import numpy as np
import pytest
from arm_models import vertical_arm, vertical_urdf, write
from doc_commands import command

from sim_robot.sim_params import SIM_ARM_PARAMS, SimArmParams, simulator_options
from sim_robot.simulator import ArmSimulator, SimulatorError, TrajectoryCommand

TASK = ("shoulder", "elbow")
START, GOAL = np.array([0.0, 0.0]), np.array([0.9, -1.2])


def _stated_tolerances() -> dict[str, float]:
    """The tracking tolerances docs/tutorials/your_own_robot.md states (block sim-tracking-tolerances:
    max |q - q_r| over a 1 s min-jerk movement of 0.9 and 1.2 rad), by interface."""
    keys = {"effort": "effort", "position servos": "servo", "ideal position": "ideal"}
    lines = (line.split(":") for line in command("sim-tracking-tolerances").splitlines() if line.strip())
    return {keys[name.strip()]: float(value.split()[0]) for name, value in lines}


TOLERANCE = _stated_tolerances()
assert set(TOLERANCE) == {"effort", "servo", "ideal"}


def _min_jerk(q0, q1, T=1.0, n=100):
    times = np.linspace(T / n, T, n)
    s = times / T
    d = np.asarray(q1, dtype=float) - q0
    pos = q0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    vel = d * ((30 * s**2 - 60 * s**3 + 30 * s**4) / T)[:, None]
    acc = d * ((60 * s - 180 * s**2 + 120 * s**3) / T**2)[:, None]
    return times, pos, vel, acc


def _rollout(sim, cmd):
    """Every step's full state (qpos, qvel of every joint, free ones included) through the movement and its settling."""
    sim.command(cmd)
    states = []
    while sim.busy:
        sim.advance(1)
        states.append(np.concatenate([sim.data.qpos, sim.data.qvel]))
    return np.array(states)


CASES = {  # name: (model text, file name, command_interface, tolerance key)
    "no actuators": (vertical_arm("none"), "none.xml", "", "effort"),
    "motors": (vertical_arm("motor"), "motor.xml", "", "effort"),
    "position servos": (vertical_arm("servo"), "servo.xml", "", "servo"),
    "gripper and objects": (vertical_arm("gripper", objects=True), "gripper.xml", "effort", "effort"),
    "ideal position": (vertical_arm("none"), "ideal.xml", "position", "ideal"),
    "urdf": (vertical_urdf(), "arm.urdf", "", "effort"),
}


@pytest.mark.parametrize("case", CASES)
def test_any_arm_tracks_a_smooth_movement_and_repeats_it_bit_for_bit(case, tmp_path):
    text, name, interface, tol = CASES[case]
    sim = ArmSimulator(str(write(tmp_path, name, text)), joints=TASK, command_interface=interface)
    assert sim.driven_names == TASK
    assert sim.command_interface == ("position" if tol != "effort" else "effort")
    cols = [sim.joint_names.index(n) for n in TASK]
    times, pos, vel, acc = _min_jerk(START, GOAL)
    cmd = TrajectoryCommand(TASK, times, pos, vel, acc)
    sim.command(cmd)
    q = []
    for _ in range(len(times)):
        sim.advance(5)  # 10 ms
        q.append(sim.positions[cols])
    err = np.abs(np.array(q) - pos).max()
    assert err < TOLERANCE[tol], f"{case}: tracking error {err:.2e}"
    assert np.all(np.abs(sim.efforts) <= sim.effort_max + 1e-9)
    # the same rollout from the exact reset, on this arm and on another one: the same motion, bit for bit
    sim.advance(333)
    sim.reset()
    first = _rollout(sim, cmd)
    sim.reset()
    again = _rollout(sim, cmd)
    other = ArmSimulator(str(tmp_path / name), joints=TASK, command_interface=interface)
    other.advance(77)  # another clock, and the objects settle meanwhile: the reset puts everything back
    other.reset()
    third = _rollout(other, cmd)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, third)


def test_gravity_is_on_and_the_effort_controller_holds_against_it(tmp_path):
    path = str(write(tmp_path, "motor.xml", vertical_arm("motor")))
    held = ArmSimulator(path, [0.7, -0.9], joints=TASK)
    held.advance(500)  # 1 s holding a leaning pose: gravity compensated by the feed-forward
    np.testing.assert_allclose(held.positions, [0.7, -0.9], atol=1e-6)
    assert abs(held.efforts[0]) > 1.0, "gravity loads the shoulder"
    # a joint the task does not drive and that has no actuator is left to the model: it falls
    free = ArmSimulator(str(write(tmp_path, "none.xml", vertical_arm("none"))), [0.7, -0.9], joints=["shoulder"])
    free.advance(250)
    assert abs(free.positions[1] + 0.9) > 0.1, "an undriven joint without actuator falls in gravity"


def test_joints_the_task_does_not_drive_objects_and_the_whole_reset(tmp_path):
    path = str(write(tmp_path, "gripper.xml", vertical_arm("gripper", objects=True)))
    sim = ArmSimulator(path, joints=TASK)
    # joint_states of every hinge and slide joint; the finger (it has a servo) is held, the cart left alone
    assert sim.joint_names == ("cart_x", "shoulder", "elbow", "finger_slide")
    assert sim.controlled_names == ("shoulder", "elbow", "finger_slide")
    box = sim.model.joint("box_free").qposadr[0]
    box0 = sim.data.qpos[box : box + 7].copy()
    times, pos, vel, acc = _min_jerk(START, GOAL)
    sim.data.qvel[sim.model.joint("cart_x").dofadr[0]] = 1.0  # push the cart
    sim.command(TrajectoryCommand(TASK, times, pos, vel, acc))
    sim.advance(600)
    assert abs(sim.positions[0]) > 0.05, "the cart on its slide moves as the model says"
    assert abs(sim.positions[3]) < 2e-3, "the finger held at its initial position by its servo"
    assert sim.data.qpos[box + 2] < box0[2], "the box settles on the floor under gravity"
    sim.reset()
    np.testing.assert_array_equal(sim.data.qpos[box : box + 7], box0)
    np.testing.assert_array_equal(sim.positions, sim.initial_positions)
    np.testing.assert_array_equal(sim.data.qvel, 0.0)
    with pytest.raises(SimulatorError, match="cart_x"):  # the controller drives its joints only
        sim.command(TrajectoryCommand(("cart_x",), times, pos[:, :1]))


def test_the_effort_limit_is_the_models(tmp_path):
    sim = ArmSimulator(str(write(tmp_path, "motor.xml", vertical_arm("motor"))), joints=TASK)
    np.testing.assert_array_equal(sim.effort_max, [50.0, 25.0])
    times, pos, vel, acc = _min_jerk(START, [2.4, -2.4], T=0.15, n=15)
    sim.command(TrajectoryCommand(TASK, times, pos, vel, acc))
    peak, lag = np.zeros(2), 0.0
    for _ in range(100):
        sim.advance(1)
        peak = np.maximum(peak, np.abs(sim.efforts))
        lag = max(lag, float(np.abs(sim.desired(sim.step)[:2] - sim.positions[:2]).max()))
    assert np.all(peak <= [50.0, 25.0]) and peak[0] == 50.0  # the shoulder saturates, never beyond
    assert lag > 0.05, "a movement beyond the motors' torque lags"


@pytest.mark.parametrize(
    "model,kwargs,words",
    [
        ("servo", {"command_interface": "effort"}, ["'shoulder'", "servo", "command_interface: position"]),
        ("motor", {"joints": ["wrist"]}, ["'wrist'", "shoulder, elbow"]),
        ("motor", {"command_interface": "torque"}, ["command_interface", "effort, position", "'torque'"]),
        ("motor", {"initial_positions": [0.0]}, ["initial_positions", "2 finite numbers"]),
    ],
)
def test_refusals_name_what_is_wrong(tmp_path, model, kwargs, words):
    with pytest.raises(SimulatorError) as err:
        ArmSimulator(str(write(tmp_path, "arm.xml", vertical_arm(model))), **kwargs)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_the_parameter_table_gives_the_simulator_its_options(tmp_path):
    path = str(write(tmp_path, "servo.xml", vertical_arm("servo")))
    opts = simulator_options(SimArmParams.from_given({"model": path, "joints": ["elbow"], "command_interface": "auto"}))
    assert opts["command_interface"] == "" and opts["joints"] == ["elbow"]
    sim = ArmSimulator(**opts)
    assert sim.driven_names == ("elbow",) and sim.command_interface == "position"
    assert sim.controlled_names == ("elbow", "shoulder")  # the shoulder held by its servo
    assert set(SIM_ARM_PARAMS["command_interface"].choices) == {"auto", "effort", "position"}
