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
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _machine import cpu_model  # benchmarks/_machine.py (this script's folder is on sys.path)

ROOT = Path(__file__).resolve().parents[1]
ROWS = [
    ("flow --quality legacy", ["--method", "flow", "--quality", "legacy"]),
    ("flow --quality fast", ["--method", "flow", "--quality", "fast"]),
    ("flow --quality balanced", ["--method", "flow", "--quality", "balanced"]),
    ("flow --quality best", ["--method", "flow", "--quality", "best"]),
    ("wobble (balanced)", ["--method", "wobble"]),
    ("auto (the default)", []),
]


def _fps(code: Path, clip: Path, args: list[str], out: Path) -> float:
    p = subprocess.run(
        [sys.executable, "-m", "rsfix", "correct", str(clip), "-o", str(out), *args, "--json", "--force", "-q"],
        capture_output=True,
        text=True,
        cwd=code,
        env={**os.environ, "PYTHONPATH": str(code)},
    )
    if p.returncode != 0:
        raise SystemExit(p.stderr)
    return float(json.loads(p.stdout)["fps"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["640x480", "1920x1080"])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--old", type=Path, default=None, help="a checkout of the code to compare with")
    a = ap.parse_args()
    import imageio_ffmpeg

    print(f"{cpu_model()}, load {os.getloadavg()[0]:.1f}; median frames/s of {a.rounds} rounds")
    rows = ([("old: flow", ["--method", "flow"])] if a.old else []) + ROWS
    with tempfile.TemporaryDirectory() as tmp:
        for size in a.sizes:
            clip = Path(tmp) / f"pan-{size}.mp4"
            subprocess.run(
                [
                    imageio_ffmpeg.get_ffmpeg_exe(),
                    "-v",
                    "error",
                    "-y",
                    "-f",
                    "lavfi",
                    "-i",
                    f"mandelbrot=size={size}:rate=30",
                    "-vf",
                    "scroll=horizontal=0.004",
                    "-frames:v",
                    str(a.frames),
                    "-c:v",
                    "libx264",
                    "-crf",
                    "18",
                    str(clip),
                ],
                check=True,
            )
            fps: dict[str, list[float]] = {name: [] for name, _ in rows}
            for _ in range(a.rounds):
                for name, args in rows:
                    code = a.old if name.startswith("old:") else ROOT
                    fps[name].append(_fps(code, clip, args, Path(tmp) / "o.mp4"))  # type: ignore[arg-type]
            base = statistics.median(fps[rows[0][0]])
            print(f"\n{size}, {a.frames} frames; ratios to '{rows[0][0]}'")
            print("| command | frames/s | ratio |")
            print("|---|---|---|")
            for name, _ in rows:
                m = statistics.median(fps[name])
                print(f"| {name} | {m:.2f} | {m / base:.2f}x |", flush=True)


if __name__ == "__main__":
    main()
