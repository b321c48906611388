"""An executor's topics (ROS): what both executor nodes subscribe and publish for the work-pulling
protocol (:mod:`.executor_protocol`), decoding what comes in, handing it to the protocol and carrying
out what it decides; the node's back end's own actions go to the node (``other``).
"""

from __future__ import annotations

import secrets
from collections.abc import Callable, Iterable

from rclpy.node import Node

from pi2_msgs_py import topics as t
from pi2_msgs_py.ids import MessageError, format_id
from pi2_msgs_py.iteration_msgs import decode_rollouts, encode_costs
from pi2_msgs_py.ros_io import DropCounter, StartupError, publisher, subscription
from pi2_msgs_py.trajectories import encode_trajectory
from pi2_msgs_py.work_msgs import decode_rollout_request, encode_executor_ready

from .executor_protocol import Drop, ExecutorProtocol, PublishCosts, PublishTrajectory, SayReady

__all__ = ["TICK", "ExecutorIO", "executor_id"]

TICK = 0.05  # s between the protocol's ticks (the ready message's repeat)


def executor_id(params, node_name: str) -> str:
    """The ``executor_id`` parameter, or the node's name and a random suffix; refused (StartupError)
    unless it can name rollouts."""
    name = params.executor_id or f"{node_name}-{secrets.token_hex(3)}"
    try:
        format_id(name, 0, 0)
    except MessageError:
        raise StartupError(f"parameter 'executor_id' must be 1-64 characters of [A-Za-z0-9_-], got {name!r}") from None
    return name


class ExecutorIO:
    """The protocol's publishers of ``node`` (made at once) and its subscriptions and tick (made by
    :meth:`serve`).  ``task()``: the node's task as it is now (a robot's description may rebuild it);
    ``other(action)`` carries out an action that is not the protocol's."""

    def __init__(self, node: Node, params, task: Callable, other: Callable[[object], None] | None = None) -> None:
        self.node, self.task, self.other = node, task, other
        self.expected = params.expected_subscribers
        self.drops = DropCounter(node)
        self._costs = publisher(node, t.ROLLOUT_COSTS)
        self._trajs = publisher(node, t.ROLLOUT_TRAJECTORIES)
        self._noiseless = publisher(node, t.NOISELESS_TRAJECTORY)
        self._ready = publisher(node, t.EXECUTOR_READY)
        self._assignments = None
        self.protocol: ExecutorProtocol | None = None

    def serve(self, protocol: ExecutorProtocol) -> ExecutorProtocol:
        self.protocol = protocol
        subscription(self.node, t.ROLLOUTS, self._on_rollouts)
        self._assignments = subscription(self.node, t.ROLLOUT_REQUESTS, self._on_request)
        self.node.create_timer(TICK, self.tick)
        return protocol

    def connected(self) -> bool:
        """Costs sent before their subscribers listen are lost (the coordinator would have to ask
        again, a recorder would miss them); so is a ready message before the coordinator's reader
        and an answer before this executor's reader matched."""
        return (
            self._costs.get_subscription_count() >= self.expected
            and self._ready.get_subscription_count() >= 1
            and self._assignments.get_publisher_count() >= 1
        )

    def cost_error(self, text: str) -> None:
        self.node.get_logger().error(text, throttle_duration_sec=2.0)

    def _on_rollouts(self, data: bytes) -> None:
        task = self.task()
        msg = self.drops.decode(t.ROLLOUTS, decode_rollouts, data, n_params=task.n_params, n_steps=task.n_steps)
        if msg is not None:
            self.do(self.protocol.on_rollouts(msg))

    def _on_request(self, data: bytes) -> None:
        req = self.drops.decode(t.ROLLOUT_REQUESTS, decode_rollout_request, data)
        if req is not None:
            self.do(self.protocol.on_request(req))

    def tick(self) -> None:
        self.do(self.protocol.tick())

    def do(self, actions: Iterable) -> None:
        for a in actions:
            if isinstance(a, Drop):
                self.drops.drop(a.topic, a.reason, a.detail)
            elif isinstance(a, SayReady):
                self._ready.publish(
                    encode_executor_ready(run=a.run, iteration=a.iteration, executor=a.executor, batch=a.batch)
                )
            elif isinstance(a, PublishTrajectory):
                task = self.task()
                data = encode_trajectory(
                    run=a.run,
                    iteration=a.iteration,
                    rollout=a.rollout,
                    stamp_ns=a.stamp_ns,
                    joint_names=task.joint_names,
                    times=task.dmp.times,
                    positions=a.positions,
                    velocities=a.velocities,
                    accelerations=a.accelerations,
                )
                if a.to_all:
                    self._trajs.publish(data)
                if a.rollout == 0:
                    self._noiseless.publish(data)
            elif isinstance(a, PublishCosts):
                self._costs.publish(encode_costs(run=a.run, iteration=a.iteration, first=a.first, costs=a.costs))
            else:
                self.other(a)
