"""Per-stream undistortion flow estimator (a PWC-Net style DenseNet decoder)."""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from rsfix.model.blocks import LEAKY_SLOPE, conv

# Filters of the five DenseNet convolutions at each flow level, coarse to fine.
DENSE_FILTERS = {16: (128, 128, 96, 64, 32), 8: (64, 64, 48, 32, 16), 4: (32, 32, 24, 16, 8)}


class FlowEstimator(nn.Module):
    """Estimate one stream's absolute undistortion flow at one level and upsample it x2.

    Input ``cat(cost[81], features[C], previous upsampled flow[2])`` (no flow at the
    coarsest level). Five conv3x3 + ReLU, each output concatenated in front of its input;
    a flow head conv3x3 -> 2 with LeakyReLU(0.1), so negative components come out scaled
    by 0.1 (the official checkpoints rely on it); then ``2 * ConvTranspose2d(4, 2, 1)``.
    """

    def __init__(self, in_ch: int, filters: tuple[int, ...]) -> None:
        super().__init__()
        self.dense = nn.ModuleList()
        ch = in_ch
        for f in filters:
            self.dense.append(conv(ch, f))
            ch += f
        self.head = conv(ch, 2)
        self.upsample = nn.ConvTranspose2d(2, 2, 4, stride=2, padding=1)

    def forward(self, cost: torch.Tensor, features: torch.Tensor, prev_flow: torch.Tensor | None) -> torch.Tensor:
        """[B, 81, h, w], [B, C, h, w], [B, 2, h, w] or None -> flow [B, 2, 2h, 2w] in pixels of 2h x 2w."""
        parts = [cost, features] if prev_flow is None else [cost, features, prev_flow]
        x = torch.cat(parts, dim=1)
        for layer in self.dense:
            x = torch.cat([F.relu(layer(x), inplace=True), x], dim=1)
        flow = F.leaky_relu(self.head(x), LEAKY_SLOPE)
        # Doubling includes the bias: flow values are in pixels of the finer grid.
        return 2.0 * self.upsample(flow)
