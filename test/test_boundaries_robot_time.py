"""The robot-time ledger at its boundary, 0 s, and one step either side, from the definitions
(README "Robot time"; pi2_learner/robot_time.py; the ``robot_time`` message in pi2_msgs_py/report_msgs.py):

* an execution takes reset + movement ≥ 0 s on the robot's clock; one a fault ended before any joint
  state takes 0 s (``RolloutTime(0.0, 0.0)``, measured False) and is a valid row: the message carries
  it, the ledger accepts it, counts it as an execution, sums it (in all, by iteration, by robot) and
  keeps it through a checkpoint; a run whose every row is 0 s ran on a robot (robot time 0.0, not
  None), and a recording holding such rows is read with the same ledger;
* the value one step below 0 s (``np.nextafter(0, -1)``) is refused, by the encoder, the decoder and
  the ledger; the one step above (the smallest positive double) is accepted and summed.
"""

from __future__ import annotations

import core_helpers as H
import numpy as np
import pytest

from dmp_executor.robot_execution import RolloutTime
from pi2_learner.learning_run import LearningRun
from pi2_learner.robot_time import RobotTimeLedger
from pi2_msgs_py import cdr
from pi2_msgs_py.ids import MessageError, format_id
from pi2_msgs_py.report_msgs import decode_robot_time, encode_robot_time

BELOW = float(np.nextafter(0.0, -1.0))  # one step below 0 s
ABOVE = float(np.nextafter(0.0, 1.0))  # one step above: 5e-324 s


def _row(reset: float, movement: float, measured: bool = False) -> bytes:
    return encode_robot_time(
        run="r1", iteration=0, rollout=0, executor="arm0", reset=reset, movement=movement, measured=measured
    )


# -- the message -------------------------------------------------------------------------------------
def test_a_zero_second_execution_is_a_valid_robot_time_message():
    """A fault before any joint state: RolloutTime(0, 0), not measured; the executor sends it as it is."""
    t = RolloutTime(0.0, 0.0)
    assert t.seconds == 0.0
    m = decode_robot_time(_row(t.reset, t.movement, measured=False))
    assert (m.reset, m.movement, m.seconds, m.measured) == (0.0, 0.0, 0.0, False)
    for reset, movement in ((0.0, 1.01), (0.25, 0.0), (ABOVE, ABOVE)):  # each part on its own at 0, or one step above
        m = decode_robot_time(_row(reset, movement, measured=True))
        assert (m.reset, m.movement) == (reset, movement)


@pytest.mark.parametrize("part", ["reset", "movement"])
def test_one_step_below_zero_seconds_is_refused_by_the_encoder_and_the_decoder(part):
    values = {"reset": 0.0, "movement": 0.0, part: BELOW}
    with pytest.raises(MessageError, match=">= 0"):
        _row(values["reset"], values["movement"])
    # the same data as another node might send it: the layout of a good row, a negative value in it
    good = decode_robot_time(_row(0.0, 0.0))
    ident = format_id(good.run, good.iteration, good.rollout)
    data = np.array([values["reset"], values["movement"], 0.0])
    bad = cdr.encode_float64_multiarray([(ident, 1, 3), ("arm0", 3, 3)], data)
    with pytest.raises(MessageError, match=">= 0"):
        decode_robot_time(bad)
    zero = cdr.encode_float64_multiarray([(ident, 1, 3), ("arm0", 3, 3)], np.array([0.0, 0.0, 0.0]))
    assert decode_robot_time(zero).seconds == 0.0  # the same bytes with 0 s: taken


# -- the ledger ----------------------------------------------------------------------------------------
def test_the_ledger_takes_a_zero_second_row_counts_it_and_sums_it_everywhere():
    a = RobotTimeLedger()
    a.add(0, 0, 1.25, "arm0")
    a.add(0, 1, 0.0, "arm1")  # a fault before any joint state, on another robot
    a.add(0, 1, 1.0, "arm1")  # the same rollout executed again
    a.add(1, 0, 0.0, "arm0")  # θ_1's rollout 0: 0 s too
    a.add(1, 0, 2.0, "arm0")
    assert a.executions == 5 and bool(a)
    assert a.total == 1.25 + 1.0 + 2.0
    assert a.by_robot == {"arm0": 3.25, "arm1": 1.0}
    assert a.curve(2) == [1.25, 1.25 + 1.0 + 2.0]  # at(u): all of iterations < u, then u's rollout 0
    again = RobotTimeLedger.from_state(a.state_dict())
    assert (again.executions, again.total, again.by_robot, again.curve(2)) == (5, a.total, a.by_robot, a.curve(2))


