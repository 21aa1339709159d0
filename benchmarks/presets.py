"""Speed of the flow methods' quality presets end to end, against rsfix 0.1's flow method.

For each size (60-frame H.264 clips of a mandelbrot pan, 640x480 and 1920x1080) runs the real
``rsfix correct ... --json`` in a child process and reads its pipeline frames/s (start-up
excluded). Rows: ``--method flow --quality Q`` for every preset, ``--method wobble`` and the
default ``--method auto``, and, with ``--old PATH`` (a checkout of the code to compare with,
e.g. ``git worktree add /tmp/old f46e446``), that code's ``--method flow``; ratios are to it
(else to ``--quality legacy``, the same output). Runs are interleaved round by round.

    PYTHONPATH=. .venv/bin/python benchmarks/presets.py --old /tmp/old [--sizes 640x480 1920x1080] [--rounds 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from pathlib import Path

from _common import ROOT, correct_fps, cpu_model, make_pan_clip  # benchmarks/_common.py (this folder is on sys.path)

ROWS = [
    ("flow --quality legacy", ["--method", "flow", "--quality", "legacy"]),
    ("flow --quality fast", ["--method", "flow", "--quality", "fast"]),
    ("flow --quality balanced", ["--method", "flow", "--quality", "balanced"]),
    ("flow --quality best", ["--method", "flow", "--quality", "best"]),
    ("wobble (balanced)", ["--method", "wobble"]),
    ("auto (the default)", []),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["640x480", "1920x1080"])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--old", type=Path, default=None, help="a checkout of the code to compare with")
    a = ap.parse_args()
    print(f"{cpu_model()}, load {os.getloadavg()[0]:.1f}; median frames/s of {a.rounds} rounds")
    rows = ([("old: flow", ["--method", "flow"])] if a.old else []) + ROWS
    with tempfile.TemporaryDirectory() as tmp:
        for size in a.sizes:
            clip = make_pan_clip(Path(tmp) / f"pan-{size}.mp4", a.frames, size, rate="30")
            fps: dict[str, list[float]] = {name: [] for name, _ in rows}
            for _ in range(a.rounds):
                for name, args in rows:
                    code = a.old if name.startswith("old:") else ROOT
                    fps[name].append(correct_fps(clip, Path(tmp) / "o.mp4", args, code))  # type: ignore[arg-type]
            base = statistics.median(fps[rows[0][0]])
            print(f"\n{size}, {a.frames} frames; ratios to '{rows[0][0]}'")
            print("| command | frames/s | ratio |")
            print("|---|---|---|")
            for name, _ in rows:
                m = statistics.median(fps[name])
                print(f"| {name} | {m:.2f} | {m / base:.2f}x |", flush=True)


if __name__ == "__main__":
    main()
