"""SUNet's training objective (paper and authors' code) plus optional flow supervision.

Total = 10 L_r + 1 L_p + 5 L_c + 0.1 L_s (+ w_flow L_flow, rsfix's addition).

Interpretation of the reference (docs/training.md, "Loss"):

- The GT pyramid is made by repeated 2x2 average pooling: 1/2, 1/4, 1/8.
- L_r (reconstruction, fused image): masked L1 at 1/2, 1/4, 1/8 (mask = stream-1 warp
  coverage of that scale), plus the unmasked L1 of the full-resolution image. The authors'
  code weights the full-resolution term 20 where the reduced scales get 10, so we add it to
  the weighted sum with weight ``full_res`` (20) *instead of* ``recon`` (10):
  ``10 * sum_s L1_masked(s) + 20 * L1_full``.
- L_p: L1 between VGG19 ``features[:15]`` (conv3_3 before ReLU) of the fused image and of
  GT, at the full resolution and the three reduced scales, no input normalisation.
- L_c: masked L1 of each stream's own image at each reduced scale (mask = its own coverage).
- L_s: for each of the six upsampled flows, mean(dx^2) + mean(dy^2) of forward differences.

A masked L1 is ``sum(|a - b| * m) / (C * sum(m) + eps)``: the mean over covered pixels.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from rsfix.model import SUNetOutput

EPS = 1e-6
SCALES = (2, 4, 8)  # the reduced scales of SUNetOutput.images / flows / masks, in order


@dataclass(frozen=True)
class LossWeights:
    """Weights of the loss terms; the defaults are the paper's (flow supervision off)."""

    recon: float = 10.0
    full_res: float = 20.0
    perceptual: float = 1.0
    consistency: float = 5.0
    smooth: float = 0.1
    flow: float = 0.0


def gt_pyramid(gt: torch.Tensor, levels: int = 3) -> list[torch.Tensor]:
    """[B, C, H, W] -> [gt/2, gt/4, gt/8] by repeated 2x2 average pooling."""
    out, x = [], gt
    for _ in range(levels):
        x = F.avg_pool2d(x, 2)
        out.append(x)
    return out


