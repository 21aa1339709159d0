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
