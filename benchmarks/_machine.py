"""What machine a benchmark ran on, for the line printed above its table."""

from __future__ import annotations

import os
from pathlib import Path


def cpu_model() -> str:
    """The CPU model name and whether it has AMX (bf16 matrix units), e.g. 'Intel(R) Xeon(R) Processor (AMX)'."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return "unknown CPU"
    name = next((ln.split(":", 1)[1].strip() for ln in info.splitlines() if ln.startswith("model name")), "unknown CPU")
    return f"{name} ({'AMX' if 'amx_bf16' in info else 'no AMX'}), {os.cpu_count()} cores"
