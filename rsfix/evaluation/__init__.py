"""Evaluation: PSNR / SSIM metrics and a runner that scores any registered method and identity."""

from rsfix.evaluation.evaluate import CorrectorMethod, IdentityMethod, PairScore, build_method, evaluate, summarize
from rsfix.evaluation.metrics import psnr, ssim, ssim_paper

__all__ = [
    "CorrectorMethod",
    "IdentityMethod",
    "PairScore",
    "build_method",
    "evaluate",
    "psnr",
    "ssim",
    "ssim_paper",
    "summarize",
]
