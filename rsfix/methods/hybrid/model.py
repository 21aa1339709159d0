"""The refinement network of ``--method hybrid`` and the differentiable step that applies it.

The flow method (:mod:`rsfix.methods.flow.method`) warps both RS frames to the target time
with a constant-velocity model and blends them. :class:`HybridNet` looks at its products
and predicts, per target pixel, (a) a small correction of each frame's backward warp (the
constant-velocity model cannot follow rotation jitter within a frame), (b) a change of the
blend weight and (c) a colour residual. :func:`refine` applies them so that an all-zero
network output reproduces the flow method's image exactly:

    out = fused + blend(a', W'_prev, W'_cur) - blend(a, W_prev, W_cur) + residual

where W_k samples RS frame k at the flow method's source coordinates, W'_k at those
coordinates plus the predicted correction, a is the flow method's weight of ``prev`` and
a' = sigmoid(logit(a) + l). The two blends use the same sampler, so they cancel exactly
when the corrections are zero and the inpainting of ``fused`` is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

IN_CHANNELS = 17
OUT_CHANNELS = 8  # delta prev (2), delta cur (2), blend logit (1), residual RGB (3)
FLOW_SCALE = 4.0  # pixels per unit of network output for the warp corrections
DISP_SCALE = 16.0  # pixels per unit of the displacement-magnitude features
WEIGHT_SCALE = 0.05  # the flow method's weights are at most 1 / TIME_EPS = 20
A_EPS = 1e-4
MULTIPLE = 8  # three stride-2 levels


@dataclass
class HybridInputs:
    """The flow method's products on a target-time crop, batched (all float32).

    Attributes:
        frames: [B, 2, 3, Hf, Wf] the two full RS frames (prev, cur), RGB [0, 1].
        coords: [B, 2, 2, H, W] per frame the absolute source coordinates (x, y) in that
            full frame, pixel centres at integers, of each target pixel of the crop.
        warped: [B, 2, 3, H, W] the flow method's warped frames, RGB [0, 1].
        weights: [B, 2, H, W] the flow method's fusion weights (>= 0).
        fused: [B, 3, H, W] the flow method's image, RGB [0, 1].
        holes: [B, 1, H, W] 1 where neither frame sees the target pixel, else 0.
        rows: [B, 1, H, W] target row / full frame height, in [0, 1] (RS time of the row).
    """

    frames: torch.Tensor
    coords: torch.Tensor
    warped: torch.Tensor
    weights: torch.Tensor
    fused: torch.Tensor
    holes: torch.Tensor
    rows: torch.Tensor


def _conv(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1), nn.LeakyReLU(0.1, inplace=True))


class HybridNet(nn.Module):
    """A small U-Net: [B, 17, H, W] features -> [B, 8, H, W] raw outputs (H, W multiples of 8).

    The last convolution starts at zero, so an untrained network leaves the flow method's
    image unchanged (see :func:`refine`).
    """

    def __init__(self, widths: tuple[int, int, int, int] = (24, 32, 48, 64)) -> None:
        super().__init__()
        c0, c1, c2, c3 = widths
        self.enc0 = nn.Sequential(_conv(IN_CHANNELS, c0), _conv(c0, c0))
        self.enc1 = nn.Sequential(_conv(c0, c1, 2), _conv(c1, c1))
        self.enc2 = nn.Sequential(_conv(c1, c2, 2), _conv(c2, c2))
        self.enc3 = nn.Sequential(_conv(c2, c3, 2), _conv(c3, c3))
        self.dec2 = nn.Sequential(_conv(c3 + c2, c2), _conv(c2, c2))
        self.dec1 = nn.Sequential(_conv(c2 + c1, c1), _conv(c1, c1))
        self.dec0 = nn.Sequential(_conv(c1 + c0, c0), _conv(c0, c0))
        self.head = nn.Conv2d(c0, OUT_CHANNELS, 3, 1, 1)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e0 = self.enc0(x)
        e1 = self.enc1(e0)
        e2 = self.enc2(e1)
        e3 = self.enc3(e2)
        up = lambda t, ref: F.interpolate(t, size=ref.shape[-2:], mode="bilinear", align_corners=False)  # noqa: E731
        d2 = self.dec2(torch.cat([up(e3, e2), e2], 1))
        d1 = self.dec1(torch.cat([up(d2, e1), e1], 1))
        d0 = self.dec0(torch.cat([up(d1, e0), e0], 1))
        return self.head(d0)


def _prev_weight(weights: torch.Tensor) -> torch.Tensor:
    """[B, 2, H, W] fusion weights -> [B, 1, H, W] share of prev, clamped into (0, 1)."""
    a = weights[:, :1] / (weights[:, :1] + weights[:, 1:]).clamp_min(1e-12)
    return a.clamp(A_EPS, 1.0 - A_EPS)


def features(inp: HybridInputs) -> torch.Tensor:
    """[B, 17, H, W] network input: warped frames, fused image, blend share, weights, holes,
    warp disagreement, backward displacement magnitudes, row time."""
    b, _, _, h, w = inp.warped.shape
    ys, xs = torch.meshgrid(
        torch.arange(h, dtype=inp.coords.dtype, device=inp.coords.device),
        torch.arange(w, dtype=inp.coords.dtype, device=inp.coords.device),
        indexing="ij",
    )
    # Displacement relative to the crop's own pixel grid only matters up to the crop offset,
    # which cancels in magnitude differences; use coords minus their per-crop mean instead.
    rel = inp.coords - inp.coords.mean(dim=(-2, -1), keepdim=True)
    grid = torch.stack([xs - xs.mean(), ys - ys.mean()])
    disp = (rel - grid).norm(dim=2) / DISP_SCALE  # [B, 2, H, W]
    diff = (inp.warped[:, 0] - inp.warped[:, 1]).abs().mean(1, keepdim=True)
    return torch.cat(
        [
            inp.warped[:, 0],
            inp.warped[:, 1],
            inp.fused,
            _prev_weight(inp.weights),
            (inp.weights * WEIGHT_SCALE).clamp(0, 1),
            inp.holes,
            diff,
            disp,
            inp.rows,
        ],
        1,
    )


def _sample(frames: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
    """Bilinear samples [B, 3, H, W] of frames [B, 3, Hf, Wf] at absolute coords [B, 2, H, W]
    (x, y; pixel centres at integers, hence align_corners=True; border replicated like the
    flow method's cv2.remap)."""
    hf, wf = frames.shape[-2:]
    gx = coords[:, 0] * (2.0 / max(wf - 1, 1)) - 1.0
    gy = coords[:, 1] * (2.0 / max(hf - 1, 1)) - 1.0
    return F.grid_sample(frames, torch.stack([gx, gy], -1), mode="bilinear", padding_mode="border", align_corners=True)


def refine(net: HybridNet, inp: HybridInputs, autocast_bf16: bool = False) -> torch.Tensor:
    """The hybrid image [B, 3, H, W] RGB (unclamped; clamp to [0, 1] for display) for a batch.

    H and W of the crop need not be multiples of 8: the features are replicate-padded for
    the network and its output cropped back.
    """
    x = features(inp)
    h, w = x.shape[-2:]
    ph, pw = (-h) % MULTIPLE, (-w) % MULTIPLE
    if ph or pw:
        x = F.pad(x, (0, pw, 0, ph), mode="replicate")
    with torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=autocast_bf16):
        raw = net(x)
    raw = raw.float()[..., :h, :w]
    d_prev, d_cur, logit, residual = raw[:, 0:2], raw[:, 2:4], raw[:, 4:5], raw[:, 5:8]
    a = _prev_weight(inp.weights)
    z = torch.logit(a)
    base_a = torch.sigmoid(z)
    new_a = torch.sigmoid(z + logit)
    f_prev, f_cur = inp.frames[:, 0], inp.frames[:, 1]
    c_prev, c_cur = inp.coords[:, 0], inp.coords[:, 1]
    base = base_a * _sample(f_prev, c_prev) + (1 - base_a) * _sample(f_cur, c_cur)
    new = new_a * _sample(f_prev, c_prev + FLOW_SCALE * d_prev) + (1 - new_a) * _sample(
        f_cur, c_cur + FLOW_SCALE * d_cur
    )
    return inp.fused + (new - base) + residual
