"""The one QoS serializer: rclpy profiles (or dicts) as rosbag2 Jazzy's ``offered_qos_profiles``
channel metadata, and the small YAML emitter (yaml-cpp's block style) that writes it and the bag
metadata.  No rclpy import (profiles are duck-typed).

Policies are written as the strings of rmw's ``rmw_qos_*_policy_to_str`` (``keep_last``,
``reliable``, ``transient_local``, ``automatic`` ...), which rosbag2 Jazzy writes (metadata version
9) and reads back with ``rmw_qos_*_policy_from_str``.  rmw has no string for liveliness 2
(``MANUAL_BY_NODE``, deprecated): it is refused here, since rosbag2 could not read it back.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from typing import Any

__all__ = [
    "INFINITE_DURATION",
    "qos_profile_to_dict",
    "normalize_qos",
    "qos_profiles_yaml",
    "parse_qos_yaml",
    "yaml_dump",
]

INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
"""RMW_DURATION_INFINITE as rosbag2 writes it."""
_INFINITE_NS = 2**63 - 1

# rmw enum value -> the string rmw_qos_*_policy_to_str gives (what rosbag2 Jazzy writes).
_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"}
_QOS_KEYS = (
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
)
_QOS_DEFAULTS: dict[str, Any] = {
    "history": "keep_last",
    "depth": 0,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": INFINITE_DURATION,
    "lifespan": INFINITE_DURATION,
    "liveliness": "automatic",
    "liveliness_lease_duration": INFINITE_DURATION,
    "avoid_ros_namespace_conventions": False,
}


def _duration_to_dict(value: Any, *, resolve_defaults: bool) -> dict[str, int]:
    if value is None:
        return dict(INFINITE_DURATION)
    if isinstance(value, Mapping):
        sec, nsec = int(value["sec"]), int(value["nsec"])
    else:
        ns = int(value.nanoseconds) if hasattr(value, "nanoseconds") else int(value)
        if ns >= _INFINITE_NS:
            return dict(INFINITE_DURATION)
        sec, nsec = divmod(ns, 1_000_000_000)
    if resolve_defaults and sec == 0 and nsec == 0:
        return dict(INFINITE_DURATION)
    return {"sec": sec, "nsec": nsec}


def _policy(value: Any, table: Mapping[int, str], what: str) -> str:
    if isinstance(value, str):
        s = value.strip().lower()
        if s in table.values():
            return s
        raise ValueError(f"unknown {what} policy {value!r}")
    try:
        return table[int(value)]  # ints and IntEnums (rclpy's policies)
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"unknown {what} policy {value!r}") from None


def qos_profile_to_dict(profile: Any, *, resolve_defaults: bool = True) -> dict[str, Any]:
    """An rclpy ``QoSProfile`` (or a ``TopicEndpointInfo``, whose ``qos_profile`` is used) as a
    dict with rmw integer enums and ``{sec, nsec}`` durations.

    Duck-typed: rclpy is not imported. With ``resolve_defaults`` (default) the
    "unspecified/system default" values rclpy profiles carry are replaced by what Fast DDS reports
    for them in the ROS graph, i.e. what rosbag2 would record: zero durations -> infinite,
    liveliness SYSTEM_DEFAULT -> AUTOMATIC (measured here: a publisher created with
    ``QoSProfile(depth=1)`` is reported with ``deadline=Infinite, liveliness=1``); KEEP_ALL gets
    depth 0 (as rclcpp's ``KeepAll``; pi2_msgs_py.qos.qos_to_dict agrees). The graph itself
    reports ``history=UNKNOWN, depth=0`` for every publisher because DDS does not propagate
    history; this function keeps the publisher's real history, which rosbag2 accepts (and
    ignores on playback).
    """
    if hasattr(profile, "qos_profile") and not hasattr(profile, "history"):
        profile = profile.qos_profile
    liveliness = int(profile.liveliness)
    if resolve_defaults and liveliness == 0:
        liveliness = 1
    history, depth = int(profile.history), int(profile.depth)
    if resolve_defaults and history == 2:
        depth = 0  # KEEP_ALL ignores depth; rclcpp's KeepAll (and pi2_msgs_py.qos) write 0
    return {
        "history": history,
        "depth": depth,
        "reliability": int(profile.reliability),
        "durability": int(profile.durability),
        "deadline": _duration_to_dict(profile.deadline, resolve_defaults=resolve_defaults),
        "lifespan": _duration_to_dict(profile.lifespan, resolve_defaults=resolve_defaults),
        "liveliness": liveliness,
        "liveliness_lease_duration": _duration_to_dict(
            profile.liveliness_lease_duration, resolve_defaults=resolve_defaults
        ),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def normalize_qos(profile: Any) -> dict[str, Any]:
    """One profile (dict or QoSProfile-like) -> the dict rosbag2 Jazzy serializes: policies as
    rmw strings (``keep_last``, ``reliable``, ``transient_local``, ``automatic`` ...), durations as
    ``{sec, nsec}``, keys in rosbag2's order.

    Dict input may use rmw integers (KEEP_LAST=1, KEEP_ALL=2; RELIABLE=1, BEST_EFFORT=2;
    TRANSIENT_LOCAL=1, VOLATILE=2; AUTOMATIC=1), rclpy enums or the strings; durations as
    ``{sec, nsec}``, integer nanoseconds, an object with ``.nanoseconds`` or None (infinite).
    Missing keys take: keep_last, depth 0, reliable, volatile, infinite durations, automatic,
    False. Durations are written as given (a dict ``{sec: 0, nsec: 0}`` stays 0).
    """
    if not isinstance(profile, Mapping):
        profile = qos_profile_to_dict(profile)
    unknown = set(profile) - set(_QOS_KEYS)
    if unknown:
        raise ValueError(f"unknown QoS keys {sorted(unknown)}")
    p = {**_QOS_DEFAULTS, **profile}
    depth = int(p["depth"])
    if depth < 0:
        raise ValueError(f"negative QoS depth {depth}")
    return {
        "history": _policy(p["history"], _HISTORY, "history"),
        "depth": depth,
        "reliability": _policy(p["reliability"], _RELIABILITY, "reliability"),
        "durability": _policy(p["durability"], _DURABILITY, "durability"),
        "deadline": _duration_to_dict(p["deadline"], resolve_defaults=False),
        "lifespan": _duration_to_dict(p["lifespan"], resolve_defaults=False),
        "liveliness": _policy(p["liveliness"], _LIVELINESS, "liveliness"),
        "liveliness_lease_duration": _duration_to_dict(p["liveliness_lease_duration"], resolve_defaults=False),
        "avoid_ros_namespace_conventions": bool(p["avoid_ros_namespace_conventions"]),
    }


def qos_list(qos: Any) -> list[dict[str, Any]]:
    if qos is None:
        return []
    if isinstance(qos, Mapping) or not isinstance(qos, (list, tuple)):
        qos = [qos]
    return [normalize_qos(q) for q in qos]


# A tiny emitter producing yaml-cpp's block style (what rosbag2's YAML::Dump gives): two-space
# indents, sequences under a key indented by two, no trailing newline, '[]' for an empty
# sequence, '~' for null, "" for an empty string.
_PLAIN_RE = re.compile(r"[A-Za-z_/][A-Za-z0-9_/.\-]*")
_YAML_RESERVED = {"true", "false", "yes", "no", "on", "off", "null", "y", "n", "~"}


def _yaml_scalar(v: Any) -> str:
    if v is None:
        return "~"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    s = str(v)
    if _PLAIN_RE.fullmatch(s) and s.lower() not in _YAML_RESERVED:
        return s
    return json.dumps(s)  # a JSON string is a valid YAML double-quoted scalar


def _yaml_lines(node: Any, indent: int) -> list[str]:
    pad = " " * indent
    if isinstance(node, Mapping):
        lines: list[str] = []
        for k, v in node.items():
            if isinstance(v, Mapping) and v:
                lines.append(f"{pad}{k}:")
                lines.extend(_yaml_lines(v, indent + 2))
            elif isinstance(v, (list, tuple)):
                lines.append(f"{pad}{k}:")
                lines.extend(_yaml_lines(list(v), indent + 2))
            else:
                lines.append(f"{pad}{k}: {_yaml_scalar(v if not isinstance(v, Mapping) else None)}")
        return lines
    if isinstance(node, list):
        if not node:
            return [f"{pad}[]"]
        lines = []
        for item in node:
            if isinstance(item, (Mapping, list)) and item:
                sub = _yaml_lines(item, indent + 2)
                sub[0] = f"{pad}- {sub[0][indent + 2 :]}"
                lines.extend(sub)
            else:
                lines.append(f"{pad}- {_yaml_scalar(item)}")
        return lines
    return [f"{pad}{_yaml_scalar(node)}"]


def yaml_dump(node: Any) -> str:
    return "\n".join(_yaml_lines(node, 0))


def qos_profiles_yaml(profiles: Any) -> str:
    """The ``offered_qos_profiles`` channel metadata string, as rosbag2 Jazzy writes it.

    ``profiles``: a list of dicts or QoSProfile-likes (a single one is accepted too; see
    :func:`normalize_qos`). Jazzy serializes with metadata version 9, i.e. policy names as
    strings (``history: keep_last``), not the integers earlier distributions wrote; rosbag2 and
    rosbags read both. An empty list gives ``[]``. Example::

        - history: keep_last
          depth: 1
          reliability: reliable
          durability: transient_local
          deadline:
            sec: 9223372036
            nsec: 854775807
          ...
          avoid_ros_namespace_conventions: false
    """
    return yaml_dump(qos_list(profiles))


def parse_qos_yaml(text: str) -> list[dict[str, Any]]:
    """Best effort (needs PyYAML): channel metadata of another file -> normalised profiles."""
    if not text:
        return []
    try:
        import yaml  # type: ignore[import-untyped]

        items = yaml.safe_load(text)
        return [normalize_qos(i) for i in items or []]
    except Exception:  # noqa: BLE001 - unknown formats just lose the rosbag2 copy of the QoS
        return []
