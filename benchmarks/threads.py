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
import multiprocessing as mp
import tempfile
import time
from pathlib import Path

from _common import ROOT, correct_fps, cpu_model, make_pan_clip  # benchmarks/_common.py (this folder is on sys.path)


def _spin() -> None:
    while True:
        pass


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="+", default=["flow", "wobble"])
    ap.add_argument("--threads", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--loads", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        pan = make_pan_clip(Path(tmp) / "pan.mp4", 60, "640x480", rate="30")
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
                        max(
                            correct_fps(
                                clips.get(method, pan), Path(tmp) / "o.mp4", ["-m", method, "--threads", str(t)]
                            )
                            for _ in range(a.repeat)
                        )
                        for t in a.threads
                    ]
                finally:
                    for s in spinners:
                        s.terminate()
                print(f"| {method} | {load} | " + " | ".join(f"{f:.2f}" for f in fps) + " |", flush=True)


if __name__ == "__main__":
    main()
