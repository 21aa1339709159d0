"""What ``--readout auto`` costs: wall time of ``rsfix correct`` with it, against the same command told the readout.

For a file, ``auto`` runs a separate pass over the whole clip before correcting
(``rsfix.pipeline.readout_pass``: grey decode at 320 columns, DIS both ways per pair, the
trajectory fit on the windows that shake). Both commands run in the same process tree on the
same clip, one after the other, ``--repeat`` times (the best of each is kept); wall time from
launch, start-up included. The clip is the pipeline benchmark's (ffmpeg's mandelbrot zoom plus
a pan, H.264; ``benchmarks/_common.py``).

Run (quiet machine; nothing else running):
    PYTHONPATH=. python benchmarks/readout_cost.py --frames 300 --sizes 640x480 1920x1080 --methods flow wobble
Prints one line per size and method: seconds told, seconds auto, ratio.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import ROOT, cpu_model, make_pan_clip


def wall(clip: Path, out: Path, args: list[str]) -> float:
    """Seconds from launch to exit of ``rsfix correct CLIP -o OUT ARGS``."""
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "rsfix", "correct", str(clip), "-o", str(out), *args, "--force", "-q"],
        check=True,
        cwd=ROOT,
    )
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--sizes", nargs="+", default=["640x480", "1920x1080"])
    ap.add_argument("--methods", nargs="+", default=["flow", "wobble"])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    print(f"CPU: {cpu_model()}")
    with tempfile.TemporaryDirectory() as tmp:
        for size in args.sizes:
            clip = make_pan_clip(Path(tmp) / f"clip_{size}.mp4", args.frames, size)
            for method in args.methods:
                out = Path(tmp) / "out.mp4"
                told = min(wall(clip, out, ["-m", method, "--readout", "1.0"]) for _ in range(args.repeat))
                auto = min(wall(clip, out, ["-m", method, "--readout", "auto"]) for _ in range(args.repeat))
                print(
                    f"{size:>9s} {args.frames} frames {method:6s}: told {told:7.1f} s, auto {auto:7.1f} s, "
                    f"ratio {auto / told:.2f}x",
                    flush=True,
                )


if __name__ == "__main__":
    main()
