"""Every node's parameters, read through the standard parameter services (ROS: a client of
``list_parameters``, ``get_parameter_types`` and ``get_parameters``, no recorder state).

:class:`ParameterCollector` asks each node of its node's namespace for its parameters, once, as
soon as it appears, and hands ``(fully qualified name, {parameter: JSON value or "null"})`` to its
callback; a parameter declared but unset is "null" (``get_parameters`` answers nothing at all if
one of the names asked for has no value, so the types are asked for first).
"""

from __future__ import annotations

import json
from collections.abc import Callable

from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

__all__ = ["ParameterCollector", "new_peers"]


def new_peers(me: str, namespace: str, nodes: list[tuple[str, str]], asked: set[str]) -> list[str]:
    """The fully qualified names of ``nodes`` (name, namespace) in ``namespace`` not yet ``asked``, but ``me``."""
    out = []
    for name, ns in nodes:
        fq = (ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name
        if fq != me and ns == namespace and fq not in asked:
            out.append(fq)
    return out


class ParameterCollector:
    def __init__(self, node: Node, on_parameters: Callable[[str, dict[str, str]], None]) -> None:
        self.node, self.on_parameters = node, on_parameters
        self.asked: set[str] = set()

    def poll(self) -> None:
        """Ask every node that has appeared since the last poll."""
        node = self.node
        nodes = node.get_node_names_and_namespaces()
        for fq in new_peers(node.get_fully_qualified_name(), node.get_namespace(), nodes, self.asked):
            self.asked.add(fq)
            client = AsyncParameterClient(node, fq)
            future = client.list_parameters()
            future.add_done_callback(lambda f, fq=fq, client=client: self._got_names(fq, client, f))

    def _got_names(self, fq: str, client: AsyncParameterClient, future) -> None:
        result = future.result()
        if result is None or not result.result.names:
            return
        names = list(result.result.names)
        client.get_parameter_types(names).add_done_callback(lambda f: self._got_types(fq, client, names, f))

    def _got_types(self, fq: str, client: AsyncParameterClient, names: list[str], future) -> None:
        result = future.result()
        if result is None:
            return
        kinds = dict(zip(names, result.types))
        have = [n for n in names if kinds.get(n, 0) != 0]  # 0: PARAMETER_NOT_SET
        unset = {n: "null" for n in names if n not in have}
        client.get_parameters(have).add_done_callback(lambda f: self._got_values(fq, have, unset, f))

    def _got_values(self, fq: str, names: list[str], unset: dict[str, str], future) -> None:
        result = future.result()
        if result is None or len(result.values) != len(names):
            return
        values = {n: json.dumps(parameter_value_to_python(v)) for n, v in zip(names, result.values)}
        self.on_parameters(fq, {**values, **unset})
