"""Recover a recording whose writer died: copy every complete message into a new, finalized file."""

from __future__ import annotations

import dataclasses
import itertools
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from .reader import ScanState, opcode_name, parse_record, scan
from .writer import ROSBAG2_METADATA_NAME, BagWriter, MiB, _Topic

__all__ = ["RecoveryReport", "recover"]


@dataclasses.dataclass
class RecoveryReport:
    """What :func:`recover` found and copied."""

    messages: int = 0  # messages copied
    chunks: int = 0  # complete chunks whose messages were copied
    topics: dict[str, int] = dataclasses.field(default_factory=dict)  # messages per topic
    truncated: bool = False  # the input had no valid footer
    error: str | None = None  # why the scan of the input stopped early (None: clean end)
    types: dict[str, str] = dataclasses.field(default_factory=dict)  # topic -> schema name
    corrupt_chunks: int = 0  # complete chunk records that failed decompression / CRC
    skipped_messages: int = 0  # messages on channels never defined in the readable part
    metadata: int = 0  # metadata records copied (rosbag2's own is regenerated, not counted)
    attachments: int = 0
    source_bytes: int = 0
    recovered_bytes: int = 0  # bytes of the input up to the last complete record


def recover(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    compression: str = "zstd",
    chunk_size: int = 4 * MiB,
) -> RecoveryReport:
    """Copy every complete message of ``src`` into a new, finalized MCAP file ``dst``.

    ``src`` is read front to back without any index (so it works when the writer was killed
    and there is no summary or footer): schemas, channels, metadata, attachments, and the
    messages of every complete chunk (CRC-checked; a corrupt one is skipped and counted) or
    outside chunks; the scan stops at the first truncated record. ``dst`` keeps the header
    profile, schemas, channel metadata (QoS) and message times/sequences; a ``rosbag2`` metadata
    record is regenerated for the copied content. On an intact file this is a plain copy.

    Raises NotMcapError when ``src`` is not MCAP (nothing is written), ValueError when ``dst`` is
    ``src``.
    """
    src_p, dst_p = Path(src), Path(dst)
    if dst_p.exists() and src_p.exists() and os.path.samefile(src_p, dst_p):
        raise ValueError("recover: the output must not be the input file")
    report = RecoveryReport()
    with open(src_p, "rb") as f:
        state = ScanState()
        records = scan(f, state)  # raises NotMcapError before anything is written
        header, records = _header(records, state)
        writer = BagWriter(
            dst_p,
            compression=compression,
            chunk_size=chunk_size,
            profile=header.profile,
            rosbag2_metadata=header.profile == "ros2",
        )
        try:
            _copy_data_section(records, _Copy(writer, report, keep_rosbag2=header.profile != "ros2"), report)
            writer.close()
        except BaseException:
            writer.close()
            dst_p.unlink(missing_ok=True)
            raise
    report.truncated = not state.complete
    if state.error is not None:
        report.error = state.error if report.error is None else f"{report.error}; {state.error}"
    report.source_bytes = state.size
    report.recovered_bytes = state.offset
    return report


def _header(
    records: Iterator[tuple[int, int, bytes]], state: ScanState
) -> tuple[Header, Iterator[tuple[int, int, bytes]]]:
    """The source's header (a ros2 one when it has none) and the records after it."""
    first = next(records, None)
    if first is not None and first[0] == Opcode.HEADER:
        return parse_record(first[0], first[2]), records
    if first is None:
        return Header(profile="ros2", library=""), records
    state.error = f"first record is {opcode_name(first[0])}, not a header"
    return Header(profile="ros2", library=""), itertools.chain([first], records)


def _copy_data_section(records: Iterable[tuple[int, int, bytes]], copy: _Copy, report: RecoveryReport) -> None:
    """Every record of the data section, chunks opened (a corrupt chunk is counted and skipped);
    the summary section after DATA_END repeats what was copied and is only read to its footer."""
    in_data = True
    for opcode, _offset, body in records:
        if not in_data:
            continue
        if opcode == Opcode.DATA_END:
            in_data = False
        elif opcode == Opcode.CHUNK:
            try:
                inner = breakup_chunk(parse_record(opcode, body), validate_crc=True)
            except Exception as exc:  # noqa: BLE001
                report.corrupt_chunks += 1
                report.error = report.error or f"corrupt chunk skipped: {exc}"
                continue
            for rec in inner:
                copy(rec)
            report.chunks += 1
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.METADATA, Opcode.ATTACHMENT):
            copy(parse_record(opcode, body))


class _Copy:
    """Copies one record of the source into the writer, and counts it in the report."""

    def __init__(self, writer: BagWriter, report: RecoveryReport, *, keep_rosbag2: bool) -> None:
        self.writer, self.report, self.keep_rosbag2 = writer, report, keep_rosbag2
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, _Topic] = {}

    def __call__(self, rec: Any) -> None:
        if isinstance(rec, Schema):
            self.schemas.setdefault(rec.id, rec)
        elif isinstance(rec, Channel):
            self._channel(rec)
        elif isinstance(rec, Message):
            self._message(rec)
        elif isinstance(rec, Metadata):
            if rec.name == ROSBAG2_METADATA_NAME and not self.keep_rosbag2:
                return  # regenerated by the writer for the recovered content
            with self.writer._lock:
                self.writer._add_metadata_locked(rec.name, rec.metadata)
            self.report.metadata += 1
        elif isinstance(rec, Attachment):
            self.writer._add_attachment(rec)
            self.report.attachments += 1

    def _channel(self, rec: Channel) -> None:
        if rec.id in self.channels:
            return
        sc = self.schemas.get(rec.schema_id) if rec.schema_id else None
        self.channels[rec.id] = self.writer._add_raw_channel(rec.topic, sc, rec)
        self.report.types.setdefault(rec.topic, sc.name if sc else "")
        self.report.topics.setdefault(rec.topic, 0)

    def _message(self, rec: Message) -> None:
        t = self.channels.get(rec.channel_id)
        if t is None:
            self.report.skipped_messages += 1
            return
        with self.writer._lock:
            self.writer._write_locked(t, rec.data, rec.log_time, rec.publish_time, rec.sequence)
        self.report.messages += 1
        self.report.topics[t.name] = self.report.topics.get(t.name, 0) + 1
