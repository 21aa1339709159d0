"""The feature pyramid that both frames share."""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from rsfix.model.blocks import conv, res_stage

# Output channels of stage e (full resolution) and stages 0..3 (1/2 .. 1/16).
PYRAMID_CHANNELS = (16, 32, 64, 96, 128)


class EncoderStage(nn.Module):
    """conv(k, stride) + ReLU, then 3 x ResBlock."""

    def __init__(self, in_ch: int, out_ch: int, kernel: int, stride: int) -> None:
        super().__init__()
        self.conv = conv(in_ch, out_ch, kernel, stride)
        self.res = res_stage(out_ch)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.res(F.relu(self.conv(x), inplace=True))


class FeaturePyramid(nn.Module):
    """RGB [B, 3, H, W] in [0, 1] -> features at 1/2, 1/4, 1/8, 1/16 (32, 64, 96, 128 channels).

    H and W must be multiples of 16. The full-resolution stem (16 channels) is transitional:
    its output feeds stage 0 only.
    """

    def __init__(self) -> None:
        super().__init__()
        c = PYRAMID_CHANNELS
        self.stem = EncoderStage(3, c[0], kernel=7, stride=1)
        self.levels = nn.ModuleList(EncoderStage(c[i], c[i + 1], kernel=3, stride=2) for i in range(4))

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        x = self.stem(image)
        feats = []
        for stage in self.levels:
            x = stage(x)
            feats.append(x)
        return feats
