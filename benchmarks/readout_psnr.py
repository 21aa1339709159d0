"""What ``--readout auto`` is worth in the output: PSNR of whole realistic clips corrected with the
estimated readout against the same method told the truth (rsfix issue #18, "within 0.5 dB").

Clips come from :func:`rsfix.data.trajectories.render_clip` (realistic scenes with parallax,
capture degradations, validation textures; kinds ``walk``, ``pan_turn``, ``car``, ``drone``) at
a readout drawn from 0.45-0.95 per clip. The readout is estimated from the clip's frames with
:func:`rsfix.methods.flow.readout.estimate_readout` (what a pipe or an image folder gets; a
file of at most 144 frames gets the same frames at the same work size) and resolved as the
correction resolves it (:func:`rsfix.methods.readout.correction_readout`). Every output frame is
scored against the simulator's global-shutter frame at its first scanline (PSNR over the
recoverable-pixel mask), through the streaming pipeline. Columns:

- ``as is``: the RS frame itself;
- ``default``: ``rsfix correct`` as a user runs it (``--method auto``, readout auto);
- ``default told``: the same told the true readout (the issue's "auto within 0.5 dB of the same
  method told the truth", for the method users get);
- ``flow 1.0``: ``--method flow --readout 1.0`` (what "cannot tell" fell back to before session 15);
- ``flow auto``: ``--method flow`` with the estimate;
- ``flow told``: ``--method flow`` told the true readout.

Run (one core per process is enough; the clips are rendered first):
    PYTHONPATH=. python benchmarks/readout_psnr.py                    # 2 clips per kind, 32 frames, 640x480
    PYTHONPATH=. python benchmarks/readout_psnr.py --clips 1 --kinds pan_turn --seed 9000
    PYTHONPATH=. python benchmarks/readout_psnr.py --clips 2 --seed 8100 --fixed 0.5 0.6 0.7 0.8 0.9 1.0

``--fixed R...`` measures instead what a readout guessed without looking costs: per clip,
``--method flow`` with each fixed readout against the same told the truth (no estimate, no
default), the loss curve behind the fallback of a video that cannot tell
(:data:`rsfix.methods.readout.VIDEO_FALLBACK`; docs/flow-method.md, "A video's fallback").

Prints one line per clip (truth, estimate, the readout used, PSNR per column) and a table per
kind plus the mean over all clips.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import add_clip_arguments, clip_plan, cpu_model, mean_psnr, to_u8  # noqa: E402

from rsfix.data.trajectories import render_clip  # noqa: E402
from rsfix.methods.flow.readout import estimate_readout  # noqa: E402
from rsfix.methods.readout import correction_readout  # noqa: E402
from rsfix.methods.registry import build_corrector  # noqa: E402
from rsfix.pipeline.stream import correct_frames  # noqa: E402

COLUMNS = ("as is", "default", "default told", "flow 1.0", "flow auto", "flow told")


def corrected(frames: list[np.ndarray], method: str, readout: float) -> list[np.ndarray]:
    return [c.image for c in correct_frames(frames, build_corrector(method, readout=readout))]


def fixed_losses(args: argparse.Namespace) -> None:
    """Per kind, the mean PSNR loss (dB) of ``flow`` at each fixed readout against ``flow`` told
    the truth (each clip printed as it is done)."""
    losses: dict[str, list[list[float]]] = {}
    for kind, seed, gamma in clip_plan(args):
        clip = render_clip(seed, kind, args.frames, width=args.width, height=args.height, gamma=gamma, textures="val")
        frames, truth, masks = [to_u8(x) for x in clip["rs"]], [to_u8(x) for x in clip["gs_f"]], list(clip["mask"])
        told = mean_psnr(corrected(frames, "flow", gamma), truth, masks)
        row = [mean_psnr(corrected(frames, "flow", r), truth, masks) - told for r in args.fixed]
        losses.setdefault(kind, []).append(row)
        print(
            f"{kind:9s} seed {seed} readout {gamma:.3f} told {told:.2f}  "
            + "  ".join(f"{r:g}: {d:+.2f}" for r, d in zip(args.fixed, row)),
            flush=True,
        )
    print("\n| kind | clips | " + " | ".join(f"flow {r:g} - told" for r in args.fixed) + " |")
    print("|---|---|" + "---|" * len(args.fixed))
    everything = [r for v in losses.values() for r in v]
    for kind, v in [*losses.items(), ("all", everything)]:
        print(f"| {kind} | {len(v)} | " + " | ".join(f"{d:+.2f}" for d in np.mean(v, axis=0)) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_clip_arguments(ap, frames=32, seed=8000)
    ap.add_argument("--fixed", type=float, nargs="+", help="readouts to score against told, instead of the estimate")
    args = ap.parse_args()
    print(f"{cpu_model()}; {args.frames} frames of {args.width}x{args.height} per clip")
    if args.fixed:
        fixed_losses(args)
        return
    rows: dict[str, list[dict[str, float]]] = {}
    for kind, seed, gamma in clip_plan(args):
        clip = render_clip(seed, kind, args.frames, width=args.width, height=args.height, gamma=gamma, textures="val")
        frames, truth, masks = [to_u8(x) for x in clip["rs"]], [to_u8(x) for x in clip["gs_f"]], list(clip["mask"])
        est = estimate_readout(frames)
        used = correction_readout(est, video=True)[0]
        row = {
            "truth": gamma,
            "used": used,
            "as is": mean_psnr(frames, truth, masks),
            "default": mean_psnr(corrected(frames, "auto", used), truth, masks),
            "default told": mean_psnr(corrected(frames, "auto", gamma), truth, masks),
            "flow 1.0": mean_psnr(corrected(frames, "flow", 1.0), truth, masks),
            "flow auto": mean_psnr(corrected(frames, "flow", used), truth, masks),
            "flow told": mean_psnr(corrected(frames, "flow", gamma), truth, masks),
        }
        rows.setdefault(kind, []).append(row)
        print(
            f"{kind:9s} seed {seed} readout {gamma:.2f} estimate {est.value} {est.interval} "
            f"{est.alternatives}{' approximate' if est.approximate else ''} -> {used:.3f}  "
            + "  ".join(f"{c} {row[c]:.2f}" for c in COLUMNS),
            flush=True,
        )
    print("\n| kind | clips | within 0.05 | " + " | ".join(COLUMNS) + " | default auto - told | flow auto - told |")
    print("|---|---|---|" + "---|" * (len(COLUMNS) + 2))
    everything = [r for v in rows.values() for r in v]
    for kind, v in [*rows.items(), ("all", everything)]:
        ok = sum(abs(r["used"] - r["truth"]) <= 0.05 for r in v)
        mean = {c: np.mean([r[c] for r in v]) for c in COLUMNS}
        cells = [
            kind,
            len(v),
            ok,
            *(f"{mean[c]:.2f}" for c in COLUMNS),
            f"{mean['default'] - mean['default told']:+.2f}",
            f"{mean['flow auto'] - mean['flow told']:+.2f}",
        ]
        print("| " + " | ".join(str(c) for c in cells) + " |")


if __name__ == "__main__":
    main()
