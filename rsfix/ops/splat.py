"""Gaussian forward splatting (the forward warp of DSUN and SUNet) in pure PyTorch."""

from __future__ import annotations

import torch

RADIUS = 2
SIGMA2 = 0.5
EPS = 1e-8


def window_start(q: torch.Tensor) -> torch.Tensor:
    """First candidate target index ``int(q - r + 0.5)`` (truncated toward zero) for finite q, as float."""
    return torch.trunc(q - RADIUS + 0.5)


def window_candidates(q: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The splat window along one axis: (qs, lo, cand, valid).

    ``qs`` [N] is q with non-finite values replaced by 0; ``lo`` [N] the window start
    ``int(q - r + 0.5)`` (float); ``cand`` [5, N] the candidates lo .. lo + 4; ``valid``
    [5, N] where a candidate lies in the window ``.. int(q + r + 0.5)``, in [0, size - 1],
    and q is finite. Starting at the truncated lower bound always covers the window: for
    negative q truncation rounds up, so the window can hold index 0 even when floor would not.
    """
    finite = torch.isfinite(q)
    qs = torch.where(finite, q, torch.zeros_like(q))
    lo = window_start(qs)
    hi = torch.trunc(qs + RADIUS + 0.5)
    cand = lo.unsqueeze(0) + torch.arange(2 * RADIUS + 1, device=q.device, dtype=q.dtype).unsqueeze(1)
    valid = (cand <= hi) & (cand >= 0) & (cand <= size - 1) & finite
    return qs, lo, cand, valid


def axis_taps(q: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Candidate target indices along one axis for every source position.

    Args:
        q: [N] float32 target positions (source coordinate + flow).
        size: length of the axis.

    Returns:
        idx [5, N] int64 (clamped into range), valid [5, N] bool, dist2 [5, N] float32
        (the window of :func:`window_candidates`).
    """
    qs, _, cand, valid = window_candidates(q, size)
    return cand.clamp(0, size - 1).long(), valid, (qs.unsqueeze(0) - cand) ** 2


def forward_splat(values: torch.Tensor, flow: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Forward-warp ``values`` along ``flow`` with a 5x5 Gaussian splat.

    Each source pixel p = (x, y) is sent to q = p + flow(p) and adds ``w * value`` to every
    target pixel i of its window (radius 2 per axis, truncated bounds, clipped to the image:
    targets outside are dropped), with ``w = exp(-0.5 * |q - i|^2 / sigma^2)``,
    sigma^2 = 0.5. Output = sum(w * value) / (sum(w) + 1e-8): pixels no window touches are 0.

    Positions and accumulation are float32 whatever the input dtype; differentiable with
    respect to ``values`` and ``flow`` (the window bounds themselves are piecewise constant).

    Args:
        values: [B, C, H, W] source features or image.
        flow: [B, 2, H, W] displacement in pixels; channel 0 is x (along W), 1 is y.

    Returns:
        warped [B, C, H, W] in ``values.dtype`` and coverage mask [B, 1, H, W]
        (1.0 where any window touched the pixel, else 0.0; no gradient).
    """
    if values.dim() != 4 or flow.dim() != 4 or flow.shape[1] != 2:
        raise ValueError(
            (
                f"forward_splat needs values [B, C, H, W] and flow [B, 2, H, W], got {tuple(values.shape)} and "
                f"{tuple(flow.shape)}"
            )
        )
    b, c, h, w = values.shape
    if flow.shape[0] != b or flow.shape[2:] != values.shape[2:]:
        raise ValueError(f"flow {tuple(flow.shape)} does not match values {tuple(values.shape)}")
    dev = values.device
    flow = flow.float()
    ys, xs = torch.meshgrid(
        torch.arange(h, device=dev, dtype=torch.float32),
        torch.arange(w, device=dev, dtype=torch.float32),
        indexing="ij",
    )
    qx = (xs.unsqueeze(0) + flow[:, 0]).reshape(-1)  # [B*H*W]
    qy = (ys.unsqueeze(0) + flow[:, 1]).reshape(-1)
    ix, vx, dx2 = axis_taps(qx, w)
    iy, vy, dy2 = axis_taps(qy, h)
    base = (torch.arange(b, device=dev) * (h * w)).repeat_interleave(h * w)  # [B*H*W]

    n = b * h * w
    # Channel-major [C + 1, N]: the scatter then walks one channel's plane at a time, which
    # stays in cache, instead of touching every channel of each scattered row. The weight
    # sum rides along as an extra row of ones, so each tap is one index_add.
    src = values.float().transpose(0, 1).reshape(c, n)
    src = torch.cat([src, src.new_ones(1, n)], dim=0)  # [C + 1, N]
    acc = src.new_zeros((c + 1, n))
    # The Gaussian is separable: exp(-(dx^2 + dy^2) / 2s^2) = exp(-dx^2 / 2s^2) * exp(-dy^2 / 2s^2),
    # so 10 exps per source pixel instead of 25; invalid taps get weight 0.
    wx = torch.exp(dx2 * (-0.5 / SIGMA2)) * vx  # [5, N]
    wy = torch.exp(dy2 * (-0.5 / SIGMA2)) * vy
    rows = base + iy * w  # [5, N] flat index of each candidate row's column 0
    for ky in range(2 * RADIUS + 1):
        for kx in range(2 * RADIUS + 1):
            wgt = wy[ky] * wx[kx]
            # In place: an out-of-place index_add copies the whole accumulator per tap.
            acc.index_add_(1, rows[ky] + ix[kx], src * wgt)
    num, den = acc[:c], acc[c]
    out = (num / (den + EPS)).reshape(c, b, h, w).transpose(0, 1)
    # Hand back the caller's memory format (channels_last stays channels_last for the convs).
    channels_last = values.is_contiguous(memory_format=torch.channels_last) and not values.is_contiguous()
    out = out.to(values.dtype, memory_format=torch.channels_last if channels_last else torch.contiguous_format)
    # Every valid tap weighs at least exp(-12.5) > 0 in float32, so den > 0 <=> touched.
    mask = (den > 0).reshape(b, 1, h, w).to(values.dtype).detach()
    return out, mask
