"""Time-centred global-shutter image decoder: two stream branches and a fused branch."""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn

from rsfix.model.blocks import ImageHead, UpConv, res_stage

STREAM_OUT = 6  # channels each branch hands to the next level: up-conv (3) + deconv'd image (3)


@dataclass
class DecoderOutput:
    """GS images at this level, each [B, 3, h, w] (not clamped), and the inputs of the next level."""

    fused: torch.Tensor
    stream1: torch.Tensor
    stream2: torch.Tensor
    carry: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None  # (stream1, stream2, fused), each [B, 6, 2h, 2w]


class GSDecoder(nn.Module):
    """One decoder level (1/8, 1/4 or 1/2).

    The two stream branches share one 3 x ResBlock stage and one image head:
    ``x_t = res(cat(f_t, prev_t))``, ``im_t = head(x_t)``. The fused branch sees both
    streams: ``x_m = res_m(cat(im_1, im_2, f_1, f_2, prev_m))``, ``im_m = head_m(x_m)``.
    Each branch then passes ``cat(upconv(x), deconv(im))`` to the next level; the last
    level (``last=True``) has no next level and builds no up-convs.

    Args:
        feat_ch: channels of one stream's warped features (96, 64, 32).
        first: True at 1/8, where there is no previous level.
        last: True at 1/2.
    """

    def __init__(self, feat_ch: int, first: bool, last: bool) -> None:
        super().__init__()
        prev = 0 if first else STREAM_OUT
        stream_ch = feat_ch + prev
        fused_ch = 3 + 3 + 2 * feat_ch + prev
        self.stream_res = res_stage(stream_ch)
        self.stream_head = ImageHead(stream_ch)
        self.fused_res = res_stage(fused_ch)
        self.fused_head = ImageHead(fused_ch)
        self.last = last
        if not last:
            # Branch order (stream 1, stream 2, fused); each branch has its own.
            self.upconv = nn.ModuleList([UpConv(stream_ch), UpConv(stream_ch), UpConv(fused_ch)])
            self.deconv = nn.ModuleList(nn.ConvTranspose2d(3, 3, 4, stride=2, padding=1) for _ in range(3))

    def forward(
        self,
        f1: torch.Tensor,
        f2: torch.Tensor,
        prev: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None,
    ) -> DecoderOutput:
        """f1, f2: [B, C, h, w] features of each stream forward-warped to GS time."""
        b = f1.shape[0]
        # The stream branches share their weights: run them as one batch (half the calls,
        # larger convolutions). Batch slices are contiguous in NCHW and channels_last alike.
        both = (
            torch.cat([f1, f2], 0)
            if prev is None
            else torch.cat([torch.cat([f1, prev[0]], 1), torch.cat([f2, prev[1]], 1)], 0)
        )
        x12 = self.stream_res(both)
        im12 = self.stream_head(x12)
        (x1, x2), (im1, im2) = x12.split(b), im12.split(b)
        fused_in = [im1, im2, f1, f2] if prev is None else [im1, im2, f1, f2, prev[2]]
        xm = self.fused_res(torch.cat(fused_in, 1))
        imm = self.fused_head(xm)
        carry = None
        if not self.last:
            carry = tuple(
                torch.cat([up(x), de(im)], 1)
                for up, de, x, im in zip(self.upconv, self.deconv, (x1, x2, xm), (im1, im2, imm))
            )
        return DecoderOutput(fused=imm, stream1=im1, stream2=im2, carry=carry)
