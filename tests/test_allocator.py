"""The CLI's allocator setting: freed frame-sized buffers stay in the process for reuse.

(The speed it buys, ~10 % per SUNet pass on CPU, is measured by benchmarks/inference.py.)
"""
from __future__ import annotations

import subprocess
import sys

import pytest

SCRIPT = """
import os, sys
import numpy as np
if sys.argv[1] == "retain":
    from rsfix.allocator import retain_freed_memory
    assert retain_freed_memory()
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
a = np.ones(64 << 20, np.uint8)  # 64 MiB, every page touched
before = rss()
del a
print((before - rss()) >> 20)  # MiB given back to the system by free()
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc malloc setting (Linux only; elsewhere a no-op returning False)")
def test_freed_buffers_stay_in_the_process_only_when_asked() -> None:
    def returned_mib(mode: str) -> int:
        out = subprocess.run([sys.executable, "-c", SCRIPT, mode], capture_output=True, text=True, check=True)
        return int(out.stdout.strip())

    assert returned_mib("default") >= 60  # glibc unmaps a large freed buffer: re-faulted on next use
    assert returned_mib("retain") <= 4  # kept for the next frame's buffers
