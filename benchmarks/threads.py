"""How many compute threads rsfix should use, on an idle machine and one shared with busy jobs.

Runs the real ``rsfix correct ... --json`` in a child process for each (method, --threads,
load) and prints frames/s (pipeline, start-up excluded). Load: 0, 1 or 2 busy-loop processes
(one core each) started beside it, as other tenants or jobs would be. ``--threads 0`` is the
default (rsfix picks: the cores not busy at start, see docs/performance.md).

    PYTHONPATH=. .venv/bin/python benchmarks/threads.py                       # flow and wobble
    PYTHONPATH=. .venv/bin/python benchmarks/threads.py --methods wobble --loads 0 2 --threads 0 1 2

Clips: flow on a 640x480 mandelbrot pan (60 frames), wobble on the bundled wobbling sample
(samples/rs_sample.mp4, 480x320, 24 frames: every pair runs the shake fit).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import cpu_model  # benchmarks/_machine.py (this script's folder is on sys.path)

ROOT = Path(__file__).resolve().parents[1]


def _spin() -> None:
    while True:
        pass


def _run(clip: Path, method: str, threads: int, out: Path) -> float:
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "rsfix",
            "correct",
            str(clip),
            "-o",
            str(out),
            "--method",
            method,
            "--threads",
            str(threads),
            "--json",
            "--force",
            "-q",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    if p.returncode != 0:
        raise SystemExit(p.stderr)
    return float(json.loads(p.stdout)["fps"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="+", default=["flow", "wobble"])
    ap.add_argument("--threads", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--loads", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        import imageio_ffmpeg

        pan = Path(tmp) / "pan.mp4"
        subprocess.run(
            [
                imageio_ffmpeg.get_ffmpeg_exe(),
                "-v",
                "error",
                "-y",
                "-f",
                "lavfi",
                "-i",
                "mandelbrot=size=640x480:rate=30",
                "-vf",
                "scroll=horizontal=0.004",
                "-frames:v",
                "60",
                "-c:v",
                "libx264",
                "-crf",
                "18",
                str(pan),
            ],
            check=True,
        )
        clips = {"flow": pan, "wobble": ROOT / "samples" / "rs_sample.mp4"}
        print(f"{cpu_model()}; frames/s (pipeline, best of {a.repeat})")
        print("| method | busy processes | " + " | ".join(f"--threads {t}" for t in a.threads) + " |")
        print("|---|---|" + "---|" * len(a.threads))
        for method in a.methods:
            for load in a.loads:
                spinners = [mp.Process(target=_spin, daemon=True) for _ in range(load)]
                for s in spinners:
                    s.start()
                time.sleep(2.0 if load else 0.0)  # let the load average see them
                try:
                    fps = [
                        max(_run(clips.get(method, pan), method, t, Path(tmp) / "o.mp4") for _ in range(a.repeat))
                        for t in a.threads
                    ]
                finally:
                    for s in spinners:
                        s.terminate()
                print(f"| {method} | {load} | " + " | ".join(f"{f:.2f}" for f in fps) + " |", flush=True)


if __name__ == "__main__":
    main()
