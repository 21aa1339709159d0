"""Layers shared by SUNet's encoder, flow estimators and decoders (no BatchNorm anywhere)."""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

LEAKY_SLOPE = 0.1


def conv(in_ch: int, out_ch: int, kernel: int = 3, stride: int = 1) -> nn.Conv2d:
    """Conv2d with 'same' padding (k - 1) // 2 and a bias."""
    return nn.Conv2d(in_ch, out_ch, kernel, stride=stride, padding=(kernel - 1) // 2, bias=True)


class ResBlock(nn.Module):
    """x + conv3x3(ReLU(conv3x3(x))): [B, C, H, W] -> [B, C, H, W], no activation after the sum."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv1 = conv(channels, channels)
        self.conv2 = conv(channels, channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # In place on fresh conv outputs (neither is needed by a backward pass): saves two
        # full-size allocations per block, which matter on CPU at bfloat16 speed.
        return self.conv2(F.relu(self.conv1(x), inplace=True)).add_(x)


def res_stage(channels: int, blocks: int = 3) -> nn.Sequential:
    """The '3 x ResBlock' stage used throughout SUNet."""
    return nn.Sequential(*[ResBlock(channels) for _ in range(blocks)])


class ImageHead(nn.Module):
    """Conv2d(C, 3, 3) then LeakyReLU(0.1): features [B, C, H, W] -> image [B, 3, H, W]."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv = conv(channels, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.leaky_relu(self.conv(x), LEAKY_SLOPE)


class UpConv(nn.Module):
    """Bilinear x2 (align_corners=False) then conv3x3 to 3 channels: [B, C, H, W] -> [B, 3, 2H, 2W]."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv = conv(channels, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False))


def init_weights(module: nn.Module) -> None:
    """The authors' initialisation: xavier-uniform convs, xavier-normal in ResBlocks and
    image heads, zero biases (transposed convs keep PyTorch's default)."""
    for m in module.modules():
        normal = isinstance(m, (ResBlock, ImageHead))
        for sub in m.children():
            if isinstance(sub, nn.Conv2d) and not isinstance(sub, nn.ConvTranspose2d):
                (nn.init.xavier_normal_ if normal else nn.init.xavier_uniform_)(sub.weight)
                nn.init.zeros_(sub.bias)
