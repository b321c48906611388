#!/usr/bin/env python3
"""Recover the messages of an MCAP file whose writer died (SIGKILL, power loss, full disk).

    recover_mcap.py BROKEN.mcap [-o OUT.mcap]

Reads BROKEN.mcap front to back without its (missing) index and writes every message of every
complete chunk, with schemas, channels (QoS metadata) and metadata records, into a new finalized
file: OUT.mcap, by default BROKEN.recovered.mcap next to the input. An intact file is copied.

Exit status: 0 when at least one message was recovered; 2 when the input is MCAP but no message
could be recovered (the output is still written: schemas, channels, metadata); 1 when the input
is not an MCAP file or cannot be read (nothing is written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

try:
    import pi2_recording as bag
except ImportError:  # run from a checkout without PYTHONPATH
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "pi2_recording"))
    import pi2_recording as bag


def default_output(src: Path) -> Path:
    return src.with_name(src.stem + ".recovered.mcap")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="exit status: 0 recovered, 2 MCAP but no messages, 1 not MCAP / unreadable",
    )
    ap.add_argument("input", type=Path, metavar="BROKEN.mcap")
    ap.add_argument(
        "-o", "--output", type=Path, metavar="OUT.mcap", help="default: BROKEN.recovered.mcap next to the input"
    )
    ap.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    args = ap.parse_args(argv)

    src: Path = args.input
    dst: Path = args.output or default_output(src)
    if not src.is_file():
        print(f"recover_mcap: {src}: no such file", file=sys.stderr)
        return 1
    try:
        report = bag.recover(src, dst, compression=args.compression)
    except bag.NotMcapError:
        print(f"recover_mcap: {src} is not an MCAP file (no MCAP magic); nothing written", file=sys.stderr)
        return 1
    except (OSError, ValueError) as exc:
        print(f"recover_mcap: {src}: {exc}", file=sys.stderr)
        return 1

    state = "truncated (no footer)" if report.truncated else "complete"
    print(f"input:  {src} ({report.source_bytes} bytes, {state})")
    if report.error:
        print(f"        stopped: {report.error}")
    lost = report.source_bytes - report.recovered_bytes
    if lost > 0:
        print(f"        the last {lost} bytes (an unfinished record) are dropped")
    print(f"output: {dst} ({dst.stat().st_size} bytes)")
    print(
        f"recovered {report.messages} messages from {report.chunks} chunks"
        f" ({report.corrupt_chunks} corrupt chunks skipped), {report.metadata} metadata records,"
        f" {report.attachments} attachments"
    )
    if report.skipped_messages:
        print(f"skipped {report.skipped_messages} messages on channels that were never defined")
    width = max((len(t) for t in report.topics), default=0)
    for topic in sorted(report.topics):
        print(f"  {topic:<{width}}  {report.topics[topic]:>8}  {report.types.get(topic, '')}")
    if report.messages == 0:
        print("recover_mcap: no messages could be recovered", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