def test_a_ledger_of_zero_second_rows_only_is_a_run_on_a_robot_with_zero_robot_time():
    a = RobotTimeLedger()
    a.add(0, 0, 0.0, "arm0")
    a.add(0, 1, 0.0, "arm1")
    assert bool(a) and a.executions == 2  # on a robot: not the empty ledger of a kinematic run
    assert a.total == 0.0 and a.by_robot == {"arm0": 0.0, "arm1": 0.0} and a.at(0) == 0.0
    again = RobotTimeLedger.from_state(a.state_dict())
    assert bool(again) and again.executions == 2 and again.by_robot == {"arm0": 0.0, "arm1": 0.0}
    assert not RobotTimeLedger()


def test_the_ledger_refuses_one_step_below_zero_and_sums_one_step_above():
    a = RobotTimeLedger()
    with pytest.raises(ValueError, match=">= 0"):
        a.add(0, 0, BELOW, "arm0")
    assert a.executions == 0 and not a and a.by_robot == {}  # nothing recorded
    a.add(0, 0, ABOVE, "arm0")
    assert a.executions == 1 and a.total == ABOVE and a.by_robot == {"arm0": ABOVE} and a.at(0) == ABOVE
    a.add(0, 1, ABOVE, "arm0")
    assert a.total == 2 * ABOVE  # correctly rounded: the smallest steps add up exactly


# -- a learning run's result -------------------------------------------------------------------------------
def _learn(run: LearningRun, seconds, until: int | None = None) -> None:
    while not run.done and (until is None or run.completed_updates < until):
        samples = run.next_samples()
        _, costs = run.task.evaluate(samples)
        for r in range(len(samples)):
            run.record_robot_time(run.iteration, r, seconds(run.iteration, r), f"arm{r % 2}")
        run.tell(costs)


def test_a_run_whose_executions_took_zero_seconds_has_zero_robot_time_not_none(tmp_path):
    task = H.cached_task("discrete_2d")
    opts = {"n_rollouts": 3, "lambda_init": 100.0, "seed": 2}
    run = LearningRun(task, "pibb-cma", updates=3, options=opts)
    _learn(run, lambda i, r: 0.0)
    res = run.result()
    assert res.robot_time == 0.0 and res.robot_time_by_robot == {"arm0": 0.0, "arm1": 0.0}
    assert res.cumulative_robot_time == [0.0] * 4
    assert res.convergence["robot_time_to_1pct"] == 0.0  # known, and 0 s: not "not on a robot"
    # a checkpoint keeps it: a run resumed after 1 update still ran on a robot
    first = LearningRun(task, "pibb-cma", updates=3, options=opts)
    _learn(first, lambda i, r: 0.0, until=1)
    first.save_checkpoint(tmp_path / "ck.json")
    resumed = LearningRun(task, "pibb-cma", updates=3, options=opts)
    resumed.resume(tmp_path / "ck.json")
    assert resumed.robot_time.executions == 3 and bool(resumed.robot_time)
    _learn(resumed, lambda i, r: 0.0)
    assert resumed.result().robot_time == 0.0 and resumed.robot_time.executions == 3 * 3 + 1
    assert resumed.result().cumulative_robot_time == [0.0] * 4


def test_zero_second_rows_between_others_are_summed_into_the_result():
    """Rollout 1 of every update takes 0 s (a fault before any joint state), the others 1 s."""
    task = H.cached_task("discrete_2d")
    run = LearningRun(task, "pibb-cma", updates=3, options={"n_rollouts": 3, "lambda_init": 100.0, "seed": 2})
    _learn(run, lambda i, r: 0.0 if r == 1 else 1.0)
    res = run.result()
    assert run.robot_time.executions == 3 * 3 + 1
    assert res.robot_time == 3 * 2.0 + 1.0 and res.cumulative_robot_time == [1.0, 3.0, 5.0, 7.0]
    assert res.robot_time_by_robot == {"arm0": 3 * 2.0 + 1.0, "arm1": 0.0}  # arm1 ran rollout 1 only


