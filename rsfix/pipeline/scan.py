"""Scan-direction transforms: show SUNet (trained on top-to-bottom readout) any sensor readout.

Frames are HxWxC arrays or [..., H, W] tensors; ``to_top_to_bottom`` and
``from_top_to_bottom`` are exact inverses. Flows change meaning under these transforms, so
flow fields produced in the transformed frame are mapped back by ``flow_from_top_to_bottom``.
"""

from __future__ import annotations

from enum import Enum
from typing import TYPE_CHECKING, Union

import numpy as np

if TYPE_CHECKING:  # torch is only needed by callers that pass tensors
    import torch

Frame = Union[np.ndarray, "torch.Tensor"]


class Scan(str, Enum):
    """Direction in which the sensor reads out rows (or columns)."""

    top_to_bottom = "top-to-bottom"
    bottom_to_top = "bottom-to-top"
    left_to_right = "left-to-right"
    right_to_left = "right-to-left"


def _axes(x: Frame) -> tuple[int, int]:
    # numpy frames are HxW(xC); tensors are [..., H, W].
    return (0, 1) if isinstance(x, np.ndarray) else (x.dim() - 2, x.dim() - 1)


def _flip(x: Frame, axis: int) -> Frame:
    return np.flip(x, axis) if isinstance(x, np.ndarray) else x.flip(axis)


def _transpose(x: Frame) -> Frame:
    h, w = _axes(x)
    return np.swapaxes(x, h, w) if isinstance(x, np.ndarray) else x.transpose(h, w)


def to_top_to_bottom(x: Frame, scan: Scan) -> Frame:
    """Re-orient a frame so that its readout runs top to bottom."""
    h, _ = _axes(x)
    scan = Scan(scan)
    if scan is Scan.top_to_bottom:
        return x
    if scan is Scan.bottom_to_top:
        return _flip(x, h)
    if scan is Scan.left_to_right:
        return _transpose(x)  # columns become rows, column 0 first
    return _flip(_transpose(x), h)  # right_to_left: last column first


def from_top_to_bottom(x: Frame, scan: Scan) -> Frame:
    """Inverse of :func:`to_top_to_bottom`."""
    h, _ = _axes(x)
    scan = Scan(scan)
    if scan is Scan.top_to_bottom:
        return x
    if scan is Scan.bottom_to_top:
        return _flip(x, h)
    if scan is Scan.left_to_right:
        return _transpose(x)
    return _transpose(_flip(x, h))


def flow_from_top_to_bottom(flow: np.ndarray, scan: Scan) -> np.ndarray:
    """Map an HxWx2 flow (x, y components) computed on re-oriented frames back to the original."""
    scan = Scan(scan)
    f = from_top_to_bottom(flow, scan).copy()
    if scan is Scan.bottom_to_top:
        f[..., 1] *= -1
    elif scan is Scan.left_to_right:
        f = f[..., ::-1].copy()
    elif scan is Scan.right_to_left:
        f = f[..., ::-1].copy()
        f[..., 0] *= -1
    return f
