"""What the end-to-end benchmarks share: the machine's description, the test clip, running rsfix,
and the realistic whole clips (``rsfix.data.trajectories``) the video benchmarks score."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def cpu_model() -> str:
    """The CPU model name and whether it has AMX (bf16 matrix units), e.g. 'Intel(R) Xeon(R) Processor (AMX)'."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return "unknown CPU"
    name = next((ln.split(":", 1)[1].strip() for ln in info.splitlines() if ln.startswith("model name")), "unknown CPU")
    return f"{name} ({'AMX' if 'amx_bf16' in info else 'no AMX'}), {os.cpu_count()} cores"


def make_pan_clip(path: Path, frames: int, size: str, rate: str = "30000/1001") -> Path:
    """A moving, textured H.264 clip (ffmpeg's mandelbrot zoom plus a pan) made with the bundled ffmpeg."""
    import imageio_ffmpeg

    lavfi = f"mandelbrot=size={size}:rate={rate}"
    args = ["-f", "lavfi", "-i", lavfi, "-vf", "scroll=horizontal=0.004", "-frames:v", str(frames)]
    codec = ["-c:v", "libx264", "-crf", "18", "-pix_fmt", "yuv420p"]
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-y", *args, *codec, str(path)], check=True)
    return path


def correct_fps(clip: Path, out: Path, args: list[str], code: Path = ROOT) -> float:
    """Pipeline frames/s (start-up excluded) of ``rsfix correct CLIP -o OUT ARGS``, run from ``code``."""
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


def add_clip_arguments(ap: argparse.ArgumentParser, frames: int, seed: int) -> None:
    """The realistic-clip options: --clips per kind, --kinds, --frames, --width, --height, --seed."""
    ap.add_argument("--clips", type=int, default=2, help="clips per kind")
    ap.add_argument("--kinds", nargs="+", default=["walk", "pan_turn", "car", "drone"])
    ap.add_argument("--frames", type=int, default=frames)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--seed", type=int, default=seed, help="first clip seed (kind k, clip i: seed + 10 i + k)")


def clip_plan(args: argparse.Namespace) -> list[tuple[str, int, float]]:
    """(kind, seed, readout) of every clip, kind by kind: seed + 10 i + k, readout U(0.45, 0.95)
    drawn from the clip's seed (rounded to 0.001)."""
    plan = []
    for k, kind in enumerate(args.kinds):
        for i in range(args.clips):
            seed = args.seed + 10 * i + k
            plan.append((kind, seed, float(np.round(np.random.default_rng(seed).uniform(0.45, 0.95), 3))))
    return plan


def to_u8(x: np.ndarray) -> np.ndarray:
    """Float RGB in [0, 1] -> uint8 (rounded)."""
    return np.clip(np.rint(np.asarray(x) * 255.0), 0, 255).astype(np.uint8)


def mean_psnr(out: list[np.ndarray], truth: list[np.ndarray], masks: list[np.ndarray]) -> float:
    """Mean PSNR (dB) of uint8 RGB frames against uint8 truth over each frame's HxW mask."""
    from rsfix.evaluation.metrics import psnr

    scores = [psnr(o.astype(np.float32) / 255.0, g.astype(np.float32) / 255.0, m) for o, g, m in zip(out, truth, masks)]
    return float(np.mean(scores))
