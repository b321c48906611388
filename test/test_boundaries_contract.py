"""The contract's bounds at, just inside and just outside their values (pi2_msgs_py's ids.py and
work_msgs.py: run ids of 1-64 characters of [A-Za-z0-9_-], iterations, rollouts and batches in
[0, 2**31), a request's rollout indices below K)."""

from __future__ import annotations

import numpy as np
import pytest

from pi2_msgs_py.ids import MessageError, format_id, parse_id
from pi2_msgs_py.iteration_msgs import decode_costs, encode_costs
from pi2_msgs_py.work_msgs import (
    decode_executor_ready,
    decode_rollout_request,
    encode_executor_ready,
    encode_rollout_request,
)

LIMIT = 2**31


@pytest.mark.parametrize("value, ok", [(0, True), (-1, False), (LIMIT - 1, True), (LIMIT, False)])
@pytest.mark.parametrize("part", ["iteration", "rollout"])
def test_ids_take_indices_in_0_to_2_pow_31(part, value, ok):
    kwargs = {"iteration": 0, "rollout": 0, part: value}
    if ok:
        text = format_id("r", **kwargs)
        assert parse_id(text) == ("r", kwargs["iteration"], kwargs["rollout"])
    else:
        with pytest.raises(MessageError, match=part):
            format_id("r", **kwargs)
        if value >= 0:  # the text form of an index too large is refused when read, too
            with pytest.raises(MessageError, match="below 2\\*\\*31"):
                parse_id(f"r/{kwargs['iteration']}/{kwargs['rollout']}")


@pytest.mark.parametrize("length, ok", [(0, False), (1, True), (64, True), (65, False)])
def test_run_ids_of_1_to_64_characters(length, ok):
    run = "a" * length
    if ok:
        assert parse_id(format_id(run, 0, 0))[0] == run
    else:
        with pytest.raises(MessageError, match="1-64 characters"):
            format_id(run, 0, 0)


@pytest.mark.parametrize("first, n, ok", [(LIMIT - 1, 1, True), (LIMIT - 2, 2, True), (LIMIT - 1, 2, False)])
def test_a_cost_chunks_last_rollout_is_below_2_pow_31(first, n, ok):
    rows = np.ones((n, 3))
    if ok:
        chunk = decode_costs(encode_costs(run="r", iteration=0, first=first, costs=rows))
        assert chunk.rollouts[-1] == LIMIT - 1
    else:
        with pytest.raises(MessageError, match="exceed 2\\*\\*31"):
            encode_costs(run="r", iteration=0, first=first, costs=rows)


@pytest.mark.parametrize("batch, ok", [(0, True), (LIMIT - 1, True), (LIMIT, False), (-1, False)])
def test_an_executors_batch_in_0_to_2_pow_31(batch, ok):
    if ok:
        buf = encode_executor_ready(run="r", iteration=0, executor="e", batch=batch)
        assert decode_executor_ready(buf).batch == batch
    else:
        with pytest.raises(MessageError, match="batch"):
            encode_executor_ready(run="r", iteration=0, executor="e", batch=batch)


@pytest.mark.parametrize("top, ok", [(3, True), (4, False)])
def test_a_requests_rollout_indices_are_below_k(top, ok):
    buf = encode_rollout_request(run="r", iteration=0, executor="e", rollouts=[0, top])
    if ok:
        assert decode_rollout_request(buf, n_rollouts=4).rollouts == (0, top)
    else:
        with pytest.raises(MessageError, match="not below 4"):
            decode_rollout_request(buf, n_rollouts=4)
