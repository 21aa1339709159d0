"""What the end-to-end benchmarks share: the machine's description, the test clip, running rsfix."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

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
