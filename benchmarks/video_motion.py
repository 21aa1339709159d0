"""Video motion models on whole realistic clips: PSNR and frames/s of ``flow``, ``wobble``, ``accel``, ``video``.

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

Prints one line per clip and a table per kind and method: mean PSNR and its difference to
``flow``, the residual (px RMS of the per-row displacement error against the simulator's exact
undistortion flow, :func:`rsfix.evaluation.metrics.row_residual`), the temporal change of that
per-row curve from frame to frame (:func:`rsfix.evaluation.metrics.temporal_change`; issue #19
asks for at most 1.1x ``flow``'s), and frames/s with its ratio to ``flow``. The residual comes
from a second, untimed run that returns the undistortion flows.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import add_clip_arguments, clip_plan, cpu_model, mean_psnr, to_u8  # noqa: E402

from rsfix.data.trajectories import render_clip  # noqa: E402
from rsfix.evaluation.metrics import residual_rms, row_residual, temporal_change  # noqa: E402
from rsfix.methods.registry import build_corrector  # noqa: E402
from rsfix.pipeline.stream import correct_frames  # noqa: E402


def score_clip(clip: dict, method: str, gamma: float) -> dict[str, float]:
    """One method on one clip (``render_clip(..., flows=True)``): mean PSNR over the frames,
    frames/s of the correction, and from a second run with the undistortion flows (not timed)
    the residual (px RMS of the per-row displacement error, mean over frames 1..N-1) and the
    temporal change of the per-row residual curve (px, frame to frame)."""
    frames, truth, masks = [to_u8(x) for x in clip["rs"]], [to_u8(x) for x in clip["gs_f"]], list(clip["mask"])
    t = time.perf_counter()
    out = [c.image for c in correct_frames(frames, build_corrector(method, readout=gamma))]
    seconds = time.perf_counter() - t
    # Frame k's flow_cur maps RS frame k to the GS frame at its first scanline: the truth's flow[k, 1].
    with_flows = list(correct_frames(frames, build_corrector(method, readout=gamma), want_flow=True))
    curves = [row_residual(c.flow_cur, clip["flow"][k, 1], clip["flow_valid"][k, 1]) for k, c in enumerate(with_flows)]
    curves = curves[1:]  # frame 0 is made from the pair (0, 1) with its target in the earlier frame
    return {
        "psnr": mean_psnr(out, truth, masks),
        "fps": len(frames) / seconds,
        "residual": float(np.nanmean([residual_rms(c) for c in curves])),
        "change": temporal_change(curves),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_clip_arguments(ap, frames=20, seed=3000)
    ap.add_argument("--methods", nargs="+", default=["flow", "wobble", "accel", "video"])
    args = ap.parse_args()
    print(f"{cpu_model()}; {args.frames} frames of {args.width}x{args.height} per clip")
    table: dict[str, dict[str, list[dict[str, float]]]] = {}
    for kind, seed, gamma in clip_plan(args):
        clip = render_clip(seed, kind, args.frames, width=args.width, height=args.height, gamma=gamma, flows=True)
        row = {m: score_clip(clip, m, gamma) for m in args.methods}
        for m, r in row.items():
            table.setdefault(kind, {}).setdefault(m, []).append(r)
        print(
            f"{kind:9s} seed {seed} readout {gamma:.2f}  "
            + "  ".join(
                f"{m} {r['psnr']:.2f} dB {r['residual']:.2f} px (change {r['change']:.3f}) {r['fps']:.2f} fps"
                for m, r in row.items()
            ),
            flush=True,
        )
    print("\n| kind | method | PSNR dB | - flow | residual px | temporal change px | vs flow | frames/s | vs flow |")
    print("|---|---|---|---|---|---|---|---|---|")
    for kind, rows in table.items():
        mean = {
            m: {q: float(np.mean([r[q] for r in v])) for q in ("psnr", "fps", "residual", "change")}
            for m, v in rows.items()
        }
        base = mean.get("flow")
        for m, v in mean.items():
            rel = (
                [
                    f"{v['psnr'] - base['psnr']:+.2f}",
                    f"{v['change'] / base['change']:.2f}x",
                    f"{v['fps'] / base['fps']:.2f}x",
                ]
                if base
                else ["", "", ""]
            )
            cells = [kind, m, f"{v['psnr']:.2f}", rel[0], f"{v['residual']:.2f}", f"{v['change']:.3f}", rel[1]]
            print("| " + " | ".join([*cells, f"{v['fps']:.2f}", rel[2]]) + " |")


if __name__ == "__main__":
    main()
