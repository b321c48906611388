"""The executor's work-pulling protocol (dmp_executor.executor_protocol), its in-process back end
(kinematic_backend) and the robot executor's start-up and back end (robot_backend) without DDS: one
test per rule, times passed in."""

from __future__ import annotations

import numpy as np
from core_helpers import cached_task

from dmp_executor.executor_protocol import (
    READY_REPEAT,
    BackendReady,
    Computed,
    Drop,
    ExecutorProtocol,
    PublishCosts,
    PublishTrajectory,
    SayReady,
    ShareDone,
)
from dmp_executor.kinematic_backend import CostGuard, KinematicBackend, ranges
from dmp_executor.robot_backend import (
    DropActionClient,
    Finish,
    RobotBackend,
    RobotNames,
    RobotStartup,
    RolloutKey,
)
from dmp_executor.robot_execution import RobotSettings
from dmp_executor.robot_share import Log
from pi2_msgs_py.iteration_msgs import IterationSamples, decode_rollouts, encode_rollouts
from pi2_msgs_py.work_msgs import RolloutRequest, decode_rollout_request, encode_rollout_request

RUN = "r1"
TASK = cached_task("discrete_2d")


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def rollouts(iteration: int, k: int = 4, run: str = RUN, seed: int = 0) -> IterationSamples:
    samples = np.random.default_rng(seed).normal(0.0, 5.0, (k, TASK.n_params))
    return decode_rollouts(encode_rollouts(run=run, iteration=iteration, samples=samples))


def request(iteration: int, ks, executor: str = "e1", run: str = RUN) -> RolloutRequest:
    return decode_rollout_request(encode_rollout_request(run=run, iteration=iteration, executor=executor, rollouts=ks))


def of(kind, actions):
    return [a for a in actions if isinstance(a, kind)]


class Slow:
    """A back end that takes its time: busy until told it is done."""

    def __init__(self) -> None:
        self.ready, self.busy, self.given = True, False, []

    def execute(self, msg, indices, now):
        self.given.append(list(indices))
        self.busy = True
        return []


def protocol(backend=None, clock=None, **kw) -> ExecutorProtocol:
    backend = backend or KinematicBackend(TASK, CostGuard(TASK.cost_name, lambda text: None))
    return ExecutorProtocol("e1", backend, clock=clock or Clock(), stamp=lambda: 7, **kw)


def test_new_iteration_says_ready_and_the_ready_message_repeats_while_idle():
    clock = Clock()
    p = protocol(clock=clock, batch=3)
    assert list(p.tick()) == []  # no iteration yet
    assert list(p.on_rollouts(rollouts(0))) == [SayReady(RUN, 0, "e1", 3)]
    clock.t = READY_REPEAT  # not more than the repeat
    assert list(p.tick()) == []
    clock.t = READY_REPEAT + 0.01
    assert list(p.tick()) == [SayReady(RUN, 0, "e1", 3)]


def test_nothing_before_connected():
    connected = [False]
    p = protocol(connected=lambda: connected[0])
    assert list(p.on_rollouts(rollouts(0))) == []
    connected[0] = True
    assert of(SayReady, p.tick())


def test_rollouts_of_other_runs_are_dropped_and_the_first_run_is_served():
    p = protocol()
    list(p.on_rollouts(rollouts(0)))
    assert p.run_id == RUN
    assert list(p.on_rollouts(rollouts(0, run="r2"))) == [Drop("rollouts", "unknown run", "r2")]
    assert list(p.on_request(request(0, [0], run="r2"))) == [Drop("rollout_requests", "unknown run", "r2")]
    given = protocol(run_id="r9")
    assert list(given.on_rollouts(rollouts(0))) == [Drop("rollouts", "unknown run", RUN)]


def test_the_same_sample_again_is_ignored_and_an_older_one_dropped():
    p = protocol()
    list(p.on_rollouts(rollouts(1)))
    assert list(p.on_rollouts(rollouts(1))) == []
    assert list(p.on_rollouts(rollouts(0))) == [Drop("rollouts", "stale iteration", "0")]


def test_requests_for_others_unknown_iterations_and_beyond_k():
    p = protocol()
    assert list(p.on_request(request(0, [0]))) == [Drop("rollout_requests", "unknown iteration", f"{RUN}/0")]
    list(p.on_rollouts(rollouts(0, k=4)))
    assert list(p.on_request(request(0, [0], executor="e2"))) == []  # another executor's share
    assert list(p.on_request(request(1, [0]))) == [Drop("rollout_requests", "unknown iteration", f"{RUN}/1")]
    out = list(p.on_request(request(0, [2, 9])))
    assert out[0] == Drop("rollout_requests", "rollout out of range")
    assert [a.first for a in of(PublishCosts, out)] == [2]


