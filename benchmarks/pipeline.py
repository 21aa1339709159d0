"""End-to-end `rsfix correct` benchmark: frames/s, where the time goes, and flat memory.

Makes 640x480 test clips with the bundled ffmpeg, runs the real CLI in a child process per
measurement (``os.wait4`` gives that child's own peak RSS) and reads its ``--json`` summary:

- throughput (frames/s over the whole command, start-up included and excluded),
- busy seconds of decode / compute / encode (stages overlap in threads),
- peak RSS for a short and a long clip (streaming: the two should be within ~10 %).

    python benchmarks/pipeline.py                     # flow method, 100 vs 1000 frames
    python benchmarks/pipeline.py --method sunet --weights W.safetensors --frames 30 300
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import make_pan_clip  # benchmarks/_common.py (this folder is on sys.path)


def run_cli(args: list[str]) -> tuple[dict, float, float]:
    """Run ``rsfix`` with ``args``; return (its JSON summary, wall seconds, peak RSS MiB)."""
    t = time.perf_counter()
    p = subprocess.Popen(
        [sys.executable, "-m", "rsfix", *args, "--json", "--force", "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    out, err = p.stdout.read(), p.stderr.read()  # type: ignore[union-attr]
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"rsfix failed: {err.decode().strip()}")
    return json.loads(out), wall, usage.ru_maxrss / 1024  # ru_maxrss is KiB on Linux


def main() -> None:
    ap = argparse.ArgumentParser(description="End-to-end rsfix correct benchmark")
    ap.add_argument("--method", default="flow", choices=["flow", "wobble", "sunet"])
    ap.add_argument("--weights", default=None)
    ap.add_argument("--frames", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--preset", default="medium", help="x264 preset of the output")
    ap.add_argument("--repeat", type=int, default=1, help="runs per clip (median reported)")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.frames:
            clip = Path(tmp) / f"clip{n}.mp4"
            make_pan_clip(clip, n, args.size)
            extra = ["--method", args.method, "--preset", args.preset] + (
                ["--weights", args.weights] if args.weights else []
            )
            runs = [
                run_cli(["correct", str(clip), "-o", str(Path(tmp) / "out.mp4"), *extra]) for _ in range(args.repeat)
            ]
            runs.sort(key=lambda r: r[1])
            summary, wall, rss = runs[len(runs) // 2]
            busy = summary["busy_seconds"]
            rows.append(
                {
                    "frames": n,
                    "size": args.size,
                    "method": args.method,
                    "fps_pipeline": summary["fps"],
                    "fps_command": n / wall,
                    "wall_s": wall,
                    "pipeline_s": summary["seconds"],
                    "peak_rss_mib": rss,
                    **{f"{k}_s": v for k, v in busy.items()},
                }
            )
    print(
        (
            f"{'frames':>6} {'fps (pipeline)':>14} {'fps (command)':>13} {'decode s':>9} {'compute s':>9} "
            f"{'encode s':>9} {'peak RSS MiB':>12}"
        )
    )
    for r in rows:
        print(
            (
                f"{r['frames']:>6} {r['fps_pipeline']:>14.2f} {r['fps_command']:>13.2f} {r['decode_s']:>9.2f} "
                f"{r['compute_s']:>9.2f} {r['encode_s']:>9.2f} {r['peak_rss_mib']:>12.0f}"
            )
        )
    if len(rows) >= 2:
        print(
            (
                f"peak RSS ratio {rows[-1]['frames']} vs {rows[0]['frames']} frames: "
                f"{rows[-1]['peak_rss_mib'] / rows[0]['peak_rss_mib']:.3f}"
            )
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
