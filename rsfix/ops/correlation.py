"""FlowNet-style correlation (cost volume) in pure PyTorch."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def cost_volume(f1: torch.Tensor, f2: torch.Tensor, max_displacement: int = 4) -> torch.Tensor:
    """Correlate every pixel of ``f1`` with a (2d+1)^2 neighbourhood of ``f2``.

    ``corr[b, (dy+d)*(2d+1) + (dx+d), y, x] = mean_c f1[b, c, y, x] * f2[b, c, y+dy, x+dx]``
    with zero padding outside ``f2`` (kernel 1, stride 1), as in FlowNet/PWC-Net.
    No activation is applied here; SUNet follows it with LeakyReLU(0.1).

    Args:
        f1: [B, C, H, W] reference features.
        f2: [B, C, H, W] features of the other frame.
        max_displacement: d, the largest |dx| and |dy| (SUNet: 4, giving 81 channels).

    Returns:
        [B, (2d+1)^2, H, W], same dtype and device as ``f1``.
    """
    if f1.shape != f2.shape or f1.dim() != 4:
        raise ValueError(
            f"cost_volume needs two [B, C, H, W] tensors of one shape, got {tuple(f1.shape)} and {tuple(f2.shape)}"
        )
    if max_displacement < 0:
        raise ValueError(f"max_displacement must be >= 0, got {max_displacement}")
    d = max_displacement
    _, c, h, w = f1.shape
    f2p = F.pad(f2, (d, d, d, d))
    # One product per displacement, reduced over channels right away, so memory stays at
    # one [B, C, H, W] temporary instead of (2d+1)^2 of them.
    out = [(f1 * f2p[:, :, dy : dy + h, dx : dx + w]).mean(dim=1) for dy in range(2 * d + 1) for dx in range(2 * d + 1)]
    return torch.stack(out, dim=1)