def masked_l1(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """Mean |pred - target| over the pixels where ``mask`` ([B, 1, h, w], {0, 1}) is 1; scalar."""
    diff = (pred.float() - target.float()).abs()
    if mask is None:
        return diff.mean()
    m = mask.float().expand_as(diff)
    return (diff * m).sum() / (m.sum() + EPS)


def smoothness(flow: torch.Tensor) -> torch.Tensor:
    """Mean squared forward differences of a [B, 2, h, w] flow along x plus along y; scalar."""
    f = flow.float()
    dx = f[..., :, 1:] - f[..., :, :-1]
    dy = f[..., 1:, :] - f[..., :-1, :]
    return dx.pow(2).mean() + dy.pow(2).mean()


def downsample_flow(flow: torch.Tensor, valid: torch.Tensor, factor: int) -> tuple[torch.Tensor, torch.Tensor]:
    """GT flow at 1/factor: [B, 2, H, W] px, valid [B, 1, H, W] -> ([B, 2, H/f, W/f] px of that scale, weight).

    The flow is averaged over the valid pixels of each factor x factor cell (invalid pixels
    carry no meaningful displacement) and divided by ``factor`` (pixels of the coarse grid).
    The weight is 1 where at least half of the cell is valid, else 0.
    """
    v = valid.float()
    cover = F.avg_pool2d(v, factor)
    mean = F.avg_pool2d(flow.float() * v, factor) / cover.clamp_min(EPS)
    return mean / factor, (cover >= 0.5).float()


def flow_epe(pred: torch.Tensor, gt: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Mean end-point error sqrt(dx^2 + dy^2) in pixels over weight-1 pixels; [B,2,h,w] x2, [B,1,h,w]."""
    err = (pred.float() - gt).pow(2).sum(1, keepdim=True).add(EPS * EPS).sqrt()
    return (err * weight).sum() / (weight.sum() + EPS)


def flow_supervision(
    out: SUNetOutput, flow: torch.Tensor, flow_valid: torch.Tensor, zero: bool = False
) -> torch.Tensor:
    """Mean EPE of SUNet's six upsampled flows against the GT flows pooled to their scales.

    Args:
        out: the network output; ``out.flows[i][t]`` is stream t's flow at 1/SCALES[i], [B, 2, h, w].
        flow: [B, 2 (stream), 2 (x, y), H, W] GT undistortion flows in full-resolution pixels.
        flow_valid: [B, 2, 1, H, W] 1 where the GT flow is valid.

    Why the upsampled flows: the flow head's LeakyReLU(0.1) acts *before* the linear
    transposed-conv upsampling, whose output can take any value, so the returned flows are
    unconstrained pixel displacements and can be compared to GT directly.

    With ``zero=True`` the same EPE of all-zero flows (no gradient): the reference level that
    shows whether the network's flows carry information (EPE below it) or have collapsed.
    """
    terms = []
    for (f1, f2), s in zip(out.flows, SCALES):
        for t, pred in enumerate((f1, f2)):
            gt, w = downsample_flow(flow[:, t], flow_valid[:, t], s)
            terms.append(flow_epe(torch.zeros_like(pred) if zero else pred, gt, w))
    return torch.stack(terms).mean()


def sunet_loss(
    out: SUNetOutput,
    gt: torch.Tensor,
    weights: LossWeights = LossWeights(),
    perceptual: nn.Module | None = None,
    flow: torch.Tensor | None = None,
    flow_valid: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """All loss terms for one batch.

    Args:
        out: SUNet output for the batch.
        gt: [B, 3, H, W] RGB [0, 1] global-shutter target.
        weights: term weights; ``weights.flow`` > 0 needs ``flow`` and ``flow_valid``.
        perceptual: a module mapping [B, 3, h, w] images to features (VGG19 conv3_3), or None
            for L_p = 0.
        flow, flow_valid: [B, 2, 2, H, W] and [B, 2, 1, H, W] GT flows (see flow_supervision).

    Returns:
        dict of scalar tensors: ``recon``, ``perceptual``, ``consistency``, ``smooth``,
        ``flow`` (unweighted terms), ``flow_zero`` (EPE of zero flows, a reference, no
        gradient) and ``total`` (the weighted sum that is optimised).
    """
    pyr = gt_pyramid(gt)
    zero = gt.new_zeros(())
    recon_reduced = zero
    consistency = zero
    for (fused, im1, im2), (m1, m2), g in zip(out.images, out.masks, pyr):
        recon_reduced = recon_reduced + masked_l1(fused, g, m1)
        consistency = consistency + masked_l1(im1, g, m1) + masked_l1(im2, g, m2)
    recon_full = masked_l1(out.image, gt)
    smooth = sum((smoothness(f) for pair in out.flows for f in pair), zero)

    lp = zero
    if perceptual is not None:
        preds = [out.image] + [level[0] for level in out.images]
        for p, g in zip(preds, [gt] + pyr):
            with torch.no_grad():
                fg = perceptual(g)
            lp = lp + masked_l1(perceptual(p), fg)

    lf = lf_zero = zero
    if weights.flow > 0 and (flow is None or flow_valid is None):
        raise ValueError("flow supervision needs ground-truth flows (samples without 'flow')")
    if flow is not None and flow_valid is not None:
        # Measured whenever GT flows exist, so that paper-loss runs log their flow error too
        # (without a gradient: it is then a diagnostic, not part of the objective).
        with torch.set_grad_enabled(weights.flow > 0 and torch.is_grad_enabled()):
            lf = flow_supervision(out, flow, flow_valid)
        with torch.no_grad():
            lf_zero = flow_supervision(out, flow, flow_valid, zero=True)

    total = (
        weights.recon * recon_reduced
        + weights.full_res * recon_full
        + weights.perceptual * lp
        + weights.consistency * consistency
        + weights.smooth * smooth
        + weights.flow * lf
    )
    recon = recon_reduced + recon_full
    return {
        "total": total,
        "recon": recon,
        "recon_full": recon_full,
        "perceptual": lp,
        "consistency": consistency,
        "smooth": smooth,
        "flow": lf,
        "flow_zero": lf_zero,
    }


# VGG19 ``features`` up to conv3_3 (index 14), with torchvision's layer indices so that a
# torchvision ``vgg19`` state_dict (keys ``features.N.weight``) loads unchanged.
_VGG19_CONV3_3 = (64, 64, "M", 128, 128, "M", 256, 256, 256)
VGG19_WEIGHTS_ENV = "RSFIX_VGG19"


class VGG19Conv33(nn.Module):
    """VGG19 ``features[:15]``: RGB [B, 3, h, w] in [0, 1] -> conv3_3 features before ReLU [B, 256, h/4, w/4].

    No input normalisation (as in the authors' code). Parameters are frozen.
    """

    def __init__(self) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        ch = 3
        for v in _VGG19_CONV3_3:
            if v == "M":
                layers.append(nn.MaxPool2d(2, 2))
            else:
                layers += [nn.Conv2d(ch, int(v), 3, padding=1), nn.ReLU(inplace=False)]
                ch = int(v)
        self.features = nn.Sequential(*layers[:15])  # drop the ReLU after conv3_3
        self.requires_grad_(False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.features(x)


def load_vgg19_conv33(path: str) -> VGG19Conv33:
    """Build VGG19Conv33 from a LOCAL torchvision-format vgg19 state_dict file (never downloads).

    Extra keys (deeper ``features.*``, ``classifier.*``) are ignored; a missing or mis-shaped
    tensor raises ValueError with a one-line reason.
    """
    net = VGG19Conv33()
    try:
        sd = torch.load(path, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, EOFError, pickle.UnpicklingError) as e:
        raise ValueError(f"{path}: cannot read VGG19 weights ({str(e).splitlines()[0][:120]})") from None
    if not isinstance(sd, dict):
        raise ValueError(f"{path}: not a VGG19 state_dict")
    own = net.state_dict()
    picked = {k: v for k, v in sd.items() if k in own}
    missing = sorted(set(own) - set(picked))
    if missing:
        raise ValueError(f"{path}: not a torchvision VGG19 state_dict (missing {', '.join(missing[:3])})")
    bad = [k for k in own if tuple(picked[k].shape) != tuple(own[k].shape)]
    if bad:
        raise ValueError(f"{path}: wrong VGG19 tensor shapes ({', '.join(bad[:3])})")
    net.load_state_dict({k: v.float() for k, v in picked.items()})
    return net.eval()
