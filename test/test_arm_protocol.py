"""The sim_arm node's bookkeeping without DDS (sim_robot.arm_protocol): the refusals of its
parameters, joint states on the publishing grid, pacing, the idle repeat, reset, and goals:
accepted, fed back, succeeded, preempted, cancelled, or ended by a topic trajectory."""

from __future__ import annotations

import numpy as np
import pytest

from pi2_msgs_py import cdr, cdr_robot
from pi2_msgs_py.trajectory_action import GoalData
from sim_robot.arm_protocol import IDLE_REPEAT, ArmProtocol, ArmRefused, Feedback, JointState, goal_end
from sim_robot.sim_params import SimArmParams
from sim_robot.trajectory_goal import PREEMPTED, Outcome


def _arm(**given) -> ArmProtocol:
    return ArmProtocol.from_params(SimArmParams.from_given({"model": "arm_2dof", **given}), now=0.0)


def _trajectory(arm, T=0.2, stamp_ns=0) -> cdr.JointTrajectoryData:
    names = list(arm.sim.controlled_names)
    data = cdr.encode_joint_trajectory(
        stamp_ns=stamp_ns,
        frame_id="",
        joint_names=names,
        times=np.array([T / 2, T]),
        positions=np.array([[0.05] * len(names), [0.1] * len(names)]),
        velocities=None,
        accelerations=None,
    )
    return cdr.decode_joint_trajectory(data)


def _goal(arm, **kw) -> GoalData:
    return GoalData(_trajectory(arm, **kw), (), (), 0.0)


def test_parameters_refused_with_their_messages():
    with pytest.raises(ArmRefused, match="parameter 'rate' must divide the model's"):
        _arm(rate=7.0)
    with pytest.raises(ArmRefused, match="parameter 'joint_state_order' must name every joint of the model"):
        _arm(joint_state_order=["nope"])
    with pytest.raises(ArmRefused, match="parameter 'model'/'joints'/'initial_positions'"):
        _arm(model="no_such_arm")


def test_joint_states_in_their_order_on_the_publishing_grid():
    arm = _arm(joint_state_order=[*reversed(_arm().sim.joint_names), "extra"])
    out = arm.advance(3, now=1.0)
    assert [type(a) for a in out] == [JointState] * 3
    assert arm.sim.step == 3 * arm.every and out[-1].stamp_ns == arm.sim.time_ns
    names = arm.state_names
    enc = cdr_robot.JointStateEncoder(names)
    q = np.zeros(len(names))
    q[[names.index(n) for n in arm.sim.joint_names]] = arm.sim.positions
    v = np.zeros(len(names))
    v[[names.index(n) for n in arm.sim.joint_names]] = arm.sim.velocities
    e = np.zeros(len(names))
    e[[names.index(n) for n in arm.sim.joint_names]] = arm.sim.efforts
    assert out[-1].data == enc.encode(arm.sim.time_ns, q, v, e)


def test_pacing_and_the_idle_repeat():
    paced = _arm(real_time_factor=1.0)
    assert paced.periods_due(0.0) == 0
    assert paced.periods_due(10 * paced.every * paced.sim.h) == 10
    fast = _arm(real_time_factor=0.0)
    assert fast.timer_period == 0.002 and not fast.busy
    fast.state(now=1.0)
    assert fast.idle(1.0 + IDLE_REPEAT / 2) == []
    assert len(fast.idle(1.0 + 2 * IDLE_REPEAT)) == 1
    state, message = fast.reset(now=5.0)
    assert message.startswith("at rest at ") and message.endswith(f"on the arm's clock at {fast.sim.time_ns} ns")
    assert state.stamp_ns == fast.sim.time_ns
    assert len(fast.idle(5.0)) == 1 and fast.idle(5.0) == []  # once more right after the reply


def test_a_goal_is_fed_back_and_succeeds():
    arm = _arm(real_time_factor=0.0)
    arm.check_goal(_goal(arm))
    assert arm.accept("g1", _goal(arm)) and arm.busy and arm.goals == 1
    feedback = []
    while arm.busy:
        feedback += [a for a in arm.advance(1, now=0.0) if isinstance(a, Feedback)]
    assert feedback and all(f.handle == "g1" for f in feedback)
    desired, actual, error = feedback[-1].points
    np.testing.assert_array_equal(error[0], desired[0] - actual[0])
    ((handle, outcome),) = arm.take_finished()
    assert handle == "g1" and outcome.succeeded
    assert arm.take_finished() == []
    assert goal_end(outcome, False) == ("succeeded", outcome)


def test_preempted_cancelled_and_ended_by_a_topic_trajectory():
    arm = _arm(real_time_factor=0.0)
    arm.accept("g1", _goal(arm))
    arm.accept("g2", _goal(arm))
    ((h, o),) = arm.take_finished()
    assert (h, o.code, o.text) == ("g1", "INVALID_GOAL", PREEMPTED)
    arm.cancel("g1")  # not the active goal: nothing
    assert arm.goal.handle == "g2"
    arm.cancel("g2")
    ((h, o),) = arm.take_finished()
    assert (h, o.code, o.text) == ("g2", "SUCCESSFUL", "Goal cancelled by the client.")
    arm.accept("g3", _goal(arm))
    arm.on_trajectory(_trajectory(arm))
    ((h, o),) = arm.take_finished()
    assert (h, o.text, arm.trajectories) == ("g3", "Current goal cancelled: a trajectory came on the topic.", 1)
    assert goal_end(o, True)[0] == "canceled" and goal_end(None, False)[0] == "aborted"
    assert goal_end(Outcome("PATH_TOLERANCE_VIOLATED", "x"), False)[0] == "aborted"
