"""Hybrid correction: the flow method's warped frames and fusion, refined by a small trained network."""
from rsfix.hybrid.model import HybridNet, HybridInputs, refine

__all__ = ["HybridNet", "HybridInputs", "refine"]
