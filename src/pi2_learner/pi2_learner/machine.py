"""The machine a bench ran on, for the header of every committed result: CPU model, cores, numpy and its BLAS.

Seeded runs are bit-for-bit reproducible on one machine; another CPU can pick another BLAS kernel
(OpenBLAS chooses at run time: Haswell/AVX2 against SkylakeX/AVX-512), which changes the last bits of
products and so, after many updates, the numbers.  A figure is only comparable with this line beside it.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

import numpy as np

__all__ = ["cpu_model", "blas", "machine_line", "report_header"]


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def blas() -> str:
    """numpy's BLAS: name and version (and the kernel OpenBLAS chose, where threadpoolctl says it)."""
    try:
        from threadpoolctl import threadpool_info  # optional: names the kernel OpenBLAS chose

        for lib in threadpool_info():
            if lib.get("internal_api") == "openblas":
                return f"OpenBLAS {lib.get('version')} ({lib.get('architecture')} kernel)"
    except ImportError:
        pass
    blas = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
    simd = np.show_config(mode="dicts").get("SIMD Extensions", {}).get("found", [])
    return f"{blas.get('name', '?')} {blas.get('version', '')}".strip() + (f", SIMD {'/'.join(simd)}" if simd else "")


def machine_line() -> str:
    """One line: 'CPU: <model>, <n> cores; Python x.y; numpy x.y with <BLAS>'."""
    core = os.environ.get("OPENBLAS_CORETYPE")
    return (
        f"CPU: {cpu_model()}, {os.cpu_count()} cores; Python {platform.python_version()}; "
        f"numpy {np.__version__} with {blas()}" + (f"; OPENBLAS_CORETYPE={core}" if core else "")
    )


def report_header(title: str, machine: str, load: list[float]) -> list[str]:
    """The first lines of a bench's Markdown report: its title, the machine line and the load
    average (1, 5, 15 min) before and after the run (``load``: the six numbers)."""
    return [
        f"# {title}",
        "",
        machine,
        "",
        f"Load average (1, 5, 15 min) before: {load[:3]}, after: {load[3:]} (other work on the machine slows "
        "every figure down).",
        "",
    ]
