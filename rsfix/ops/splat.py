"""Gaussian forward splatting (the forward warp of DSUN and SUNet) in pure PyTorch."""
from __future__ import annotations

import torch

RADIUS = 2
SIGMA2 = 0.5
EPS = 1e-8


def _axis_taps(q: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Candidate target indices along one axis for every source position.

    Args:
        q: [N] float32 target positions (source coordinate + flow).
        size: length of the axis.

    Returns:
        idx [5, N] int64 (clamped into range), valid [5, N] bool, dist2 [5, N] float32.
        The window is ``int(q - r + 0.5) .. int(q + r + 0.5)`` inclusive with ``int``
        truncating toward zero, intersected with ``[0, size - 1]``. Starting the five
        candidates at the truncated lower bound always covers that window: for negative q
        truncation rounds up, so the window can hold column 0 even when floor would not.
    """
    finite = torch.isfinite(q)
    qs = torch.where(finite, q, torch.zeros_like(q))
    lo = torch.trunc(qs - RADIUS + 0.5)
    hi = torch.trunc(qs + RADIUS + 0.5)
    k = torch.arange(2 * RADIUS + 1, device=q.device, dtype=q.dtype).unsqueeze(1)
    cand = lo.unsqueeze(0) + k
    valid = (cand <= hi) & (cand >= 0) & (cand <= size - 1) & finite
    dist2 = (qs.unsqueeze(0) - cand) ** 2
    return cand.clamp(0, size - 1).long(), valid, dist2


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
        raise ValueError(f"forward_splat needs values [B, C, H, W] and flow [B, 2, H, W], got {tuple(values.shape)} and {tuple(flow.shape)}")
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
    ix, vx, dx2 = _axis_taps(qx, w)
    iy, vy, dy2 = _axis_taps(qy, h)
    base = (torch.arange(b, device=dev) * (h * w)).repeat_interleave(h * w)  # [B*H*W]

    src = values.float().permute(0, 2, 3, 1).reshape(b * h * w, c)
    num = values.new_zeros((b * h * w, c), dtype=torch.float32)
    den = values.new_zeros((b * h * w,), dtype=torch.float32)
    for ky in range(2 * RADIUS + 1):
        for kx in range(2 * RADIUS + 1):
            valid = vy[ky] & vx[kx]
            wgt = torch.exp(-(dx2[kx] + dy2[ky]) * (0.5 / SIGMA2)) * valid
            idx = base + iy[ky] * w + ix[kx]
            num = num.index_add(0, idx, src * wgt.unsqueeze(1))
            den = den.index_add(0, idx, wgt)
    out = num / (den + EPS).unsqueeze(1)
    out = out.reshape(b, h, w, c).permute(0, 3, 1, 2).to(values.dtype)
    # Every valid tap weighs at least exp(-12.5) > 0 in float32, so den > 0 <=> touched.
    mask = (den > 0).reshape(b, 1, h, w).to(values.dtype).detach()
    return out, mask
