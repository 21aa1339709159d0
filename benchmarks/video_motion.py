"""Video motion models on whole realistic clips: PSNR and frames/s of ``flow``, ``wobble`` and ``accel``.

Clips come from :func:`rsfix.data.trajectories.render_clip` (realistic scenes with parallax,
capture degradations, training textures; kinds ``walk``, ``pan_turn``, ``car``, ``drone``), at
a readout drawn from 0.45-0.95 per clip and told to every method, so that only the motion
model counts. Every method corrects the whole clip through the streaming pipeline
(:func:`rsfix.pipeline.stream.correct_frames`, one frame at a time), and each output frame is
scored against the simulator's global-shutter frame at its first scanline (PSNR over the
recoverable-pixel mask). Frames/s is the correction alone (rendering excluded), measured in
the same process one method after another, so the ratios compare like with like.

Run (nothing else running; the CPU is printed with the table):
    PYTHONPATH=. python benchmarks/video_motion.py                        # 2 clips per kind, 20 frames, 640x480
    PYTHONPATH=. python benchmarks/video_motion.py --clips 1 --kinds pan_turn --methods flow accel

Prints one line per clip and a table per kind: mean PSNR per method, accel - flow, and frames/s
with its ratio to ``flow``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import cpu_model  # noqa: E402

from rsfix.data.trajectories import render_clip  # noqa: E402
from rsfix.evaluation.metrics import psnr  # noqa: E402
from rsfix.methods.registry import build_corrector  # noqa: E402
from rsfix.pipeline.stream import correct_frames  # noqa: E402


def _u8(x: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(x) * 255.0), 0, 255).astype(np.uint8)


def score_clip(frames: list[np.ndarray], truth: list[np.ndarray], masks: list[np.ndarray], method: str, gamma: float):
    """(mean PSNR over the clip's frames, frames/s of the correction) of one method."""
    corrector = build_corrector(method, readout=gamma)
    t = time.perf_counter()
    out = [c.image for c in correct_frames(frames, corrector)]
    seconds = time.perf_counter() - t
    scores = [psnr(o.astype(np.float32) / 255.0, g.astype(np.float32) / 255.0, m) for o, g, m in zip(out, truth, masks)]
    return float(np.mean(scores)), len(frames) / seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clips", type=int, default=2, help="clips per kind")
    ap.add_argument("--kinds", nargs="+", default=["walk", "pan_turn", "car", "drone"])
    ap.add_argument("--methods", nargs="+", default=["flow", "wobble", "accel"])
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--seed", type=int, default=3000, help="first clip seed (kind k, clip i: seed + 10 i + k)")
    args = ap.parse_args()
    print(f"{cpu_model()}; {args.frames} frames of {args.width}x{args.height} per clip")
    table: dict[str, dict[str, list[tuple[float, float]]]] = {}
    for k, kind in enumerate(args.kinds):
        for i in range(args.clips):
            seed = args.seed + 10 * i + k
            gamma = float(np.round(np.random.default_rng(seed).uniform(0.45, 0.95), 3))
            clip = render_clip(seed, kind, args.frames, width=args.width, height=args.height, gamma=gamma)
            frames, truth = [_u8(x) for x in clip["rs"]], [_u8(x) for x in clip["gs_f"]]
            row = {m: score_clip(frames, truth, list(clip["mask"]), m, gamma) for m in args.methods}
            for m, r in row.items():
                table.setdefault(kind, {}).setdefault(m, []).append(r)
            print(
                f"{kind:9s} seed {seed} readout {gamma:.2f}  "
                + "  ".join(f"{m} {p:.2f} dB {f:.2f} fps" for m, (p, f) in row.items()),
                flush=True,
            )
    print("\nkind       " + "".join(f"{m:>16s}" for m in args.methods) + "   accel-flow   fps ratio to flow")
    for kind, rows in table.items():
        mean = {m: np.mean([p for p, _ in r]) for m, r in rows.items()}
        fps = {m: np.mean([f for _, f in r]) for m, r in rows.items()}
        gain = f"{mean['accel'] - mean['flow']:+10.2f}" if "accel" in mean and "flow" in mean else " " * 10
        ratio = "  ".join(f"{m} {fps[m] / fps['flow']:.2f}x" for m in fps if "flow" in fps and m != "flow")
        print(f"{kind:10s} " + "".join(f"{mean[m]:10.2f} dB {fps[m]:3.1f}" for m in rows) + f"   {gain}   {ratio}")


if __name__ == "__main__":
    main()
