"""Acceleration from three frames: per-pixel quadratic trajectories (``--method accel``).

The two-frame flow method moves every pixel at constant image velocity between its two
captures. Real camera motion accelerates (a pan that slows and turns, handheld sway, pitch
bumps), and a pixel's position at the target time is then off by half its acceleration times
the product of the two time offsets. With the next frame as well, each pixel of the middle
frame has two matches, and a quadratic trajectory through the three captures fits them
exactly, as in the QRS solver of QRSC (ICCV 2023):

Time in frame periods, relative to the capture of pixel p of the middle frame (row y, H rows,
readout gamma). Its match in the previous frame, F- = flow(cur -> prev)(p), was captured at
``t- = -1 + gamma * F-_y / H`` (the matched row's own time), its match in the next frame,
F+, at ``t+ = 1 + gamma * F+_y / H``. With x(t) = p + v t + a t^2 / 2, per axis

    F+ = v t+ + a t+^2 / 2,    F- = v t- + a t-^2 / 2,
    a  = 2 (t+ F- - t- F+) / (t+ t- (t- - t+)).

The image acceleration a is smooth wherever the scene is (camera motion, depth), so it is
taken from flows that pass the forward-backward check of both pairs, filled and smoothed by
normalised convolution (``SMOOTH_PX``), and zero (constant velocity) where neither flow is
trusted. A frame warped to the target time tau from a match captured dt after it, at
``S = tau - t_p``, moves by the constant-velocity displacement plus

    a S (S - dt) / 2                                    (:func:`quadratic_extra`),

which is what this module adds to the flow method's warp of both frames of the pair
(prev, cur); the previous frame takes the acceleration its trajectory has where it meets the
middle frame. The flows of a pair are computed once and shared by the two windows that hold
it (:class:`rsfix.methods.flow.corrector.FlowCorrector`).
"""

from __future__ import annotations

import cv2
import numpy as np

from rsfix.methods.flow.flows import PairFlows
from rsfix.methods.flow.geometry import pixel_grid, sample
from rsfix.methods.flow.warp import WORK_SCALE

SMOOTH_PX = 2.0  # Gaussian sigma of the normalised convolution, pixels of the work grid
MIN_SUPPORT = 0.2  # share of trusted flow around a pixel below which its acceleration fades to 0
MIN_DT = 0.25  # |time to the match| below which the solve is not trusted (absurd vertical matches)
HOLDS_RATIO = 1.4  # holds_before: the quadratic's error on the frame before, against constant velocity's


def acceleration(
    back: np.ndarray, fwd: np.ndarray, trusted: np.ndarray, gamma: float, smooth_px: float = SMOOTH_PX
) -> np.ndarray:
    """Image acceleration [h, w, 2] float32 (pixels per frame period squared) of the middle frame's pixels.

    Args:
        back, fwd: [h, w, 2] float32 flows (x, y) of the middle frame to the previous and to
            the next frame, pixels of their grid (h rows; the readout is a fraction of them).
        trusted: [h, w] bool, where both flows pass their forward-backward check.
        gamma: readout fraction in [0, 1].
        smooth_px: sigma of the normalised convolution (0: none).
    """
    h = back.shape[0]
    t_next = 1.0 + np.float32(gamma / h) * fwd[..., 1]
    t_prev = -1.0 + np.float32(gamma / h) * back[..., 1]
    ok = trusted & (t_next > MIN_DT) & (t_prev < -MIN_DT)
    det = np.where(ok, t_next * t_prev * (t_prev - t_next), 1.0)
    acc = 2.0 * (t_next[..., None] * back - t_prev[..., None] * fwd) / det[..., None]
    weight = ok.astype(np.float32)
    acc = (acc * weight[..., None]).astype(np.float32)
    if smooth_px <= 0:
        return acc
    num = cv2.GaussianBlur(acc, (0, 0), smooth_px)
    den = cv2.GaussianBlur(weight, (0, 0), smooth_px)
    fade = np.minimum(1.0, den / MIN_SUPPORT) / np.maximum(den, 1e-3)
    return (num * fade[..., None]).astype(np.float32)


def quadratic_extra(flow: np.ndarray, acc: np.ndarray, frame: int, gamma: float, tau: float) -> np.ndarray:
    """What a quadratic trajectory adds to the constant-velocity displacement of one frame of a pair.

    Args:
        flow: [h, w, 2] float32 flow of this frame to the other frame of the pair (pixels).
        acc: [h, w, 2] float32 acceleration, on this frame's pixels (the middle frame's own
            field for ``frame`` 1, sampled along the flow for the previous frame).
        frame: 0 (prev) or 1 (cur) of the pair; times as in :mod:`rsfix.methods.flow.timing`.
        gamma, tau: readout fraction and target time (frame periods from frame 0's first row).

    Returns:
        [h, w, 2] float32 displacement in pixels, ``a S (S - dt) / 2`` (module docstring).
    """
    h, w = flow.shape[:2]
    y = pixel_grid(h, w)[..., 1]
    t_p = frame + np.float32(gamma / h) * y
    t_q = (1 - frame) + np.float32(gamma / h) * (y + flow[..., 1])
    s = np.float32(tau) - t_p
    return (0.5 * acc * (s * (s - (t_q - t_p)))[..., None]).astype(np.float32)


