"""Side-by-side picture (input | corrected [| ground truth]) of one frame, plus PSNR figures.

    python scripts/before_after.py samples/rs_sample.mp4 demo-out/corrected.mp4 \
        --truth samples/gs_sample.mp4 -o demo-out/before_after.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from rsfix.video import VideoReader


def read_all(path: Path) -> list[np.ndarray]:
    with VideoReader(path, audio=False) as r:
        return list(r)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR in dB of two uint8 RGB frames (peak 255)."""
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))


def label(img: np.ndarray, text: str) -> np.ndarray:
    out = img.copy()
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.6, 1)
    cv2.rectangle(out, (0, 0), (tw + 12, th + 14), (0, 0, 0), thickness=-1)
    cv2.putText(out, text, (6, th + 6), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("input", type=Path)
    ap.add_argument("corrected", type=Path)
    ap.add_argument("--truth", type=Path, help="ground-truth global-shutter clip, if known")
    ap.add_argument("--frame", type=int, default=None, help="frame to show (default: the middle one)")
    ap.add_argument("-o", "--output", type=Path, required=True)
    args = ap.parse_args()
    rs, fixed = read_all(args.input), read_all(args.corrected)
    i = len(rs) // 2 if args.frame is None else args.frame
    panels = [label(rs[i], "rolling shutter (input)"), label(fixed[i], "rsfix")]
    if args.truth is not None:
        gs = read_all(args.truth)
        panels.append(label(gs[i], "global shutter (truth)"))
        # Frame 0 sits at a different time by convention (docs/cli.md): report frames 1.. only.
        before = np.mean([psnr(a, b) for a, b in zip(rs[1:], gs[1:])])
        after = np.mean([psnr(a, b) for a, b in zip(fixed[1:], gs[1:])])
        print(f"PSNR vs ground truth over frames 1-{len(rs) - 1}: input {before:.2f} dB, corrected {after:.2f} dB")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.output), np.concatenate(panels, axis=1)[..., ::-1])
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