def test_a_share_is_costed_as_the_task_does_published_and_ready_again():
    p = protocol()
    msg = rollouts(0, k=6)
    list(p.on_rollouts(msg))
    out = list(p.on_request(request(0, [0, 1, 4])))
    rolled, costs = TASK.evaluate(msg.samples[[0, 1, 4]])
    chunks = of(PublishCosts, out)
    assert [(c.first, len(c.costs)) for c in chunks] == [(0, 2), (4, 1)]  # one per contiguous run
    np.testing.assert_array_equal(np.concatenate([c.costs for c in chunks]), costs)  # bit for bit
    trajs = of(PublishTrajectory, out)
    assert [tr.rollout for tr in trajs] == [0, 1, 4] and all(tr.to_all and tr.stamp_ns == 7 for tr in trajs)
    np.testing.assert_array_equal(trajs[2].positions, rolled.positions[2])
    assert out.index(trajs[-1]) < out.index(chunks[0])  # trajectories first
    assert out[-1] == SayReady(RUN, 0, "e1", 0)  # at once, not after the repeat


def test_a_retry_sends_costs_again_but_trajectories_once_and_none_only_rollout_0():
    p = protocol(trajectories="none")
    list(p.on_rollouts(rollouts(0)))
    first = list(p.on_request(request(0, [0, 1])))
    assert [(tr.rollout, tr.to_all) for tr in of(PublishTrajectory, first)] == [(0, False)]
    again = list(p.on_request(request(0, [0, 1])))
    assert of(PublishTrajectory, again) == [] and len(of(PublishCosts, again)) == 1


def test_non_finite_costs_are_dropped_and_a_raising_cost_logs_and_goes_on():
    lines = []
    guard = CostGuard("mine", lines.append)
    backend = KinematicBackend(TASK, guard)
    p = protocol(backend)
    msg = rollouts(0)
    list(p.on_rollouts(msg))
    huge = IterationSamples(msg.run, msg.iteration, np.full_like(msg.samples, 1e300))
    assert list(backend.execute(huge, [0], 0.0)) == [Drop("rollouts", "non-finite costs", f"{RUN}/0")]

    def boom():
        raise ValueError("bad")

    assert guard(boom, msg, [0, 1, 2, 5]) is None
    assert guard.failures == 1
    assert lines == [
        "cost 'mine' raised ValueError: bad while costing rollout(s) 0-2, 5 of r1/0; no cost for them "
        "(1 failure(s) so far)"
    ]
    assert ranges([3]) == "3" and ranges([5, 0, 1]) == "0-1, 5"


def test_latency_publishes_each_rollout_when_it_is_done():
    slept = []
    backend = KinematicBackend(TASK, CostGuard(TASK.cost_name, print), latency=0.5, sleep=slept.append)
    p = protocol(backend)
    list(p.on_rollouts(rollouts(0)))
    it = p.on_request(request(0, [0, 1]))
    firsts = []
    for a in it:
        if isinstance(a, PublishCosts):
            firsts.append((a.first, len(slept)))  # carried out before the next rollout's sleep
    assert firsts == [(0, 1), (1, 2)]


def test_a_slow_back_end_is_ready_again_when_its_share_is_done():
    clock, slow = Clock(), Slow()
    p = protocol(slow, clock=clock)
    list(p.on_rollouts(rollouts(0)))
    assert list(p.on_request(request(0, [1, 2]))) == []  # busy: no ready message
    assert list(p.on_request(request(0, [3]))) == []  # queued while busy
    clock.t = 10.0
    assert list(p.tick()) == []
    slow.busy = False
    out = list(p.absorb([Computed(p.current, [1], *TASK.evaluate(p.current.samples[[1]])), ShareDone()]))
    assert [type(a) for a in out] == [PublishTrajectory, PublishCosts]  # the queued rollout 3 goes out next
    assert slow.given == [[1, 2], [3]]
    slow.busy = False
    assert list(p.absorb([ShareDone()])) == [SayReady(RUN, 0, "e1", 0)]


