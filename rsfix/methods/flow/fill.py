"""Confidence-weighted densification of optical flow where the two directions disagree.

DIS returns a flow for every pixel, but where it has nothing to match (weakly textured
surfaces, scene that the other frame does not see, bad coarse-to-fine locks) the value is
arbitrary, and the flow method used it as is: the forward-backward check only decided which
frame to *blend*, never what geometry to use, so half of a real frame (35-56 % of the pixels
of the six real pairs fail a 1 px check) was warped by unreliable vectors.

This module replaces such vectors by the flow of the confident pixels around them:

    c(p)   = exp(-(e(p) / s)^2),   e = |F_ab(p) + F_ba(p + F_ab(p))|   (forward-backward error)
    est(p) = sum_q G(p - q) c(q) F_ab(q) / sum_q G(p - q) c(q)        (normalised convolution)
    F'(p)  = c(p) F_ab(p) + (1 - c(p)) est(p)

with Gaussian windows G of a few sizes, from small to large, each filling the share of the
weight the smaller ones left (large holes take their value from far away, small ones from
close by). Confident vectors are kept; inconsistent ones become a smooth interpolation of the
confident neighbourhood, which is what a rigid scene's flow is away from depth edges.

Measured on the legacy DIS flows (docs/flow-method.md, "Quality presets"): +2.7 dB on
synthetic smooth-motion training pairs, +1.5 dB on degraded ones, +0.6 dB on the two real
Carla-RS pairs and -0.05 dB on the four Fastec-RS pairs (+0.45 and +0.75 on two, -0.3 on a
sign pole and -1.1 on a cyclist that DIS loses in both frames); +1.6 dB on held-out
validation pairs as part of the ``balanced`` preset.
"""

from __future__ import annotations

import cv2
import numpy as np

# Window sizes as fractions of the grid's longest side (4 and 16 px on the 320x240 work grid
# of a 640x480 frame). Picked on synthetic training pairs: (4, 16) 41.61 dB smooth / 38.17 dB
# degraded; (8,) 41.34 / 38.08; (2, 8, 32) 41.49 / 38.11 (a small first window lets
# half-confident neighbours answer for each other).
FILL_SIGMAS = (1.0 / 80.0, 1.0 / 20.0)
_SUPPORT_GAIN = 4.0  # a window whose summed confidence density reaches 1/4 fills fully
_FAST_BLUR_SIGMA = 4.0  # larger Gaussians are applied on a grid downscaled to this sigma


def _blur(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of an HxW or HxWxC float32 array; large sigmas via a coarser grid.

    A sigma of 16 px costs a ~129-tap separable kernel (~4-8 ms per 320x240 flow here);
    normalised convolution needs only a smooth low-pass, and numerator and denominator go
    through the same approximation, so wider windows than ``_FAST_BLUR_SIGMA`` are applied
    as a box downscale by sigma / 4, a sigma-4 Gaussian there and a bilinear upscale (the
    added box and interpolation variances are ~1 % of sigma^2). A coarser version (downscale
    by sigma / 2) measured the same on the synthetic sets but moved one real pair by 0.3 dB.
    """
    h, w = x.shape[:2]
    factor = sigma / _FAST_BLUR_SIGMA
    if factor < 1.5:
        return cv2.GaussianBlur(x, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
    small = (max(1, round(w / factor)), max(1, round(h / factor)))
    y = cv2.resize(x, small, interpolation=cv2.INTER_AREA)
    y = cv2.GaussianBlur(y, (0, 0), _FAST_BLUR_SIGMA, borderType=cv2.BORDER_REFLECT)
    return cv2.resize(y, (w, h), interpolation=cv2.INTER_LINEAR)


def fill_confidence(fb: np.ndarray, scale_px: float) -> np.ndarray:
    """HxW float32 confidence in [0, 1] of a flow from its HxW forward-backward error (pixels)."""
    return np.exp(-np.square(fb / np.float32(scale_px))).astype(np.float32)


def fill_flow(flow: np.ndarray, conf: np.ndarray, sigmas_px: tuple[float, ...], coarse: int = 2) -> np.ndarray:
    """Replace low-confidence vectors of a flow by the normalised convolution of confident ones.

    Args:
        flow: HxWx2 float32 flow (x, y) in pixels.
        conf: HxW float32 confidence in [0, 1] (1 = keep the vector as is).
        sigmas_px: Gaussian window sizes (pixels of this grid), smallest first.
        coarse: the estimate is computed on a grid this many times coarser (it is a low-pass
            of windows >= 4 px, so a half-resolution grid loses nothing and is ~4x cheaper)
            and upsampled; only the final blend runs on this grid.

    Returns:
        HxWx2 float32 flow: ``conf * flow + (1 - conf) * estimate`` (see module docstring).
        Where no window finds any confident pixel the flow is left as it is.
    """
    h, w = conf.shape
    cf = flow * conf[..., None]
    small = (max(1, round(w / coarse)), max(1, round(h / coarse)))
    cf_s = cv2.resize(cf, small, interpolation=cv2.INTER_AREA)
    conf_s = cv2.resize(conf, small, interpolation=cv2.INTER_AREA)
    est = np.zeros_like(cf_s)
    taken = np.zeros_like(conf_s)
    for sigma in sigmas_px:
        num, den = _blur(cf_s, sigma / coarse), _blur(conf_s, sigma / coarse)
        share = (1.0 - taken) * np.minimum(den * _SUPPORT_GAIN, 1.0)
        est += (share / np.maximum(den, 1e-6))[..., None] * num
        taken += share
    # est / taken blends the windows' estimates; the flow is kept where nothing was taken
    # (no confident pixel within reach), by giving the estimate zero weight there.
    est /= np.maximum(taken, 1e-6)[..., None]
    keep = (taken > 1e-6).astype(np.float32)  # 1 where an estimate exists
    est = cv2.resize(est, (w, h), interpolation=cv2.INTER_LINEAR)
    use = (1.0 - conf) * cv2.resize(keep, (w, h), interpolation=cv2.INTER_LINEAR)
    # flow + use * (est - flow), in place: conf * flow + (1 - conf) * est where est exists.
    est -= flow
    est *= use[..., None]
    est += flow
    return est


def fill_pair(
    f01: np.ndarray, f10: np.ndarray, fb01: np.ndarray, fb10: np.ndarray, scale_px: float
) -> tuple[np.ndarray, np.ndarray]:
    """Densify both flows of a pair (HxWx2 float32) given their HxW forward-backward errors (pixels).

    ``scale_px`` is the error (pixels of this grid) at which a vector keeps exp(-1) = 37 % of
    its weight; the windows are ``FILL_SIGMAS`` times the grid's longest side.
    """
    side = max(f01.shape[:2])
    sigmas = tuple(s * side for s in FILL_SIGMAS)
    return (
        fill_flow(f01, fill_confidence(fb01, scale_px), sigmas),
        fill_flow(f10, fill_confidence(fb10, scale_px), sigmas),
    )
