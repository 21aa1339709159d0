"""Inference-speed variants of SUNet's cost volume (same maths as :mod:`rsfix.ops.correlation`).

Written for channels-last bfloat16 on CPUs with AMX, where matrix products are ~10x faster
than element-wise loops: the 81 shifted products of the reference become 9 batched matrix
products (one per vertical displacement), and the reverse-direction cost volume is read off
the forward one instead of being computed again.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from rsfix.ops.splat import EPS, RADIUS, SIGMA2, window_candidates


def cost_volume_banded(f1: torch.Tensor, f2: torch.Tensor, max_displacement: int = 4) -> torch.Tensor:
    """Same values as :func:`rsfix.ops.cost_volume` (up to rounding), as banded matrix products.

    For each vertical displacement dy, row y of ``f1`` ([W, C]) times row y + dy of the
    zero-padded ``f2`` ([W + 2d, C]) transposed gives all products of the row,
    ``G[x, x'] = f1[y, x] . f2p[y + dy, x']``; displacement dx sits on the diagonal
    x' = x + d + dx, which an ``as_strided`` view (row stride W + 2d + 1) reads without a copy.
    The wasted off-band products are cheap next to the memory traffic they replace.

    Args:
        f1, f2: [B, C, H, W], one shape, any memory format (channels_last avoids a copy).
        max_displacement: d.

    Returns:
        [B, (2d+1)^2, H, W] in ``f1.dtype``, channels_last memory format.
    """
    if f1.shape != f2.shape or f1.dim() != 4:
        raise ValueError(
            f"cost_volume needs two [B, C, H, W] tensors of one shape, got {tuple(f1.shape)} and {tuple(f2.shape)}"
        )
    d = max_displacement
    k = 2 * d + 1
    b, c, h, w = f1.shape
    # Made NHWC-contiguous once here; otherwise every one of the 9 products copies them.
    a = f1.permute(0, 2, 3, 1).contiguous()  # [B, H, W, C]
    p = F.pad(f2, (d, d, d, d)).permute(0, 2, 3, 1).contiguous()  # [B, H + 2d, W + 2d, C]
    out = torch.empty((b, h, w, k, k), dtype=f1.dtype, device=f1.device)
    for dy in range(k):
        g = torch.matmul(a, p[:, dy : dy + h].transpose(-1, -2))  # [B, H, W, W + 2d]
        s = g.stride()
        out[:, :, :, dy] = g.as_strided((b, h, w, k), (s[0], s[1], s[2] + 1, s[3]), g.storage_offset())
    out = out.reshape(b, h, w, k * k).mul_(1.0 / c)  # mean over channels
    return out.permute(0, 3, 1, 2)


def reverse_cost_volume(cost: torch.Tensor, max_displacement: int = 4) -> torch.Tensor:
    """cost_volume(f2, f1) from cost = cost_volume(f1, f2), exactly (no arithmetic).

    ``rev[y, x, (dy, dx)] = f2[y, x] . f1[y + dy, x + dx] = cost[y + dy, x + dx, (-dy, -dx)]``,
    zero where (y + dy, x + dx) leaves the image. On the zero-padded, channel-flipped volume
    that is one strided view: moving dy by one moves the row by one and the flipped channel
    by 2d+1, so its stride is row stride + (2d+1); likewise dx: column stride + 1.

    Args:
        cost: [B, (2d+1)^2, H, W] (any memory format); any element-wise function that
            keeps 0 at 0 (e.g. LeakyReLU) may already be applied.

    Returns:
        [B, (2d+1)^2, H, W] channels_last.
    """
    d = max_displacement
    k = 2 * d + 1
    b, n, h, w = cost.shape
    if n != k * k:
        raise ValueError(f"cost volume has {n} channels, expected {k * k} for max_displacement {d}")
    flipped = F.pad(cost.permute(0, 2, 3, 1).flip(-1), (0, 0, d, d, d, d)).contiguous()  # [B, H+2d, W+2d, k*k]
    sb, sh, sw, _ = flipped.stride()
    rev = flipped.as_strided((b, h, w, k, k), (sb, sh, sw, sh + k, sw + 1)).reshape(b, h, w, k * k)
    return rev.permute(0, 3, 1, 2)


def cost_pair_fast(
    a: torch.Tensor, c: torch.Tensor, max_displacement: int, negative_slope: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """(LeakyReLU(cost_volume(a, c)), LeakyReLU(cost_volume(c, a))) with one banded product.

    Same contract as :func:`rsfix.model.sunet.cost_pair_reference` (SUNet's slope is 0.1; the
    reverse volume is a permutation of the forward one, so one activation serves both).
    """
    fwd = F.leaky_relu(cost_volume_banded(a, c, max_displacement), negative_slope)
    return fwd, reverse_cost_volume(fwd, max_displacement)


# ----------------------------------------------------------------------------- forward splat
SPLAT_TILE = 8  # source tile side: an 8x8 tile's windows cover a 12x12 output tile
SPLAT_TILE_CAPACITY = 1.5  # sources per tile handled by the matrix product, in units of T*T
SPLAT_CHUNK_BYTES = 4 << 20  # left-matrix buffer per chunk of tiles


def _itemsize(dtype: torch.dtype) -> int:
    """Bytes per element of ``dtype``."""
    return torch.empty((), dtype=dtype).element_size()


def _tile_overlap_add(tiles: torch.Tensor, b: int, nty: int, ntx: int) -> torch.Tensor:
    """Sum output tiles [b * nty * ntx, O*O, C] (O = T + 2r, tile (ty, tx) at origin (T ty, T tx))
    into a canvas [b, (nty + 1) T, (ntx + 1) T, C] float32 (channels last)."""
    t, k = SPLAT_TILE, 2 * RADIUS + 1
    o, e = t + k - 1, k - 1
    c = tiles.shape[-1]
    tiles = tiles.reshape(b, nty, ntx, o, o, c)
    canvas = torch.empty((b, nty + 1, t, ntx + 1, t, c), dtype=torch.float32, device=tiles.device)
    canvas[:, nty].zero_()
    canvas[:, :, :, ntx].zero_()
    cv = canvas.permute(0, 1, 3, 2, 4, 5)  # [b, nty + 1, ntx + 1, T, T, C]: view, so += writes the canvas
    # An output tile is its own T x T block plus e rows/columns spilling into the next tiles;
    # the own blocks tile the canvas but for its last tile row and column (zeroed above).
    cv[:, :nty, :ntx] = tiles[:, :, :, :t, :t]
    cv[:, 1:, :ntx, :e] += tiles[:, :, :, t:, :t]
    cv[:, :nty, 1:, :, :e] += tiles[:, :, :, :t, t:]
    cv[:, 1:, 1:, :e, :e] += tiles[:, :, :, t:, t:]
    return canvas.reshape(b, (nty + 1) * t, (ntx + 1) * t, c)


def _axis_weights(q: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """One axis of the splat window (:func:`rsfix.ops.splat.window_candidates`) for the tiled path.

    Args:
        q: [N] float32 target positions along an axis of length ``size``.

    Returns:
        weights [5, N] float32: exp(-d^2 / 2 sigma^2) of the 5 candidates lo .. lo + 4,
        0 where a candidate is outside the window, outside [0, size - 1] or q is not finite;
        origin [N] int64: lo + 4, the window's first index in a plane shifted by 4 so that
        every window that can touch the axis (-4 <= lo <= size - 1) starts at >= 0. Origins
        are clamped into [0, size + 3]; that only moves windows whose weights are all 0.
    """
    e = 2 * RADIUS
    qs, lo, cand, valid = window_candidates(q, size)
    weights = torch.where(valid, torch.exp((qs - cand).square_().mul_(-0.5 / SIGMA2)), 0.0)
    return weights, (lo + e).clamp_(0, size + e - 1).long()


def forward_splat_tiled(
    values: torch.Tensor, flow: torch.Tensor, matmul_dtype: torch.dtype | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`rsfix.ops.forward_splat` (same window, weights and mask) as tiled matrix products.

    A scatter of ``C + 1`` values per tap (25 taps) is slow on CPU: random access, one
    element at a time. Here sources are grouped by the 8x8 tile of their window's first
    pixel (one sort), and each tile becomes one small dense product
    ``[S sources, 12*12 targets]^T @ [S sources, C + 1]``. The weights are separable, so a
    source's row of the left matrix is the outer product of its 5 y-weights placed at its
    window's row in a 12-vector and its 5 x-weights likewise: no scatter of channels and no
    scatter of 25 weights, just two 5-element writes per source and one broadcast
    multiply. The right matrix holds the source values plus a column of ones (the weight
    sum). Output tiles overlap by 4 pixels and are summed into a canvas. A tile takes up
    to 1.5 x 64 sources (real flows rarely exceed ~1.3 x); the rest (strong compression)
    go through a row-wise scatter, so any flow gives the right answer.

    Inference only (no gradient). Positions and weights are computed in float32; the
    tile products run in ``matmul_dtype`` (default float32: equal to the reference up to
    float rounding; bfloat16 rounds weights, values and per-tile sums, ~0.3 % relative
    error, for AMX speed); the overlap-add and the division are float32.

    Args:
        values: [B, C, H, W] any dtype and memory format.
        flow: [B, 2, H, W] pixels, channel 0 = x.
        matmul_dtype: dtype of the tile products (None: float32).

    Returns:
        warped [B, C, H, W] in ``values.dtype`` (channels_last) and mask [B, 1, H, W].
    """
    if (
        values.dim() != 4
        or flow.dim() != 4
        or flow.shape[1] != 2
        or flow.shape[0] != values.shape[0]
        or flow.shape[2:] != values.shape[2:]
    ):
        raise ValueError(
            (
                "forward_splat needs values [B, C, H, W] and flow [B, 2, H, W] of one size, got "
                f"{tuple(values.shape)} and {tuple(flow.shape)}"
            )
        )
    mm = matmul_dtype or torch.float32
    b, c, h, w = values.shape
    dev = values.device
    t, k = SPLAT_TILE, 2 * RADIUS + 1
    o, e = t + k - 1, k - 1
    n = b * h * w
    flow = flow.float()
    ys, xs = torch.meshgrid(
        torch.arange(h, device=dev, dtype=torch.float32),
        torch.arange(w, device=dev, dtype=torch.float32),
        indexing="ij",
    )
    qx = (xs.unsqueeze(0) + flow[:, 0]).reshape(-1)
    qy = (ys.unsqueeze(0) + flow[:, 1]).reshape(-1)
    wx, ox = _axis_weights(qx, w)  # [5, N], [N]
    wy, oy = _axis_weights(qy, h)
    nty, ntx = -(-(h + e) // t), -(-(w + e) // t)
    nt = b * nty * ntx
    tile = (torch.arange(b, device=dev).repeat_interleave(h * w) * nty + oy // t) * ntx + ox // t
    tile, src = torch.sort(tile, stable=True)
    rank = torch.arange(n, device=dev) - torch.searchsorted(tile, tile)
    cap = min(int(rank.max()) + 1, int(SPLAT_TILE_CAPACITY * t * t))
    inside = rank < cap
    # Overflow sources write to a spare tile (index nt) that is never read.
    tslot = torch.where(inside, tile, nt)
    rslot = torch.where(inside, rank, 0)
    oy, ox = oy[src], ox[src]

    # Right matrices [nt, cap, C+1]: tile j's sources in rank order, zero rows after them.
    right = torch.zeros((nt + 1, cap, c + 1), dtype=mm, device=dev)
    rows = right.view(-1, c + 1)
    slot = tslot * cap + rslot
    rows[:, :c].index_put_((slot,), values.permute(0, 2, 3, 1).reshape(n, c).index_select(0, src).to(mm))
    rows[:, c].index_fill_(0, slot, 1.0)
    # Left matrices [nt, O, O, cap] = outer product of each source's y-weights (at rows
    # ly..ly+4 of the output tile) and x-weights; sources (cap) innermost, so the broadcast
    # multiply is contiguous and the product needs no transpose.
    k_ar = torch.arange(k, device=dev)
    ycol = torch.zeros((nt + 1, o, cap), dtype=mm, device=dev)
    xcol = torch.zeros((nt + 1, o, cap), dtype=mm, device=dev)
    # Flat indices (one 1-D index_put each): element (tile, ly + ky, rank) of [nt + 1, O, cap].
    first_y = ((tslot * o + oy % t) * cap + rslot).unsqueeze(0) + (k_ar * cap).unsqueeze(1)  # [5, N]
    first_x = ((tslot * o + ox % t) * cap + rslot).unsqueeze(0) + (k_ar * cap).unsqueeze(1)
    ycol.view(-1).index_put_((first_y.view(-1),), wy[:, src].to(mm).view(-1))
    xcol.view(-1).index_put_((first_x.view(-1),), wx[:, src].to(mm).view(-1))
    tiles = torch.empty((nt, o * o, c + 1), dtype=mm, device=dev)
    # In chunks of tiles: the left matrices are 216 values per source, and a buffer reused
    # across chunks stays in cache and below glibc's mmap threshold (fresh mmap'd memory
    # page-faults on first touch, which costs as much as the multiply here).
    chunk = max(1, SPLAT_CHUNK_BYTES // (o * o * cap * _itemsize(mm)))
    buf = torch.empty((min(chunk, nt), o, o, cap), dtype=mm, device=dev)
    for a0 in range(0, nt, chunk):
        a1 = min(a0 + chunk, nt)
        left = torch.mul(ycol[a0:a1].unsqueeze(2), xcol[a0:a1].unsqueeze(1), out=buf[: a1 - a0])
        torch.bmm(left.view(a1 - a0, o * o, cap), right[a0:a1], out=tiles[a0:a1])
    canvas = _tile_overlap_add(tiles, b, nty, ntx)  # [b, Hc, Wc, C+1] float32

    if not bool(inside.all()):  # sources beyond a tile's capacity: exact row-wise scatter
        hc, wc = canvas.shape[1:3]
        flat = canvas.view(-1, c + 1)
        over = src[~inside]
        base = (over // (h * w)) * (hc * wc) + oy[~inside] * wc + ox[~inside]
        vals = torch.cat([values.permute(0, 2, 3, 1).reshape(n, c)[over].float(), flat.new_ones((over.numel(), 1))], 1)
        for ky in range(k):
            for kx in range(k):
                idx = (base + ky * wc + kx).unsqueeze(1).expand(-1, c + 1)
                flat.scatter_add_(0, idx, vals * (wy[ky, over] * wx[kx, over]).unsqueeze(1))
    full = canvas[:, e : e + h, e : e + w]  # canvas pixel = output pixel + e
    num, den = full[..., :c], full[..., c:]
    out = (num / (den + EPS)).to(values.dtype).permute(0, 3, 1, 2)
    mask = (den > 0).to(values.dtype).permute(0, 3, 1, 2)
    return out, mask
