"""Read the recorder's MCAP files: metadata records and raw messages, from a finalized file through
its index, from an unfinished one (a writer killed) by scanning its records up to the damage.
"""

from __future__ import annotations

import dataclasses
import io
import os
import struct
from collections.abc import Iterable, Iterator
from typing import Any, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from .schema import normalize_topic

__all__ = ["MCAP_MAGIC", "NotMcapError", "is_finalized", "read_metadata", "iter_raw", "channel_topics"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_TAIL = 1 + 8 + 20 + 8  # footer opcode + length + body, then closing magic


class NotMcapError(ValueError):
    """The file does not start with the MCAP magic."""


_RECORD_SIZE_LIMIT = 4 * 2**30


@dataclasses.dataclass
class ScanState:
    size: int = 0
    offset: int = 0  # end of the last complete record
    complete: bool = False  # footer and closing magic found
    error: str | None = None


def opcode_name(op: int) -> str:
    try:
        return Opcode(op).name.title().replace("_", "")  # CHUNK_INDEX -> ChunkIndex
    except ValueError:
        return f"opcode 0x{op:02x}"


def scan(f: BinaryIO, state: ScanState) -> Iterator[tuple[int, int, bytes]]:
    """Yield ``(opcode, offset, body)`` of every complete top-level record, without seeking
    backwards or trusting any index; stops quietly at a truncated or implausible record
    (``state`` says why). Raises NotMcapError when the magic is wrong."""
    f.seek(0, io.SEEK_END)
    state.size = f.tell()
    f.seek(0)
    if f.read(8) != MCAP_MAGIC:
        raise NotMcapError("not an MCAP file (no MCAP magic at the start)")
    state.offset = 8
    while True:
        head = f.read(9)
        if not head:
            state.error = f"file ends at offset {state.offset} without a footer"
            return
        if len(head) < 9:
            state.error = f"truncated record header at offset {state.offset}"
            return
        opcode, length = struct.unpack("<BQ", head)
        remaining = state.size - state.offset - 9
        if opcode == 0:
            state.error = f"invalid record (opcode 0x00) at offset {state.offset}"
            return
        if length > remaining or length > _RECORD_SIZE_LIMIT:
            state.error = (
                f"truncated {opcode_name(opcode)} record at offset {state.offset}: "
                f"{length} bytes declared, {max(remaining, 0)} present"
            )
            return
        body = f.read(length)
        if len(body) < length:
            state.error = f"short read of {opcode_name(opcode)} record at offset {state.offset}"
            return
        yield opcode, state.offset, body
        state.offset += 9 + length
        if opcode == Opcode.FOOTER:
            if f.read(8) == MCAP_MAGIC:
                state.complete = True
                state.offset += 8
            else:
                state.error = f"footer at offset {state.offset - 9 - length} lacks the closing magic"
            return


def parse_record(opcode: int, body: bytes) -> Any:
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.HEADER:
        return Header.read(stream)
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    if opcode == Opcode.CHUNK:
        return Chunk.read(stream)
    if opcode == Opcode.METADATA:
        return Metadata.read(stream)
    if opcode == Opcode.ATTACHMENT:
        return Attachment.read(stream)
    if opcode == Opcode.FOOTER:
        return Footer.read(stream)
    return None


def is_finalized(f: BinaryIO) -> bool:
    f.seek(0, io.SEEK_END)
    size = f.tell()
    if size < 8 + _FOOTER_TAIL:
        return False
    f.seek(size - _FOOTER_TAIL)
    tail = f.read(_FOOTER_TAIL)
    f.seek(0)
    return tail[-8:] == MCAP_MAGIC and tail[0] == Opcode.FOOTER and struct.unpack("<Q", tail[1:9])[0] == 20


def iter_scanned(f: BinaryIO) -> Iterator[Any]:
    """Schema, Channel, Message, Metadata, Attachment records of the data section, in file
    order, chunks opened; stops at the summary or at the first damaged record. A chunk that
    fails to decompress or its CRC check yields the exception object instead (callers skip
    anything that is not a record they want)."""
    state = ScanState()
    for opcode, _offset, body in scan(f, state):
        if opcode == Opcode.DATA_END:
            return
        if opcode == Opcode.CHUNK:
            try:
                records = breakup_chunk(parse_record(opcode, body), validate_crc=True)
            except Exception as exc:  # noqa: BLE001 - corrupt chunk: report, keep going
                yield exc
                continue
            yield from records
        elif opcode in (
            Opcode.SCHEMA,
            Opcode.CHANNEL,
            Opcode.MESSAGE,
            Opcode.METADATA,
            Opcode.ATTACHMENT,
            Opcode.HEADER,
        ):
            yield parse_record(opcode, body)


def read_metadata(path: str | os.PathLike[str]) -> dict[str, dict[str, str]]:
    """``{name: {key: value}}`` of the file's Metadata records (values are strings; see
    :meth:`BagWriter.add_metadata`). A later record with the same name replaces an earlier one.
    Works on unfinished files too (records before the damage)."""
    out: dict[str, dict[str, str]] = {}
    with open(path, "rb") as f:
        if is_finalized(f):
            try:
                for m in make_reader(f).iter_metadata():
                    out[m.name] = dict(m.metadata)
                return out
            except Exception:  # noqa: BLE001 - fall back to a plain scan
                out.clear()
        for rec in iter_scanned(f):
            if isinstance(rec, Metadata):
                out[rec.name] = dict(rec.metadata)
    return out


def iter_raw(
    path: str | os.PathLike[str], *, topics: Iterable[str] | str | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield ``(topic, type_name, log_time_ns, cdr_bytes)``.

    A finalized file is read through its index (mcap's seeking reader, log-time order); an
    unfinished one (no footer) by scanning its records in file order up to the damage.
    ``topics``: only these (``'x'`` and ``'/x'`` both match ``/x``).
    """
    wanted = None
    if topics is not None:
        wanted = {normalize_topic(topics)} if isinstance(topics, str) else {normalize_topic(t) for t in topics}
    with open(path, "rb") as f:
        if is_finalized(f):
            reader = make_reader(f)
            try:
                summary = reader.get_summary()
            except Exception:  # noqa: BLE001
                summary = None
            if summary is not None:
                for schema, channel, message in reader.iter_messages(
                    topics=list(wanted) if wanted is not None else None
                ):
                    yield (channel.topic, schema.name if schema else "", message.log_time, message.data)
                return
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for rec in iter_scanned(f):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is None or (wanted is not None and ch.topic not in wanted):
                    continue
                sc = schemas.get(ch.schema_id)
                yield (ch.topic, sc.name if sc else "", rec.log_time, rec.data)


def channel_topics(path: str | os.PathLike[str]) -> list[str] | None:
    """Topics of a finalized file from its summary (no message is read); None when unfinished."""
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - no footer/summary: the caller scans
        return None
    if summary is None:
        return None
    return sorted({ch.topic for ch in summary.channels.values()})