# -- a recording -------------------------------------------------------------------------------------------
def test_a_recording_of_zero_second_rows_is_read_with_the_same_ledger(tmp_path):
    from make_recording import make_recording

    import pi2_analysis as an

    U, K = 2, 3
    exp = make_recording(
        tmp_path / "zero.mcap", task="discrete_2d", updates=U, n_rollouts=K, seed=3, robot_time=(0.0, 0.0)
    )
    run = an.load_run(exp.path)
    ledger = run.robot_time
    assert ledger is not None and ledger.executions == U * K + 1  # every row read, none dropped
    assert ledger.total == 0.0 and ledger.by_robot == {"arm0": 0.0, "arm1": 0.0}
    assert run.measured_on_robot and not run.notes
    assert [row["robot_time"] for row in an.per_update_table(run)] == [0.0] * (U + 1)
    row = an.summary([run])[0]
    assert row["robot_time"] == 0.0 and row["reference"] == "best recorded"


# -- the session's robot time at the movement's start ------------------------------------------------------------------
def _moving_session(start_delay: float = 0.05):
    """An exact reset: idle state at 1.0 s, the reset state at 1.5 s, the movement from 1.5 s + start_delay."""
    from dmp_executor.robot_execution import JointSample, RobotSession, RobotSettings, Send

    settings = RobotSettings(
        joint_states_topic="js", joint_state_timeout=1.0, reset_timeout=5.0, start_delay=start_delay
    )
    s = RobotSession(np.zeros(2), 0.01 * np.arange(1, 11), settings)
    s.on_joint_state(
        JointSample(1_000_000_000, np.ones(2), np.zeros(2)), now=0.0
    )  # where it is: the execution begins here
    plan = np.zeros((10, 2))
    s.start(plan, plan, plan, now=0.0)
    s.on_joint_state(JointSample(1_500_000_000, np.zeros(2), np.zeros(2)), now=0.1)  # the reset state
    (send,) = s.on_reset_reply(True, "at rest", now=0.1)
    assert isinstance(send, Send) and not send.reset and send.stamp_ns == 1_550_000_000
    return s, JointSample


@pytest.mark.parametrize("last_ns, reset_ns, movement_ns", [
    (1_500_000_000, 500_000_000, 0),  # the robot fell silent before the movement's start: no movement, not < 0
    (1_550_000_000, 550_000_000, 0),  # its last state exactly at the start: movement 0 s
    (1_550_000_001, 550_000_000, 1),  # one ns after: 1 ns of movement
])  # fmt: skip
def test_an_execution_cut_at_the_movements_start_has_a_movement_of_zero_seconds_never_less(
    last_ns, reset_ns, movement_ns
):
    """A fault's robot time counts up to the last joint state: reset until the movement's start
    (header.stamp = reset state + start_delay), movement from there, never below 0 s."""
    from dmp_executor.robot_execution import Fault

    s, JointSample = _moving_session()
    if last_ns > 1_500_000_000:
        assert s.on_joint_state(JointSample(last_ns, np.zeros(2), np.zeros(2)), now=0.2) == []
    (fault,) = s.tick(5.0)  # no joint state for joint_state_timeout
    assert isinstance(fault, Fault) and "no JointState on js" in fault.reason
    assert fault.time == RolloutTime(reset_ns * 1e-9, movement_ns * 1e-9)
    m = decode_robot_time(_row(fault.time.reset, fault.time.movement))  # a valid row
    assert m.seconds == fault.time.seconds


def test_a_fault_before_any_joint_state_of_the_execution_takes_zero_seconds():
    """The robot falls silent as the rollout begins: the fault comes one step after joint_state_timeout
    (not at it), and its execution took 0 s (the robot's clock did not advance)."""
    from dmp_executor.robot_execution import Fault, JointSample, RobotSession, RobotSettings

    settings = RobotSettings(joint_states_topic="js", joint_state_timeout=1.0)
    s = RobotSession(np.zeros(2), 0.01 * np.arange(1, 11), settings)
    s.on_joint_state(JointSample(7_000_000_000, np.ones(2), np.zeros(2)), now=0.0)
    plan = np.zeros((10, 2))
    s.start(plan, plan, plan, now=0.0)
    assert s.tick(1.0) == [] and s.busy  # at the timeout: not yet
    (fault,) = s.tick(float(np.nextafter(1.0, 2.0)))  # one step after
    assert isinstance(fault, Fault) and fault.time == RolloutTime(0.0, 0.0) and not s.busy
