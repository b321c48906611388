"""Message definitions and names as rosbag2 (Jazzy) stores them: ``pkg/msg/Type`` schema names,
the ``ros2msg`` schema text (the ``.msg`` file with its dependencies appended), the ``RIHS01_``
type hash, and fully qualified topic names.  No rclpy.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from collections.abc import Iterable
from pathlib import Path

__all__ = [
    "MessageDefinitionNotFound",
    "DELIMITER",
    "normalize_type_name",
    "normalize_topic",
    "default_share_dirs",
    "message_definition",
    "type_description_hash",
]


class MessageDefinitionNotFound(LookupError):
    """No installed ``.msg`` file for a type (or one of its dependencies)."""


# Copied from rosbag2 Jazzy's LocalMessageDefinitionSource: the field type at the start of a line.
# Comments ('#'), bounded strings ('string<=N name', no whitespace after the type) and constants of
# builtin types never yield a dependency.
_MSG_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+", re.ASCII)
_TYPENAME_RE = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$", re.ASCII)
# rosbag2's list plus 'wstring' (rosbag2 Jazzy lacks it and would fall back to IDL for such types).
_PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)
_MAX_DEPTH = 50
DELIMITER = "=" * 80


def normalize_type_name(type_name: str) -> str:
    """``'pkg/Type'`` or ``'pkg/msg/Type'`` -> ``'pkg/msg/Type'`` (ValueError otherwise)."""
    m = _TYPENAME_RE.match(type_name)
    if not m:
        raise ValueError(f"not a ROS 2 message type name ('pkg/msg/Type'): {type_name!r}")
    return f"{m.group(1)}/msg/{m.group(2)}"


def default_share_dirs() -> list[Path]:
    """``<prefix>/share`` for every prefix in ``AMENT_PREFIX_PATH``, then ``sys.prefix``."""
    out: list[Path] = []
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        d = Path(prefix) / "share"
        if d not in out:
            out.append(d)
    return out


def _dirs(share_dirs: Iterable[str | os.PathLike[str]] | None) -> tuple[Path, ...]:
    return tuple(Path(d) for d in share_dirs) if share_dirs is not None else tuple(default_share_dirs())


def _find_definition_file(pkg: str, name: str, ext: str, dirs: tuple[Path, ...]) -> Path | None:
    for d in dirs:
        p = d / pkg / "msg" / f"{name}{ext}"
        if p.is_file():
            return p
    return None


def _parse_msg_dependencies(text: str, package: str) -> list[str]:
    deps: set[str] = set()
    for m in _MSG_FIELD_TYPE_RE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVE_TYPES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)  # rosbag2 keeps them in a std::set<std::string>: byte-wise sorted


@functools.lru_cache(maxsize=512)
def _definition(type_name: str, dirs: tuple[Path, ...]) -> str:
    specs: dict[str, tuple[str, list[str]]] = {}

    def spec(short: str) -> tuple[str, list[str]]:
        if short not in specs:
            m = _TYPENAME_RE.match(short)
            if not m:
                raise MessageDefinitionNotFound(f"unparseable dependency {short!r} of {type_name}")
            pkg, name = m.groups()
            path = _find_definition_file(pkg, name, ".msg", dirs)
            if path is None:
                raise MessageDefinitionNotFound(
                    f"no {pkg}/msg/{name}.msg (needed for {type_name}) under any of {[str(d) for d in dirs]}"
                )
            with open(path, encoding="utf-8", newline="") as f:
                text = f.read()
            specs[short] = (text, _parse_msg_dependencies(text, pkg))
        return specs[short]

    seen: set[str] = set()  # like rosbag2: the root is not in it

    def append(short: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f"reached max recursion depth resolving definition of {type_name}")
        text, deps = spec(short)
        parts = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                parts.append(f"\n{DELIMITER}\nMSG: {dep}\n")
                parts.append(append(dep, depth - 1))
        return "".join(parts)

    pkg, _, name = type_name.split("/")
    return append(f"{pkg}/{name}", _MAX_DEPTH)


def message_definition(type_name: str, *, share_dirs: Iterable[str | os.PathLike[str]] | None = None) -> str:
    """The ``ros2msg`` schema text of ``type_name`` exactly as rosbag2 Jazzy writes it.

    The root ``.msg`` file's text as installed (comments and all), then for every dependency, each
    once, depth first: ``"\\n" + "=" * 80 + "\\n" + "MSG: pkg/Type\\n" + its .msg text``.

    Decisions, from rosbag2 Jazzy's ``LocalMessageDefinitionSource::get_full_text``:

    * The ``MSG:`` line names the dependency ``pkg/Type`` (no ``/msg/``): rosbag2 prints the type
      as it appears in the .msg file, qualified with the package for same-package types. Real
      rosbag2 MCAP files show ``MSG: test_msgs/BasicTypes``; rosbags' own writer also writes
      ``pkg/Type``. mcap-ros2-support and rosbags parse either form.
    * Dependencies of one message are visited in sorted order (rosbag2 keeps them in a
      ``std::set``), not in order of first appearance; a type already emitted anywhere is skipped.
    * A ``"\\n"`` is added before each delimiter even though .msg files end with a newline, so
      there is an empty line before each ``====`` line (as in rosbag2's files).
    * Same-package types (``JointTrajectoryPoint``) resolve to the message's own package; there
      is no special case for a bare ``Header`` (ROS 2 .msg files write ``std_msgs/Header``).
    * ``wstring`` counts as builtin (rosbag2 Jazzy would look for ``pkg/wstring`` and fall back to
      IDL). There is no IDL fallback: a type without ``.msg`` raises
      :class:`MessageDefinitionNotFound`.

    ``share_dirs``: directories holding ``<pkg>/msg/<Type>.msg`` (default
    :func:`default_share_dirs`); the first one that has the file wins.
    """
    return _definition(normalize_type_name(type_name), _dirs(share_dirs))


def type_description_hash(type_name: str, *, share_dirs: Iterable[str | os.PathLike[str]] | None = None) -> str:
    """The ``RIHS01_...`` hash from the installed ``<Type>.json`` ('' when not found)."""
    full = normalize_type_name(type_name)
    pkg, _, name = full.split("/")
    path = _find_definition_file(pkg, name, ".json", _dirs(share_dirs))
    if path is None:
        return ""
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
        for entry in doc.get("type_hashes", []):
            if entry.get("type_name") == full:
                return str(entry.get("hash_string", ""))
    except (OSError, ValueError, AttributeError):
        pass
    return ""


def normalize_topic(name: str) -> str:
    """Topic names are stored fully qualified, as rosbag2 records them: ``'x'`` -> ``'/x'``."""
    name = str(name).strip()
    if not name or name == "/":
        raise ValueError("empty topic name")
    return name if name.startswith("/") else "/" + name
