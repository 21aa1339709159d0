"""Hybrid correction: the flow method's warped frames and fusion, refined by a small trained network."""

from rsfix.methods.hybrid.model import HybridInputs, HybridNet, refine

__all__ = ["HybridNet", "HybridInputs", "refine"]
