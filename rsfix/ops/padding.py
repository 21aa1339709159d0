"""Pad images to the multiple of 16 that SUNet's four stride-2 stages need, and crop back."""

from __future__ import annotations

import torch
import torch.nn.functional as F


class InputPadder:
    """Replicate-pad the bottom and right edges of [B, C, H, W] tensors to a multiple.

    Why bottom/right: row 0 stays row 0, so the first scanline (SUNet's target time) and
    every row's position in the readout keep their meaning; replicate (not zeros) keeps
    the borders free of artificial edges that the cost volume would match.
    """

    def __init__(self, height: int, width: int, multiple: int = 16) -> None:
        if height < 1 or width < 1:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        self.height, self.width = height, width
        self.pad_h = (-height) % multiple
        self.pad_w = (-width) % multiple

    @property
    def padded_size(self) -> tuple[int, int]:
        """(H, W) after padding."""
        return self.height + self.pad_h, self.width + self.pad_w

    def pad(self, x: torch.Tensor) -> torch.Tensor:
        """[B, C, H, W] -> [B, C, H + pad_h, W + pad_w]."""
        if self.pad_h == 0 and self.pad_w == 0:
            return x
        return F.pad(x, (0, self.pad_w, 0, self.pad_h), mode="replicate")

    def unpad(self, x: torch.Tensor) -> torch.Tensor:
        """Crop [B, C, H', W'] at any scale of the padded size back to the original extent."""
        scale_h = x.shape[-2] / (self.height + self.pad_h)
        scale_w = x.shape[-1] / (self.width + self.pad_w)
        return x[..., : round(self.height * scale_h), : round(self.width * scale_w)]
