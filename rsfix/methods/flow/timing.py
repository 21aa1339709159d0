"""Rolling-shutter timing: per-row capture times and constant-velocity displacement to a target time.

Time is measured in frame periods: row y of frame k (0-based, top-to-bottom scan, H rows) is
read at ``k + gamma * y / H``, where gamma in [0, 1] is the readout time as a fraction of the
frame period (1 = the sensor reads rows during the whole period, as in Carla-RS/Fastec-RS).
"""

from __future__ import annotations

import numpy as np

TARGETS = ("first", "middle")


def check_readout(gamma: float) -> float:
    """Return ``gamma`` as a float, or raise ValueError unless 0 <= gamma <= 1 (0 = global shutter)."""
    g = float(gamma)
    if not np.isfinite(g) or g < 0.0 or g > 1.0:
        raise ValueError(
            f"readout must be a fraction of the frame period in [0, 1] (0 = global shutter), got {gamma!r}"
        )
    return g


def target_time(target: str, gamma: float, frame: int = 1) -> float:
    """Target time tau of the global-shutter frame, in frame periods from the first row of frame 0.

    ``first`` is the first scanline of ``frame`` (default frame 1: tau = 1, SUNet's and
    Carla-RS ``gs_f`` target); ``middle`` is its middle scanline (tau = 1 + gamma / 2, the
    ``gs_m`` target). ``frame=0`` targets the earlier frame of the pair instead (used for the
    first frame of a video, which has no predecessor).
    """
    if frame not in (0, 1):
        raise ValueError(f"target frame must be 0 or 1, got {frame!r}")
    if target == "first":
        return float(frame)
    if target == "middle":
        return frame + 0.5 * check_readout(gamma)
    raise ValueError(f"unknown target {target!r}; choose one of: {', '.join(TARGETS)}")


def row_times(height: int, frame: int, gamma: float) -> np.ndarray:
    """Capture times [H] float32 of the rows of frame ``frame``: ``frame + gamma * y / H``."""
    return (frame + gamma * np.arange(height, dtype=np.float32) / height).astype(np.float32)


def displacement_to_target(flow: np.ndarray, frame: int, gamma: float, tau: float) -> np.ndarray:
    """Forward displacement of every pixel of one RS frame to the target time, at constant velocity.

    Pixel p of frame ``frame`` (0 or 1), captured at t_p, matches q = p + flow(p) in the other
    frame, captured at t_q (each at its own row's time). Its image velocity is
    v = (q - p) / (t_q - t_p) and its position at tau is p + v * (tau - t_p).

    Args:
        flow: HxWx2 float32 optical flow (x, y) from this frame to the other frame, in pixels.
        frame: 0 if ``flow`` goes from frame 0 to frame 1, 1 if it goes from frame 1 to frame 0.
        gamma: readout fraction in [0, 1].
        tau: target time in frame periods (see :func:`target_time`).

    Returns:
        HxWx2 float32 displacement D: pixel p lands at p + D(p) in the target frame (the
        undistortion flow of that RS frame).
    """
    if frame not in (0, 1):
        raise ValueError(f"frame must be 0 or 1, got {frame!r}")
    h = flow.shape[0]
    t_p = row_times(h, frame, gamma)[:, None]
    # t_q - t_p = +-1 + gamma * dy / H: the matched row's own time (dy = vertical flow).
    dt = (1 - 2 * frame) + np.float32(gamma / h) * flow[..., 1]
    # |dt| stays near 1 for any plausible flow; the clamp only guards against absurd vertical
    # matches (|dy| close to H) flipping the time order.
    dt = np.maximum(dt, 0.25) if frame == 0 else np.minimum(dt, -0.25)
    scale = (np.float32(tau) - t_p) / dt
    return (flow * scale[..., None]).astype(np.float32)
