"""Write one rosbag2-compatible MCAP file: :class:`BagWriter`.

What rosbag2 Jazzy writes, and therefore what this writes (checked against the jazzy branch of
ros2/rosbag2 -- ``rosbag2_cpp/.../local_message_definition_source.cpp``,
``rosbag2_storage/src/rosbag2_storage/qos.cpp``, ``rosbag2_storage_mcap/src/mcap_storage.cpp``
-- and against MCAP files recorded by rosbag2 in that repository's test resources):

* header profile ``ros2``; one schema per message type, named ``pkg/msg/Type``, encoding
  ``ros2msg``, data = :func:`~.schema.message_definition`; one channel per topic, fully qualified
  name (leading ``/``), message encoding ``cdr``, channel metadata ``offered_qos_profiles`` (YAML,
  :func:`~.qos_yaml.qos_profiles_yaml`) and ``topic_type_hash`` (``RIHS01_...``, empty when unknown);
* on close a Metadata record named ``rosbag2`` with key ``serialized_metadata`` (the bag's
  metadata YAML, version 9), as rosbag2's ``update_metadata`` writes it. Readers here do not
  need it (rosbags and mcap read the summary), rosbag2 uses it for ``custom_data``/``ros_distro``.

Crash safety: the file is written unbuffered, so every chunk the mcap writer finishes is handed
to the kernel at once. A writer killed with SIGKILL loses only the chunk in progress (and the
summary/footer); :func:`~.recovery.recover` rewrites the rest into a valid file. ``flush()``
bounds what can be lost at the price of smaller, less compressed chunks.
"""

from __future__ import annotations

import dataclasses
import json
import os
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mcap
from mcap.records import Attachment, Channel, Metadata, Schema
from mcap.writer import CompressionType, IndexType, Writer

from .qos_yaml import parse_qos_yaml, qos_list, yaml_dump
from .schema import default_share_dirs, message_definition, normalize_topic, normalize_type_name, type_description_hash

__all__ = ["BagWriter", "MiB", "LIBRARY", "ROSBAG2_METADATA_NAME"]

MiB = 1024 * 1024
LIBRARY = f"pi2_learner recorder (mcap-python {getattr(mcap, '__version__', '?')})"
ROSBAG2_METADATA_NAME = "rosbag2"
ROSBAG2_METADATA_VERSION = 9  # Jazzy's BagMetadata version
_INFINITE_NS = 2**63 - 1


class _FileSink:
    """Unbuffered file for mcap's Writer: each finished chunk reaches the kernel immediately
    (the Writer already batches records, so there is no cost in small writes)."""

    def __init__(self, path: Path, *, exclusive: bool = False) -> None:
        # readable and writable by the user only (0600), whatever the umask: a recording holds
        # everything about a run; ``exclusive``: a file that exists is FileExistsError (O_EXCL), so
        # that two writers never share one file
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | (os.O_EXCL if exclusive else os.O_TRUNC), 0o600)
        os.fchmod(fd, 0o600)
        self._f = open(fd, "wb", buffering=0)  # noqa: SIM115
        self._pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        done = 0
        while done < len(view):
            n = self._f.write(view[done:])
            if n is None:
                raise BlockingIOError("non-blocking write to a bag file")
            done += n
        self._pos += done
        return done

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._f.close()


@dataclasses.dataclass
class _Topic:
    name: str
    channel_id: int
    type_name: str
    message_encoding: str
    qos: list[dict[str, Any]]
    type_hash: str
    count: int = 0


