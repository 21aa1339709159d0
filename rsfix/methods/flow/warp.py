"""Warping and fusion of the flow method (steps 3 and 4 of :mod:`rsfix.methods.flow.method`).

The geometry (displacements to the target time tau, their inversion, the consistency checks
and the fusion weights) runs on a work grid ``WORK_SCALE`` times coarser than the grid DIS ran
on; only the colour warps and the blend run at full resolution.

- :func:`warp_frames`: both frames backward-warped to tau through the inverse
  (:func:`invert_displacement`) of their forward displacements;
- :func:`fuse_frames`: their time- and consistency-weighted blend, with the holes inpainted.
"""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from rsfix.methods.flow.fill import fill_pair
from rsfix.methods.flow.flows import fb_error, fb_error_exact
from rsfix.methods.flow.geometry import norm, pixel_grid, resize_flow, sample
from rsfix.methods.flow.timing import displacement_to_target

INVERT_ITERS = 2
WORK_SCALE = 2  # geometry runs on a grid this many times coarser than the frames
INPAINT_RADIUS = 3
TIME_EPS = 0.05  # frame periods; keeps the weight of a frame captured exactly at tau finite


def invert_displacement(disp: np.ndarray, grid: np.ndarray, iters: int = INVERT_ITERS) -> tuple[np.ndarray, np.ndarray]:
    """Backward map of a forward displacement by fixed-point iteration.

    Solves m(x) + D(m(x)) = x for the source position m(x) of every target pixel x by
    iterating m <- x - D(m), which converges where D changes by less than one pixel per
    pixel (true of RS displacements away from depth edges: their row-to-row change is about
    the image speed / H, so one or two iterations suffice).

    Args:
        disp: HxWx2 float32 forward displacement D (x, y) in pixels.
        grid: HxWx2 float32 pixel coordinates from :func:`rsfix.methods.flow.geometry.pixel_grid`.
        iters: fixed-point iterations after the first guess m = x - D(x).

    Returns:
        m: HxWx2 float32 source coordinates, and the HxW float32 residual |m + D(m) - x|
        in pixels (large at folds and holes, where no single source pixel lands on x).
    """
    m = grid - disp
    for _ in range(iters):
        m = grid - sample(disp, m)
    return m, norm(m + sample(disp, m) - grid)


def _inside(coords: np.ndarray, h: int, w: int) -> np.ndarray:
    """HxW bool: coordinates that fall within the frame."""
    x, y = coords[..., 0], coords[..., 1]
    return (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)


