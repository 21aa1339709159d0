"""Parameter-free tensor operations of SUNet: cost volume, Gaussian forward splatting, padding."""

from rsfix.ops.correlation import cost_volume
from rsfix.ops.padding import InputPadder
from rsfix.ops.splat import forward_splat

__all__ = ["cost_volume", "forward_splat", "InputPadder"]
