#!/usr/bin/env python3
"""A test tool: floods every topic of a run with bad messages until told to stop (SIGINT).

For each topic it publishes, in turn: garbage bytes, truncated copies of what it heard, arrays of
the wrong size, NaN and inf values, messages of an unknown run, stale iterations (old messages it
heard, published again), and duplicates of the latest real messages.  It never invents a valid
message of the current iteration (that would be a forgery no check can tell apart).  Prints how
many messages it sent as JSON at the end.
"""

from __future__ import annotations

import json
import signal
import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from pi2_msgs_py import topics as t
from pi2_msgs_py.ids import MessageError
from pi2_msgs_py.iteration_msgs import decode_costs, decode_rollouts, encode_costs, encode_rollouts
from pi2_msgs_py.report_msgs import encode_learned_cost, encode_robot_time
from pi2_msgs_py.ros_io import publisher, subscription
from pi2_msgs_py.run_status import encode_status
from pi2_msgs_py.trajectories import encode_trajectory
from pi2_msgs_py.work_msgs import encode_executor_ready, encode_rollout_request

stop = False


def _stop(*_):
    global stop
    stop = True


def main() -> int:
    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # our handler: stop the loop first
    node = Node("flooder")
    rng = np.random.default_rng(0)
    heard: dict[str, list[bytes]] = {tp.name: [] for tp in t.ALL_TOPICS}
    pubs = {tp.name: publisher(node, tp) for tp in t.ALL_TOPICS}
    decoders = {tp.name: tp.codec.decode for tp in t.ALL_TOPICS}

    def hear(name: str, data: bytes) -> None:  # keep real messages only (not our own bad ones)
        try:
            msg = decoders[name](bytes(data))
        except (MessageError, ValueError):
            return
        if getattr(msg, "run", "") == "intruder" or (isinstance(msg, dict) and msg.get("run") == "intruder"):
            return
        if len(heard[name]) < 50:
            heard[name].append(bytes(data))
        else:
            heard[name][-1] = bytes(data)

    for tp in t.ALL_TOPICS:
        subscription(node, tp, lambda b, n=tp.name: hear(n, b))
    sent = 0

    def bad_messages(name: str) -> list[bytes]:
        msgs = [rng.bytes(int(rng.integers(0, 200)))]  # garbage
        old = heard[name]
        if old:
            msgs.append(old[-1][: max(4, len(old[-1]) // 2)])  # truncated
            msgs.append(old[-1])  # a duplicate of the latest
            msgs.append(old[0])  # a stale one
        run = "intruder"
        if name in (t.ROLLOUTS.name,):
            msgs += [
                encode_rollouts(run=run, iteration=0, samples=rng.normal(size=(100, 30))),
                _with_bad_values(encode_rollouts(run="x", iteration=0, samples=np.ones((100, 30)))),
            ]
            if old:
                r = decode_rollouts(old[-1])
                msgs.append(
                    encode_rollouts(
                        run=r.run, iteration=r.iteration + 0, samples=np.ones((r.n_rollouts, r.n_params + 3))
                    )
                )  # wrong size
        elif name in (t.ROLLOUT_COSTS.name, t.ITERATION_COSTS.name):
            msgs.append(encode_costs(run=run, iteration=1, first=0, costs=np.ones((3, 100))))
            if old:
                m = decode_costs(old[-1])
                msgs.append(encode_costs(run=m.run, iteration=m.iteration, first=m.first, costs=np.ones((1, 7))))
                msgs.append(
                    _with_bad_values(
                        encode_costs(run=m.run, iteration=m.iteration, first=m.first, costs=np.ones((1, 100)))
                    )
                )
        elif name in (t.ROLLOUT_REQUESTS.name,):
            msgs.append(encode_rollout_request(run=run, iteration=3, executor="flood", rollouts=[1, 2, 3]))
        elif name == t.EXECUTOR_READY.name:
            msgs.append(encode_executor_ready(run=run, iteration=3, executor="flood", batch=100))
        elif name == t.RUN_STATUS.name:
            msgs.append(encode_status({"run": run, "state": "done"}))
        elif name == t.ROBOT_TIME.name:
            msgs.append(
                encode_robot_time(
                    run=run, iteration=1, rollout=0, executor="flood", reset=0.5, movement=1.0, measured=True
                )
            )
        elif name in (t.LEARNED_COST.name, t.PROGRESS.name):
            msgs.append(encode_learned_cost(run=run, iteration=5, cost=1.0))
        else:  # trajectories
            msgs.append(
                encode_trajectory(
                    run=run,
                    iteration=0,
                    rollout=0,
                    stamp_ns=0,
                    joint_names=["a"],
                    times=np.arange(1, 4) / 10,
                    positions=np.zeros((3, 1)),
                )
            )
        return msgs

    error = None
    try:
        while rclpy.ok() and not stop:
            rclpy.spin_once(node, timeout_sec=0.0)
            for name, pub in pubs.items():
                for m in bad_messages(name):
                    pub.publish(m)
                    sent += 1
            time.sleep(0.005)
    except Exception as exc:  # report what was sent whatever happened
        error = repr(exc)
    print(json.dumps({"sent": sent, "error": error}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _with_bad_values(data: bytes) -> bytes:
    """The same message with its last doubles replaced by NaN and inf."""
    b = bytearray(data)
    b[-8:] = np.array([np.nan]).tobytes()
    b[-16:-8] = np.array([np.inf]).tobytes()
    return bytes(b)


if __name__ == "__main__":
    sys.exit(main())
