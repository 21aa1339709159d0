"""Colour-coded flow pictures (Middlebury colour wheel via ``flow_vis``) at one fixed scale per run."""

from __future__ import annotations

import numpy as np


def flow_scale(flows: list[np.ndarray], headroom: float = 1.25, floor: float = 1.0) -> float:
    """A run-wide scale in pixels: ``headroom`` x the 99th percentile magnitude of ``flows``.

    Fixed from the first pair(s) so that colours compare between frames; flows beyond it are
    drawn darker (the wheel's out-of-range convention), never re-normalised.
    """
    mags = np.concatenate([np.hypot(f[..., 0], f[..., 1]).ravel() for f in flows])
    return float(max(floor, headroom * np.percentile(mags, 99)))


def flow_to_rgb(flow: np.ndarray, scale: float) -> np.ndarray:
    """HxWx2 float flow (x, y) in pixels -> HxWx3 uint8 RGB; saturation = |flow| / scale, hue = direction."""
    import flow_vis

    return flow_vis.flow_uv_to_colors(flow[..., 0] / scale, flow[..., 1] / scale, convert_to_bgr=False)
