"""Evaluation: PSNR / SSIM metrics and a runner that scores SUNet, the flow method and identity."""
from rsfix.evaluation.evaluate import FlowMethod, IdentityMethod, PairScore, SunetMethod, evaluate, summarize
from rsfix.evaluation.metrics import psnr, ssim, ssim_paper

__all__ = ["FlowMethod", "IdentityMethod", "PairScore", "SunetMethod", "evaluate", "psnr", "ssim",
           "ssim_paper", "summarize"]
