"""Image-quality metrics of the RS-correction literature: PSNR (masked like CRM) and two SSIMs.

All functions take HxWx3 float RGB arrays in [0, 1] (float64 internally).

- :func:`psnr`: 10 log10(1 / MSE) over all pixels and channels; with a mask M (HxW, {0, 1})
  the MSE is ``sum(se * M) / (sum(M) * 3)`` (Carla-RS "CRM").
- :func:`ssim`: scikit-image's ``structural_similarity`` with Gaussian weights (sigma 1.5,
  no sample-covariance correction, data_range 1, per channel then averaged) — the modern,
  documented definition.
- :func:`ssim_paper`: the SUNet/DeepUnrollNet evaluation code's SSIM: 11x11 Gaussian window
  with sigma 1.5 whose centre sits at 5.5 (not 5), zero padding, C1 = 0.01^2, C2 = 0.03^2,
  computed per RGB channel and averaged over the whole map (borders included). Needed only
  to compare with published figures.

Geometry, for video (HxWx2 float undistortion flows in pixels, x then y: RS pixel p goes to
p + flow(p) in the global-shutter frame, as :class:`rsfix.methods.base.Correction` returns them
and :func:`rsfix.data.synth.render_sequence` gives their truth):

- :func:`row_residual`: per row, the median displacement error (x, y) over the valid pixels:
  the rolling-shutter model's error, row by row, without the local flow noise;
- :func:`residual_rms`: px RMS of that curve over the rows;
- :func:`temporal_change`: mean absolute change (px) of the curve from one frame to the next,
  how much a video's remaining error wobbles in time.
"""

from __future__ import annotations

import numpy as np

C1 = 0.01**2
C2 = 0.03**2
PAPER_WINDOW = 11
PAPER_SIGMA = 1.5
PAPER_CENTRE = 5.5  # the official window's (off-by-half) centre


def _check(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if pred.shape != gt.shape or pred.ndim != 3 or pred.shape[2] != 3:
        raise ValueError(f"metrics need two HxWx3 RGB images of one shape, got {pred.shape} and {gt.shape}")
    return np.asarray(pred, np.float64), np.asarray(gt, np.float64)


def psnr(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR in dB of HxWx3 [0, 1] images, optionally over the HxW mask's pixels (CRM); inf if equal."""
    p, g = _check(pred, gt)
    se = (p - g) ** 2
    if mask is None:
        mse = se.mean()
    else:
        m = np.asarray(mask, np.float64).reshape(se.shape[:2])
        if m.sum() <= 0:
            raise ValueError("the PSNR mask selects no pixel")
        mse = (se * m[..., None]).sum() / (m.sum() * 3)
    return float("inf") if mse == 0 else float(10.0 * np.log10(1.0 / mse))


def ssim(pred: np.ndarray, gt: np.ndarray) -> float:
    """scikit-image SSIM (Gaussian sigma 1.5, population covariance, data_range 1) of HxWx3 [0, 1] images."""
    from skimage.metrics import structural_similarity

    p, g = _check(pred, gt)
    return float(
        structural_similarity(
            p, g, channel_axis=-1, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0
        )
    )


def paper_window(size: int = PAPER_WINDOW, sigma: float = PAPER_SIGMA, centre: float = PAPER_CENTRE) -> np.ndarray:
    """The official evaluation's 2-D Gaussian window [size, size], normalised to sum 1."""
    x = np.arange(size, dtype=np.float64)
    g = np.exp(-((x - centre) ** 2) / (2.0 * sigma**2))
    g /= g.sum()
    return np.outer(g, g)


def _filter_zero_pad(img: np.ndarray, window: np.ndarray) -> np.ndarray:
    """Cross-correlate HxW ``img`` with ``window`` (k x k), zero padding of k // 2, same size
    (as ``torch.nn.functional.conv2d(img, window, padding=k // 2)``)."""
    import cv2

    k = window.shape[0]
    # filter2D computes a correlation (no kernel flip); BORDER_CONSTANT pads with zeros.
    return cv2.filter2D(img, cv2.CV_64F, window, anchor=(k // 2, k // 2), borderType=cv2.BORDER_CONSTANT)


def ssim_paper_map(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Per-pixel SSIM map [H, W, 3] of the official evaluation (see module docstring)."""
    p, g = _check(pred, gt)
    win = paper_window()
    out = np.empty_like(p)
    for c in range(3):
        a, b = p[..., c], g[..., c]
        mu_a, mu_b = _filter_zero_pad(a, win), _filter_zero_pad(b, win)
        saa = _filter_zero_pad(a * a, win) - mu_a**2
        sbb = _filter_zero_pad(b * b, win) - mu_b**2
        sab = _filter_zero_pad(a * b, win) - mu_a * mu_b
        out[..., c] = ((2 * mu_a * mu_b + C1) * (2 * sab + C2)) / ((mu_a**2 + mu_b**2 + C1) * (saa + sbb + C2))
    return out


def ssim_paper(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean of :func:`ssim_paper_map` (paper-compatible SSIM)."""
    return float(ssim_paper_map(pred, gt).mean())


def row_residual(flow: np.ndarray, truth: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """[H, 2] float64 per-row median of ``flow - truth`` (HxWx2, pixels) over the HxW bool
    ``valid`` pixels; NaN for rows with no valid pixel."""
    if flow.shape != truth.shape or flow.ndim != 3 or flow.shape[2] != 2 or valid.shape != flow.shape[:2]:
        raise ValueError(f"need HxWx2 flows and an HxW mask, got {flow.shape}, {truth.shape} and {valid.shape}")
    err = np.where(valid[..., None], np.asarray(flow, np.float64) - np.asarray(truth, np.float64), np.nan)
    out = np.full((flow.shape[0], 2), np.nan)
    rows = valid.any(axis=1)
    out[rows] = np.nanmedian(err[rows], axis=1)
    return out


def residual_rms(curve: np.ndarray) -> float:
    """px RMS over the rows of an [H, 2] :func:`row_residual` curve (rows without data skipped)."""
    sq = np.sum(np.asarray(curve, np.float64) ** 2, axis=1)
    return float(np.sqrt(np.nanmean(sq))) if np.isfinite(sq).any() else float("nan")


def temporal_change(curves: list[np.ndarray]) -> float:
    """Mean over consecutive frames and rows of |curve_k - curve_{k-1}| (px; [H, 2] curves of
    :func:`row_residual`); NaN with fewer than two curves."""
    steps = [np.linalg.norm(b - a, axis=1) for a, b in zip(curves[:-1], curves[1:])]
    steps = [s[np.isfinite(s)] for s in steps]
    values = np.concatenate(steps) if steps else np.zeros(0)
    return float(values.mean()) if values.size else float("nan")