def window_extra(
    before: PairFlows, after: PairFlows, gamma: float, tau: float, consistency_px: float
) -> list[np.ndarray]:
    """Per frame of the pair (prev, cur) the [h, w, 2] float32 displacement that the acceleration
    adds to the flow method's warp to ``tau`` (see the module docstring), on the flow method's
    work grid (``WORK_SCALE`` times coarser than the flows' grid), in pixels of that grid.
    ``before`` holds the flows of (prev, cur), ``after`` those of (cur, next), on one grid.
    ``consistency_px`` is in pixels of the flows' grid.
    """
    # The acceleration is smooth: the geometry's own grid carries it at a quarter of the cost.
    (f01, f10, _, fb10), scale = _work_flows(before)
    (f12, _, fb12, _), _ = _work_flows(after)
    consistency_px = consistency_px * scale
    h, w = f01.shape[:2]
    grid = pixel_grid(h, w)
    trusted = (fb10 < consistency_px) & (fb12 < consistency_px)
    acc = acceleration(f10, f12, trusted, gamma)
    # The previous frame's pixel meets the middle frame at p + F01(p): its trajectory's acceleration.
    return [quadratic_extra(f01, sample(acc, grid + f01), 0, gamma, tau), quadratic_extra(f10, acc, 1, gamma, tau)]


def _work_flows(pair: PairFlows) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], float]:
    """A pair's flows on the flow method's work grid with their forward-backward errors
    (:meth:`PairFlows.resized`), and the grid's scale against the flows' own grid."""
    fh, fw = pair.f01.shape[:2]
    size = (max(1, round(fw / WORK_SCALE)), max(1, round(fh / WORK_SCALE)))
    return pair.resized(size), size[1] / fh


def holds_before(earlier: PairFlows, before: PairFlows, after: PairFlows, gamma: float, consistency_px: float) -> bool:
    """Whether the window's quadratic trajectories also predict the frame before the window.

    ``earlier``, ``before``, ``after``: the flows of the pairs (k-2, k-1), (k-1, k), (k, k+1),
    on one grid (``consistency_px`` in its pixels). Each pixel of frame k is followed to frame
    k-2 along the flows; its quadratic through frames k-1, k, k+1 (module docstring) and its
    constant velocity from frame k-1 alone both predict where it is there, at that match's own
    row time. The acceleration holds where the quadratic's median error is below
    ``HOLDS_RATIO`` times constant velocity's. Smooth motion (pans that slow and turn, pitch
    bumps, sway) passes; vibration faster than the frames, which a quadratic through three
    frames aliases, fails (measured per frame on 20 realistic 32-frame clips: the frames it
    rejects were worth -10.6 -> -1.1 dB summed on 4 drone clips and -25.9 -> -0.2 on 4
    one-frequency clips, and it kept +45.6 of +45.7 on cars, +29.7 of +30.5 on turning pans and
    +2.8 of +4.3 on walks; docs/flow-method.md, "The `video` motion model").
    """
    (_, e10, _, fb_e10), scale = _work_flows(earlier)
    (_, b10, _, fb_b10), _ = _work_flows(before)
    (a01, _, fb_a01, _), _ = _work_flows(after)
    consistency_px = consistency_px * scale
    h = b10.shape[0]
    # Every other pixel of the work grid: the medians of ~20k pixels (640x480) decide as well
    # (12 fresh clips: one car 33.16 against 33.18 dB with every pixel) at a quarter of the cost.
    b10, fb_b10, a01, fb_a01 = (x[::2, ::2] for x in (b10, fb_b10, a01, fb_a01))
    at_prev = pixel_grid(*b10.shape[:2]) * 2 + b10
    back2 = b10 + sample(e10, at_prev)  # frame k -> k-2, through k-1
    trusted = (fb_b10 < consistency_px) & (fb_a01 < consistency_px) & (sample(fb_e10, at_prev) < consistency_px)
    rate = np.float32(gamma / h)
    t_next, t_prev = (1.0 + rate * a01[..., 1])[..., None], (-1.0 + rate * b10[..., 1])[..., None]
    ok = trusted & (t_next[..., 0] > MIN_DT) & (t_prev[..., 0] < -MIN_DT)
    if not ok.any():
        return True  # nothing to test it on: the acceleration as without the test
    # On the whole grid, then the medians over the pixels that count (gathering the [h, w, 2]
    # arrays first took longer than the arithmetic).
    t_next, t_prev = np.where(ok[..., None], t_next, 1.0), np.where(ok[..., None], t_prev, -1.0)
    t_prev2 = -2.0 + rate * back2[..., 1:]
    acc = 2.0 * (t_next * b10 - t_prev * a01) / (t_next * t_prev * (t_prev - t_next))
    velocity = (a01 - 0.5 * acc * t_next**2) / t_next
    quadratic = _lengths(velocity * t_prev2 + 0.5 * acc * t_prev2**2 - back2)[ok]
    constant = _lengths(b10 * (t_prev2 / t_prev) - back2)[ok]
    return bool(np.median(quadratic) < HOLDS_RATIO * np.median(constant))


def _lengths(v: np.ndarray) -> np.ndarray:
    """[...] lengths of [..., 2] vectors."""
    return np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1])


__all__ = ["acceleration", "holds_before", "quadratic_extra", "window_extra"]
