"""Generate tiny test clips with the ffmpeg bundled by imageio-ffmpeg (argument lists only)."""

from __future__ import annotations

import subprocess
from pathlib import Path

FPS_NTSC = "30000/1001"


def ffmpeg_exe() -> str:
    """Path of the bundled ffmpeg binary (no system ffmpeg needed, nothing downloaded)."""
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


def run_ffmpeg(args: list[str]) -> None:
    """Run ``ffmpeg -v error -y <args>``; raise with ffmpeg's stderr on failure."""
    result = subprocess.run([ffmpeg_exe(), "-v", "error", "-y", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"ffmpeg {' '.join(args)} failed: {result.stderr.strip()}")


def make_clip(
    path: Path,
    *,
    size: str = "64x48",
    frames: int = 12,
    rate: str = FPS_NTSC,
    source: str = "testsrc",
    audio: bool = False,
    rotation: int | None = None,
    codec: str = "libx264",
    pix_fmt: str = "yuv420p",
    extra: list[str] | None = None,
) -> Path:
    """Write a synthetic clip: ``source`` (testsrc, mandelbrot, ...) at ``rate`` fps.

    ``audio`` adds a 440 Hz sine track (AAC in MP4/MOV/MKV). ``rotation`` stores a
    display matrix (counter-clockwise degrees, as ``-display_rotation``) by a stream copy.
    """
    args = ["-f", "lavfi", "-i", f"{source}=size={size}:rate={rate}"]
    if audio:
        # A sine exactly as long as the video (-shortest instead lets audio overrun by ~0.5 s or
        # cuts the last video frame, depending on timing).
        from fractions import Fraction

        seconds = float(frames / Fraction(rate))
        args += ["-f", "lavfi", "-i", f"sine=frequency=440:sample_rate=48000:duration={seconds:.4f}"]
    args += ["-frames:v", str(frames), "-c:v", codec, "-pix_fmt", pix_fmt]
    if audio:
        args += ["-c:a", "aac"]
    args += [*(extra or []), str(path)]
    if rotation is None:
        run_ffmpeg(args)
        return path
    plain = path.with_name(f"plain-{path.name}")
    run_ffmpeg([*args[:-1], str(plain)])
    run_ffmpeg(["-display_rotation", str(rotation), "-i", str(plain), "-c", "copy", str(path)])
    plain.unlink()
    return path


def truncate(src: Path, dst: Path, fraction: float = 0.5) -> Path:
    """Copy the first ``fraction`` of ``src``'s bytes to ``dst`` (a cut download)."""
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction)])
    return dst
