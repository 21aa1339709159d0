"""The readout pass over a whole file (``--readout auto`` on a file input, ``rsfix readout``).

One camera mode has one readout, and a steady opening must not hide a shaky middle, so a file
is estimated from all of it before it is corrected: a separate, cheap decode at
:data:`WORK_WIDTH` columns (PyAV scales while converting to grey, so a 1080p clip costs its
decode and little else), in sensor orientation, fed to the same motion model the estimator
uses (:func:`rsfix.methods.flow.readout.grey_observations`). Clips longer than
:data:`MAX_FRAMES` are sampled: :data:`WINDOW` consecutive frames at evenly spaced starts.
Pipes cannot be read twice: they keep the bounded look-ahead of the first frames. Only the
shakiest windows are fitted (:data:`rsfix.methods.flow.readout.MAX_FIT_WINDOWS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rsfix.methods.flow.readout import WORK_WIDTH, ReadoutEstimate, estimate_from_observations, grey_observations
from rsfix.pipeline.scan import Scan, to_top_to_bottom
from rsfix.video.reader import probe

MAX_FRAMES = 144  # frames estimated from; longer clips are sampled in windows (measured cost: docs/flow-method.md)
WINDOW = 48  # consecutive frames per sampled window (32 measured too short for a 0.7-cycle shake)


@dataclass(frozen=True)
class PassResult:
    """The estimate of a whole-file pass, with what it rested on: ``frames`` estimated from,
    ``total`` frames decoded, ``segments`` [(first, last)] frame ranges used."""

    estimate: ReadoutEstimate
    frames: int
    total: int
    segments: tuple[tuple[int, int], ...]


def _plan(total: int | None, max_frames: int, window: int) -> list[tuple[int, int]]:
    """Frame ranges [start, stop) to keep: everything up to ``max_frames``, else evenly spaced windows."""
    if not total or total <= max_frames:
        return [(0, max_frames)]
    n = max(1, max_frames // window)
    starts = np.linspace(0, total - window, n).round().astype(int)
    return [(int(s), int(s) + window) for s in starts]


def _stretch(frames: list[np.ndarray]) -> list[np.ndarray]:
    """Luma stretched to the full 8 bits (0.5-99.5 percentiles of the run's first frame), as the
    estimator's own work frames are: its texture test and flow noise assume that contrast."""
    import cv2

    lo, hi = np.percentile(frames[0], (0.5, 99.5))
    alpha = 255.0 / max(float(hi - lo), 1.0)
    return [cv2.convertScaleAbs(f, alpha=alpha, beta=-float(lo) * alpha) for f in frames]


def estimate_file_readout(
    path: str | Path,
    *,
    scan: Scan = Scan.top_to_bottom,
    focal_px: float | None = None,
    max_frames: int = MAX_FRAMES,
    window: int = WINDOW,
) -> PassResult:
    """Estimate the readout of a video file from all of it (module docstring).

    ``focal_px``: focal length in pixels of the coded frames (None: their width). Raises
    ValueError for a file with fewer than 2 frames, OSError / av errors for one that cannot be read.
    """
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        cw, ch = stream.codec_context.width, stream.codec_context.height
        transposed = Scan(scan) in (Scan.left_to_right, Scan.right_to_left)
        ow = ch if transposed else cw
        s = min(1.0, WORK_WIDTH / ow)
        size = (max(32, round(cw * s)), max(32, round(ch * s)))
        # Matroska and pipes-turned-files declare no count: the duration x rate estimate will do.
        declared = stream.frames or probe(path).frames
        plan = _plan(declared, max_frames, window)
        segments: list[list[np.ndarray]] = [[] for _ in plan]
        k = -1
        for k, frame in enumerate(container.decode(stream)):
            if k >= plan[-1][1]:
                k = max(k, (declared or 0) - 1)  # stopped early: the clip is longer than what was read
                break
            for i, (a, b) in enumerate(plan):
                if a <= k < b:
                    grey = frame.reformat(width=size[0], height=size[1], format="gray").to_ndarray()
                    segments[i].append(np.ascontiguousarray(to_top_to_bottom(grey, scan)))
        total = k + 1
    runs = [_stretch(seg) for seg in segments if len(seg) >= 2]
    used = sum(len(r) for r in runs)
    if used < 2:
        raise ValueError(f"{path}: need at least 2 frames to estimate a readout, the file has {max(total, 0)}")
    width = runs[0][0].shape[1]
    focal = float(width if focal_px is None else focal_px * width / ow)
    est = estimate_from_observations(grey_observations(runs, focal))
    done = tuple((a, a + len(seg) - 1) for (a, _), seg in zip(plan, segments) if len(seg) >= 2)
    return PassResult(est, used, total, done)
