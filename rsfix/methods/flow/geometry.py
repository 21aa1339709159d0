"""Pixel-grid primitives shared by the flow method's modules (flows, warping, motion models).

Fields are HxWxC float32 arrays indexed [y, x]; coordinates and displacements are (x, y) in
pixels, pixel centres at integers (OpenCV's convention, which ``cv2.remap`` and
``cv2.resize`` follow).
"""

from __future__ import annotations

import functools

import cv2
import numpy as np


@functools.lru_cache(maxsize=8)
def pixel_grid(h: int, w: int) -> np.ndarray:
    """HxWx2 float32 pixel coordinates (x, y), read-only (cached: a video has one frame size,
    and rebuilding the full-resolution grid cost ~1-2 ms per call at 640x480)."""
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    grid = np.stack([xs, ys], axis=-1)
    grid.setflags(write=False)
    return grid


def sample(field_: np.ndarray, coords: np.ndarray) -> np.ndarray:
    """Bilinearly sample an HxWxC float32 array at HxWx2 float32 absolute coordinates (x, y).

    Out-of-frame coordinates take the nearest border value.
    """
    return cv2.remap(field_, coords, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def norm(v: np.ndarray) -> np.ndarray:
    """HxW float32 length of the first two channels of an HxWxC array."""
    return cv2.magnitude(np.ascontiguousarray(v[..., 0]), np.ascontiguousarray(v[..., 1]))


def resize_flow(flow: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize an HxWx2 displacement field (pixels) to ``size`` = (w, h), rescaling its values.

    cv2.resize aligns pixel centres, under which a displacement scales by the size ratio
    of its own axis (odd sizes give slightly different x and y ratios).
    """
    h, w = flow.shape[:2]
    out = cv2.resize(flow, size, interpolation=cv2.INTER_LINEAR)
    return out * np.array([size[0] / w, size[1] / h], np.float32)