_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class BagWriter:
    """Write one rosbag2-compatible MCAP file (see the module docstring).

    ``BagWriter(path, *, compression="zstd", chunk_size=4 MiB, metadata=None)``; usable as a
    context manager. Not tied to rclpy: ``write`` takes CDR bytes (a ``raw=True`` subscription's
    message). Thread-safe (one lock).

    * ``compression``: ``"zstd"`` (default), ``"lz4"`` or ``"none"`` (chunked, uncompressed).
    * ``chunk_size``: a chunk is finished once its uncompressed size exceeds this.
    * ``metadata``: ``{name: {key: value}}`` Metadata records written at once.
    * ``rosbag2_metadata``: write rosbag2's ``rosbag2``/``serialized_metadata`` record on close;
      ``profile``: the header's profile (:func:`~.recovery.recover` keeps the source's).
    * ``exclusive``: create the file, FileExistsError if it exists (O_EXCL); else it is truncated.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        compression: str = "zstd",
        chunk_size: int = 4 * MiB,
        metadata: Mapping[str, Mapping[str, Any]] | None = None,
        rosbag2_metadata: bool = True,
        profile: str = "ros2",
        exclusive: bool = False,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(_COMPRESSION)}, not {compression!r}")
        if int(chunk_size) <= 0:
            raise ValueError("chunk_size must be positive")
        self._path = Path(path)
        self._lock = threading.RLock()
        self._share_dirs = tuple(default_share_dirs())
        self._rosbag2_metadata = rosbag2_metadata and profile == "ros2"
        self._schemas: dict[tuple[str, str, bytes], int] = {}
        self._topics: dict[str, _Topic] = {}
        self._message_count = 0
        self._start_ns: int | None = None
        self._end_ns = 0
        self._closed = False
        self._sink = _FileSink(self._path, exclusive=exclusive)
        try:
            self._writer = Writer(
                self._sink,  # type: ignore[arg-type]
                chunk_size=int(chunk_size),
                compression=_COMPRESSION[compression],
                index_types=IndexType.ALL,
                repeat_channels=True,
                repeat_schemas=True,
                use_chunking=True,
                use_statistics=True,
                use_summary_offsets=True,
                enable_crcs=True,
            )
            self._writer.start(profile=profile, library=LIBRARY)
            for name, data in (metadata or {}).items():
                self.add_metadata(name, data)
        except BaseException:
            self._sink.close()
            raise

    # -- properties --------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        return self._message_count

    @property
    def bytes_written(self) -> int:
        """Bytes handed to the operating system so far (grows when a chunk is finished)."""
        return self._sink.tell()

    # -- registration ------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"BagWriter for {self._path} is closed")

    def _schema_id(self, name: str, encoding: str, data: bytes) -> int:
        key = (name, encoding, data)
        if key not in self._schemas:
            self._schemas[key] = self._writer.register_schema(name=name, encoding=encoding, data=data)
        return self._schemas[key]

    def add_topic(
        self,
        name: str,
        type_name: str,
        *,
        qos: Any = None,
        definition: str | None = None,
    ) -> int:
        """Register a topic; returns its channel id.

        ``type_name``: ``'pkg/msg/Type'`` (``'pkg/Type'`` is normalised). The schema (one per
        type) holds :func:`message_definition` unless ``definition`` gives the text.
        ``qos``: the publisher's offered profile(s): dict, list of dicts, QoSProfile(-like) or
        None (written as ``[]``). A second call for a registered topic with the same type returns
        the existing id (its first QoS is kept); with another type it raises ValueError.
        """
        topic = normalize_topic(name)
        type_name = normalize_type_name(type_name)
        with self._lock:
            self._check_open()
            if topic in self._topics:
                existing = self._topics[topic]
                if existing.type_name != type_name:
                    raise ValueError(f"topic {topic} is registered with type {existing.type_name}, not {type_name}")
                return existing.channel_id
            profiles = qos_list(qos)
            text = definition if definition is not None else message_definition(type_name, share_dirs=self._share_dirs)
            type_hash = type_description_hash(type_name, share_dirs=self._share_dirs)
            schema_id = self._schema_id(type_name, "ros2msg", text.encode("utf-8"))
            channel_id = self._writer.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=schema_id,
                metadata={
                    "offered_qos_profiles": yaml_dump(profiles),
                    "topic_type_hash": type_hash,
                },
            )
            self._topics[topic] = _Topic(topic, channel_id, type_name, "cdr", profiles, type_hash)
            return channel_id

    def _add_raw_channel(self, topic: str, schema: Schema | None, channel: Channel) -> _Topic:
        """Copy a channel (and its schema) of another file verbatim (used by :func:`recover`)."""
        with self._lock:
            self._check_open()
            schema_id = 0
            if schema is not None:
                schema_id = self._schema_id(schema.name, schema.encoding, bytes(schema.data))
            channel_id = self._writer.register_channel(
                topic=topic,
                message_encoding=channel.message_encoding,
                schema_id=schema_id,
                metadata=dict(channel.metadata),
            )
            t = _Topic(
                topic,
                channel_id,
                schema.name if schema is not None else "",
                channel.message_encoding,
                parse_qos_yaml(channel.metadata.get("offered_qos_profiles", "")),
                channel.metadata.get("topic_type_hash", ""),
            )
            key = topic
            while key in self._topics:  # a file may hold two channels on one topic
                key += "\x00"  # (only write() looks topics up by name; recover() does not)
            self._topics[key] = t
            return t

    # -- writing -----------------------------------------------------------------------------
    def write(
        self,
        topic: str,
        data: bytes | bytearray | memoryview,
        *,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int | None = None,
    ) -> None:
        """Append one serialized (CDR) message to a registered topic.

        ``log_time_ns``: receive time (rosbag2's ``recv_timestamp``, the message's log time);
        ``publish_time_ns`` defaults to it. ``sequence`` defaults to a per-channel counter
        starting at 1 (MCAP reserves 0 for "no sequence"; rosbag2 itself always writes 0).
        """
        key = normalize_topic(topic)
        with self._lock:
            self._check_open()
            t = self._topics.get(key)
            if t is None:
                raise KeyError(f"topic {key} was not added (add_topic) to {self._path}")
            self._write_locked(t, data, log_time_ns, publish_time_ns, sequence)

    def _write_locked(
        self,
        t: _Topic,
        data: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None,
        sequence: int | None,
    ) -> None:
        log_time = int(log_time_ns)
        publish_time = log_time if publish_time_ns is None else int(publish_time_ns)
        if not (0 <= log_time < 2**64 and 0 <= publish_time < 2**64):
            raise ValueError("timestamps must be non-negative 64-bit nanoseconds")
        t.count += 1
        seq = t.count if sequence is None else int(sequence)
        self._writer.add_message(
            channel_id=t.channel_id,
            log_time=log_time,
            data=data if isinstance(data, bytes) else bytes(data),
            publish_time=publish_time,
            sequence=seq & 0xFFFFFFFF,
        )
        self._message_count += 1
        self._start_ns = log_time if self._start_ns is None else min(self._start_ns, log_time)
        self._end_ns = max(self._end_ns, log_time)

    def add_metadata(self, name: str, data: Mapping[str, Any]) -> Metadata:
        """Write a Metadata record; returns it. MCAP metadata values are strings: ``str`` values
        are kept, anything else is JSON-encoded (``json.dumps``; decode with ``json.loads``).
        The name ``rosbag2`` is reserved while the writer writes rosbag2's record."""
        name = str(name)
        with self._lock:
            self._check_open()
            if name == ROSBAG2_METADATA_NAME and self._rosbag2_metadata:
                raise ValueError("metadata name 'rosbag2' is reserved for rosbag2's bag metadata")
            return self._add_metadata_locked(name, data)

    def _add_metadata_locked(self, name: str, data: Mapping[str, Any]) -> Metadata:
        values = {str(k): v if isinstance(v, str) else json.dumps(v) for k, v in data.items()}
        self._writer.add_metadata(name=name, data=values)
        return Metadata(name=name, metadata=values)

    def _add_attachment(self, att: Attachment) -> None:
        with self._lock:
            self._check_open()
            self._writer.add_attachment(
                create_time=att.create_time,
                log_time=att.log_time,
                name=att.name,
                media_type=att.media_type,
                data=att.data,
            )

    def flush(self) -> None:
        """End the chunk in progress (if it holds messages) and hand everything to the kernel."""
        with self._lock:
            self._check_open()
            self._writer.flush()

    def rosbag2_serialized_metadata(self) -> str:
        """rosbag2's bag metadata (version 9 YAML) for what has been written so far."""
        with self._lock:
            start = self._start_ns if self._start_ns is not None else _INFINITE_NS
            duration = self._end_ns - self._start_ns if self._start_ns is not None else 0
            topics = [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type_name,
                        "serialization_format": t.message_encoding,
                        "offered_qos_profiles": t.qos,
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": t.count,
                }
                for t in self._topics.values()
            ]
            doc = {
                "version": ROSBAG2_METADATA_VERSION,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": self._message_count,
                "topics_with_message_count": topics,
                "compression_format": "",
                "compression_mode": "",
                "relative_file_paths": [self._path.name],
                "files": [
                    {
                        "path": self._path.name,
                        "starting_time": {"nanoseconds_since_epoch": start},
                        "duration": {"nanoseconds": duration},
                        "message_count": self._message_count,
                    }
                ],
                "custom_data": None,
                "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
            }
            return yaml_dump(doc)

    def close(self) -> None:
        """Finish the file (last chunk, rosbag2 metadata record, summary, indexes, footer) and
        close it. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                if self._rosbag2_metadata:
                    self._add_metadata_locked(
                        ROSBAG2_METADATA_NAME,
                        {"serialized_metadata": self.rosbag2_serialized_metadata()},
                    )
                self._writer.finish()
            finally:
                self._sink.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"BagWriter({str(self._path)!r}, {state}, {self._message_count} messages)"