def test_a_back_end_not_ready_takes_no_work_until_it_says_so():
    slow = Slow()
    slow.ready = False
    p = protocol(slow)
    list(p.on_rollouts(rollouts(0)))
    assert list(p.on_request(request(0, [0]))) == []
    slow.ready = True
    list(p.absorb([BackendReady(), Log("info", "x")]))
    assert slow.given == [[0]]


# -- the robot executor's start-up --------------------------------------------------------------------
NAMES = RobotNames(states="/js", action="/c/follow_joint_trajectory", trajectory="/c/joint_trajectory")


def startup(path="auto", names=NAMES, server=False, subscribers=0, **kw) -> RobotStartup:
    args = {"action_timeout": 2.0, "startup_timeout": 5.0, "born": 0.0} | kw
    return RobotStartup(names, path, server_ready=lambda: server, subscribers=lambda: subscribers, **args)


def test_auto_takes_the_action_when_its_server_is_there_else_the_topic_after_action_timeout():
    s = startup(server=True)
    s.first_state = 1.0
    assert s.choose(1.0) == ("action", [])
    s = startup(subscribers=1)
    s.first_state = 1.0
    assert s.choose(2.9) == (None, [])
    assert s.choose(3.0) == ("topic", [DropActionClient()])
    assert startup("topic", subscribers=0).choose(0.0) == (None, [])  # the controller's reader first


def test_startup_timeouts_name_what_was_waited_on():
    s = startup("topic")
    assert s.late(5.0, chosen=False) == []
    assert s.late(5.1, chosen=False) == [
        Log(
            "error",
            "no JointState on /js within 5 s: is the robot running? (waited on /js, /c/joint_trajectory)",
        ),
        Finish(1),
    ]
    s = startup("action", names=RobotNames("/js", "/c/fjt", "/c/jt", reset="/reset"))
    s.first_state = 1.0
    assert s.late(6.0, chosen=False)[0].text == (
        "no server of /c/fjt (command_path action) within 5 s: is the robot running? (waited on /js, /c/fjt, /reset)"
    )
    assert s.late(6.0, chosen=True) == []
    d = startup(names=RobotNames("/js", "/a", "/t", description="/robot_description"))
    assert not d.described and d.choose(0.0) == (None, [])
    assert d.late(6.0, chosen=False) == [
        Log("error", "no robot description on /robot_description within 5 s: is robot_state_publisher running?"),
        Finish(1),
    ]


def test_a_description_the_task_refuses_ends_with_2():
    s = startup(names=RobotNames("/js", "/a", "/t", description="/rd"))
    task, out = s.describe(TASK, "<robot name='x'><joint name='nope'/></robot>")
    assert task is None and out[-1] == Finish(2) and out[0].text.startswith("robot description on /rd: ")


def test_robot_backend_waits_for_the_first_joint_state_then_takes_work():
    from pi2_msgs_py.robot_msgs import encode_joint_state

    s = startup("topic", subscribers=1)
    b = RobotBackend(TASK, RobotSettings(joint_states_topic="/js"), s, wanted=lambda msg: True, guard=None)
    assert not b.ready and b.tick(1.0) == []
    data = encode_joint_state(
        stamp_ns=1, names=list(TASK.joint_names), positions=np.asarray(TASK.dmp.start), velocities=np.zeros(2)
    )
    out = list(b.on_state(data, 1.0))
    assert out[-1] == BackendReady() and out[0].text.startswith("robot answers on /js; trajectories go to")
    assert b.ready and not b.busy
    assert str(RolloutKey(rollouts(3), 2)) == f"{RUN}/3/2"
    (bad,) = b.on_state(b"\x00", 1.1)
    assert (bad.topic, bad.reason) == ("/js", "malformed")


def logic_lines(path) -> int:
    """Lines of ``path`` that are not blank, a comment or a docstring."""
    import ast
    import io
    import tokenize

    src = path.read_text(encoding="utf-8")
    docs = set()
    for n in ast.walk(ast.parse(src)):
        if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and n.body:
            b = n.body[0]
            if isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str):
                docs.update(range(b.lineno, b.end_lineno + 1))
    skip = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT, tokenize.ENDMARKER}
    lines = set()
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type not in skip:
            lines.update(n for n in range(tok.start[0], tok.end[0] + 1) if n not in docs)
    return len(lines)


def test_the_executor_nodes_only_wire():
    from pathlib import Path

    code = Path(__file__).resolve().parent.parent / "src" / "dmp_executor" / "dmp_executor"
    for name in ("executor_node.py", "robot_executor_node.py"):
        assert logic_lines(code / name) <= 130, name
