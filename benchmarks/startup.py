"""How fast ``rsfix`` answers: --version, --help, and errors in the paths (which are all checked
before the method is built, so they should answer as fast as --help).

    PYTHONPATH=. .venv/bin/python benchmarks/startup.py [--repeat 5]

Prints the median wall time of each command (a child process each, start-up included).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _time(args: list[str], repeat: int) -> tuple[float, int]:
    times, code = [], 0
    for _ in range(repeat):
        t = time.perf_counter()
        p = subprocess.run(
            [sys.executable, "-m", "rsfix", *args],
            capture_output=True,
            cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        times.append(time.perf_counter() - t)
        code = p.returncode
    return statistics.median(times), code


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    sample = str(ROOT / "samples" / "rs_sample.mp4")
    with tempfile.TemporaryDirectory() as tmp:
        existing = Path(tmp) / "exists.mp4"
        existing.write_bytes(b"x")
        cases = {
            "--version": ["--version"],
            "correct --help": ["correct", "--help"],
            "missing input": ["correct", str(Path(tmp) / "nope.mp4"), "-o", str(Path(tmp) / "o.mp4")],
            "existing output, no --force": ["correct", sample, "-o", str(existing)],
            "output folder missing": ["correct", sample, "-o", str(Path(tmp) / "no" / "such" / "o.mp4")],
            "output = input": ["correct", sample, "-o", sample, "--force"],
            "bad --device (checked at build)": ["correct", sample, "-o", str(Path(tmp) / "o.mp4"), "--device", "tpu"],
        }
        print("| command | median s | exit |")
        print("|---|---|---|")
        for name, args in cases.items():
            t, code = _time(args, a.repeat)
            print(f"| {name} | {t:.2f} | {code} |", flush=True)


if __name__ == "__main__":
    main()
