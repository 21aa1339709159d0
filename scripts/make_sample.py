"""Render the bundled sample clip ``samples/rs_sample.mp4`` with rsfix's exact RS simulator.

Run once; the clip is committed. It uses the *training* texture set (Big Buck Bunny frames and
procedural textures, never scikit-image's reserved photographs) and a handheld-vibration motion,
so the jello is obvious. Also writes ``samples/gs_sample.mp4``, the ground-truth global-shutter
frames (first scanline of each frame), for before/after pictures.

    python scripts/make_sample.py
"""

from __future__ import annotations

from pathlib import Path

from rsfix.data.synth import Motion, SynthConfig, render_sequence
from rsfix.video import VideoInfo, VideoWriter

OUT = Path(__file__).resolve().parents[1] / "samples"


def main() -> None:
    cfg = SynthConfig(width=480, height=320, gamma=1.0, scene="planes", textures="train", max_foreground=2)
    # A pan with a fast wobble: about 3 deg per frame of yaw plus 0.5 deg of jitter at 2.5 cycles per frame.
    motion = Motion(
        omega=(0.004, 0.05, 0.006),
        velocity=(0.03, 0.0, 0.0),
        jitter_amp=0.009,
        jitter_freq=2.5,
        jitter_phase=(0.0, 1.3, 2.1),
    )
    seq = render_sequence(seed=1, cfg=cfg, n_frames=24, motion=motion)
    from fractions import Fraction

    info = VideoInfo(width=cfg.width, height=cfg.height, fps=Fraction(24))
    OUT.mkdir(exist_ok=True)
    for name, key in (("rs_sample.mp4", "rs"), ("gs_sample.mp4", "gs_f")):
        with VideoWriter(OUT / name, info, crf=16, preset="slow") as w:
            for frame in seq[key]:
                w.write((frame * 255 + 0.5).clip(0, 255).astype("uint8"))
        print(OUT / name, (OUT / name).stat().st_size, "bytes")


if __name__ == "__main__":
    main()