def _backward_maps(
    f01: np.ndarray,
    f10: np.ndarray,
    gamma: float,
    tau: float,
    consistency_px: float,
    frame_h: int,
    extra: Sequence[np.ndarray] | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """Backward displacements, fusion weights and holes, on the grid of the flows.

    Args:
        f01, f10: hxwx2 float32 optical flows frame 0 -> 1 and 1 -> 0 in pixels of this grid.
        gamma, tau: readout fraction and target time (frame periods).
        consistency_px: forward-backward threshold in pixels of the grid DIS ran on.
        frame_h: height of the grid DIS ran on (to convert the threshold).
        extra: per frame an hxwx2 float32 displacement (pixels of this grid) added to the
            constant-velocity one before inversion, or None.

    Returns:
        back: per frame, hxwx2 float32 backward displacement E (the target pixel x takes
        its colour from x + E(x) in that frame); weight: per frame, hxw float32 fusion
        weight (0 where that frame does not see x or its flow is inconsistent there); and
        hxw uint8 holes, 1 where x lies outside both frames' views.
    """
    h, w = f01.shape[:2]
    grid = pixel_grid(h, w)
    thresh = consistency_px * h / frame_h
    back, weight, loose, inside_any = [], [], [], []
    for k, (f_ab, f_ba) in enumerate(((f01, f10), (f10, f01))):
        disp = displacement_to_target(f_ab, k, gamma, tau)
        if extra is not None:
            disp = disp + extra[k]
        m, resid = invert_displacement(disp, grid)
        inside = _inside(m, h, w)
        ok = (sample(fb_error(f_ab, f_ba, grid), m) < thresh) & (resid < 0.5 * h / frame_h) & inside
        # A frame row captured close to tau needs little extrapolation: trust it more.
        t_src = k + gamma * np.clip(m[..., 1], 0, h - 1) / h
        wt = 1.0 / (np.abs(tau - t_src) + TIME_EPS)
        back.append(m - grid)
        weight.append(wt * ok)
        loose.append(wt * inside + 1e-6)
        inside_any.append(inside)
    # Where neither frame passes the checks, blend the in-frame samples anyway: a slightly
    # wrong colour is less visible than a hole.
    none = (weight[0] + weight[1]) <= 0
    weight = [np.where(none, lw, wt).astype(np.float32) for wt, lw in zip(weight, loose)]
    holes = ~(inside_any[0] | inside_any[1])
    return back, weight, holes.astype(np.uint8)


def warp_frames(
    prev: np.ndarray,
    cur: np.ndarray,
    f01: np.ndarray,
    f10: np.ndarray,
    gamma: float,
    tau: float,
    consistency_px: float,
    extra: Sequence[np.ndarray] | None = None,
    fill_per_row: float | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray, list[np.ndarray], list[np.ndarray] | None]:
    """Warp both frames to tau (step 3 of :mod:`rsfix.methods.flow.method`).

    Args:
        prev, cur: HxWx3 uint8 RGB RS frames; f01, f10: hxwx2 float32 DIS flows between them,
            on the frames' grid or a coarser one (pixels of their own grid).
        gamma, tau: readout fraction and target time (frame periods).
        consistency_px: forward-backward threshold in pixels of the flows' grid.
        extra: per frame an hxwx2 float32 forward displacement added to the constant-velocity
            model's (the motion model's correction), on any grid of the frame's aspect, in
            pixels of that grid (the full-resolution frame's, or the work grid's), or None.
        fill_per_row: the densification's error scale (``fill_px``) divided by the height of
            the grid DIS ran on (so that it converts to any grid), or None: no densification.

    Returns:
        per frame the HxWx4 uint8 RGBA warped frame, the hxw float32 fusion weights and the
        hxw uint8 holes on the work grid (see :func:`_backward_maps`), per frame the HxWx2
        float32 absolute source coordinates (x, y) of the backward warp, and per flow the
        work-grid change the densification made (None without it).
    """
    h, w = cur.shape[:2]
    # The work grid is WORK_SCALE times coarser than the grid DIS ran on (the frame, or its
    # copy downscaled to flow_max_side): the flow carries no finer detail than that grid.
    fh, fw = f01.shape[:2]
    work = (max(1, round(fw / WORK_SCALE)), max(1, round(fh / WORK_SCALE)))
    extra_work = None if extra is None else [resize_flow(e, work) for e in extra]
    g01, g10 = resize_flow(f01, work), resize_flow(f10, work)
    fill_delta = None
    if fill_per_row is not None:
        # Densify on the work grid (the geometry's own resolution; 4x cheaper than full size).
        grid_w = pixel_grid(work[1], work[0])
        fb01, fb10 = fb_error_exact(g01, g10, grid_w), fb_error_exact(g10, g01, grid_w)
        n01, n10 = fill_pair(g01, g10, fb01, fb10, fill_per_row * work[1])
        fill_delta = [n01 - g01, n10 - g10]
        g01, g10 = n01, n10
    back, weight, holes = _backward_maps(g01, g10, gamma, tau, consistency_px, fh, extra_work)
    grid = pixel_grid(h, w)
    warped, coords = [], []
    for frame, b in zip((prev, cur), back):
        # uint8 RGBA: cv2.remap's 4-channel path is the fastest; rounding the interpolated
        # colours to 8 bits costs far less than the method's own error.
        rgba = cv2.cvtColor(frame, cv2.COLOR_RGB2RGBA)
        coords.append(_upsample_coords(b, grid))
        warped.append(sample(rgba, coords[-1]))
    return warped, weight, holes, coords, fill_delta


def _upsample_coords(back: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """HxWx2 float32 absolute source coordinates ``grid + upsampled back`` from an hxwx2
    backward displacement on a coarser grid (values in pixels of that grid).

    Same values as ``grid + resize_flow(back, (W, H))``; when both axes scale alike (any
    frame whose work grid keeps its aspect ratio) one ``cv2.scaleAdd`` pass replaces numpy's
    multiply and add (half the time of the full-resolution map at 640x480). With a
    power-of-two ratio (640x480 -> 320x240) the product is exact, so the two paths agree
    bit for bit.
    """
    h, w = grid.shape[:2]
    bh, bw = back.shape[:2]
    if w * bh != h * bw:
        return grid + resize_flow(back, (w, h))
    up = cv2.resize(back, (w, h), interpolation=cv2.INTER_LINEAR)
    return cv2.scaleAdd(up, w / bw, grid)


def fuse_frames(
    warped: list[np.ndarray], weight: list[np.ndarray], holes: np.ndarray
) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """Blend the two HxWx4 uint8 warped frames and inpaint the holes (step 4 of
    :mod:`rsfix.methods.flow.method`).

    Returns the HxWx3 uint8 RGB image, the two HxW float32 full-resolution weights and the
    HxW uint8 full-resolution holes.
    """
    h, w = warped[0].shape[:2]
    w0, w1 = (cv2.resize(wt, (w, h), interpolation=cv2.INTER_LINEAR) for wt in weight)
    blended = cv2.blendLinear(warped[0], warped[1], w0, w1)  # (w0*a + w1*b) / (w0 + w1)
    image = cv2.cvtColor(blended, cv2.COLOR_RGBA2RGB)
    holes = cv2.resize(holes, (w, h), interpolation=cv2.INTER_NEAREST)
    if holes.any():
        # Scene neither frame saw (beyond the frame edges): Navier-Stokes inpainting beats
        # stretching the border pixels (+1.3 dB unmasked PSNR at gamma 1, docs/flow-method.md).
        image = cv2.inpaint(image, holes, INPAINT_RADIUS, cv2.INPAINT_NS)
    return image, [w0, w1], holes
