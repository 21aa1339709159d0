"""Cost volume and Gaussian forward splatting against naive loop references."""

from __future__ import annotations

import math

import pytest
import torch

from rsfix.ops import InputPadder, cost_volume, forward_splat


def naive_cost_volume(f1: torch.Tensor, f2: torch.Tensor, d: int) -> torch.Tensor:
    b, c, h, w = f1.shape
    out = torch.zeros(b, (2 * d + 1) ** 2, h, w, dtype=torch.float64)
    for dy in range(-d, d + 1):
        for dx in range(-d, d + 1):
            ch = (dy + d) * (2 * d + 1) + (dx + d)
            for y in range(h):
                for x in range(w):
                    yy, xx = y + dy, x + dx
                    if 0 <= yy < h and 0 <= xx < w:
                        out[:, ch, y, x] = (f1[:, :, y, x].double() * f2[:, :, yy, xx].double()).mean(1)
    return out


@pytest.mark.parametrize("d", [1, 4])
def test_cost_volume_matches_loop_reference_including_borders(d: int) -> None:
    g = torch.Generator().manual_seed(0)
    f1 = torch.randn(2, 5, 7, 9, generator=g)
    f2 = torch.randn(2, 5, 7, 9, generator=g)
    out = cost_volume(f1, f2, d)
    assert out.shape == (2, (2 * d + 1) ** 2, 7, 9)
    torch.testing.assert_close(out.double(), naive_cost_volume(f1, f2, d), atol=1e-5, rtol=1e-5)
    # The corner of the displacement (-d, -d) at pixel (0, 0) reads outside: exactly zero.
    assert torch.all(out[:, 0, 0, 0] == 0)


def test_cost_volume_is_differentiable_and_rejects_mismatched_shapes() -> None:
    f1 = torch.randn(1, 3, 5, 5, dtype=torch.float64, requires_grad=True)
    f2 = torch.randn(1, 3, 5, 5, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: cost_volume(a, b, 2), (f1, f2))
    with pytest.raises(ValueError, match="one shape"):
        cost_volume(torch.zeros(1, 3, 4, 4), torch.zeros(1, 3, 4, 5))


def naive_splat(values: torch.Tensor, flow: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Direct transcription of the reference: per source pixel, its truncated window."""
    b, c, h, w = values.shape
    num = torch.zeros(b, c, h, w, dtype=torch.float64)
    den = torch.zeros(b, 1, h, w, dtype=torch.float64)
    touched = torch.zeros(b, 1, h, w)
    for n in range(b):
        for y in range(h):
            for x in range(w):
                qx = x + float(flow[n, 0, y, x])
                qy = y + float(flow[n, 1, y, x])
                lox, hix = max(int(qx - 1.5), 0), min(int(qx + 2.5), w - 1)
                loy, hiy = max(int(qy - 1.5), 0), min(int(qy + 2.5), h - 1)
                for iy in range(loy, hiy + 1):
                    for ix in range(lox, hix + 1):
                        wgt = math.exp(-0.5 * ((qx - ix) ** 2 + (qy - iy) ** 2) / 0.5)
                        num[n, :, iy, ix] += wgt * values[n, :, y, x].double()
                        den[n, 0, iy, ix] += wgt
                        touched[n, 0, iy, ix] = 1
    return num / (den + 1e-8), touched


def test_splat_matches_loop_reference_values_and_mask() -> None:
    g = torch.Generator().manual_seed(1)
    values = torch.rand(2, 3, 9, 11, generator=g)
    # A contraction toward the top-left corner leaves the bottom-right empty; the noisy
    # first rows push some pixels out of the image (negative positions).
    ys, xs = torch.meshgrid(torch.arange(9.0), torch.arange(11.0), indexing="ij")
    flow = torch.stack([-0.7 * xs, -0.7 * ys])[None] + torch.randn(2, 2, 9, 11, generator=g)
    flow[:, :, :2] -= 4
    out, mask = forward_splat(values, flow)
    ref, ref_mask = naive_splat(values, flow)
    assert torch.equal(mask, ref_mask)
    assert (mask == 0).any(), "fixture should leave holes"
    assert (out.double() - ref).abs().max() <= 1e-5
    assert torch.all(out[mask.expand_as(out) == 0] == 0), "holes must be exactly 0"


def test_splat_gradients_match_loop_reference() -> None:
    g = torch.Generator().manual_seed(2)
    values = torch.rand(1, 2, 6, 7, generator=g, dtype=torch.float64)
    # Keep positions away from window edges so the reference is smooth there.
    flow = (torch.randn(1, 2, 6, 7, generator=g) * 1.5).round() + 0.3
    flow = flow.double()

    def ours(v: torch.Tensor, f: torch.Tensor) -> torch.Tensor:
        return forward_splat(v, f)[0]

    v1 = values.clone().requires_grad_(True)
    f1 = flow.clone().requires_grad_(True)
    weights = torch.rand(1, 2, 6, 7, generator=g, dtype=torch.float64)
    (ours(v1, f1).double() * weights).sum().backward()

    # Finite differences on the naive reference (float64 positions).
    def ref_loss(v: torch.Tensor, f: torch.Tensor) -> float:
        return float((naive_splat(v, f)[0] * weights).sum())

    eps = 1e-4
    for idx in [(0, 0, 2, 3), (0, 1, 5, 6), (0, 0, 0, 0)]:
        vp, vm = values.clone(), values.clone()
        vp[idx] += eps
        vm[idx] -= eps
        fd = (ref_loss(vp, flow) - ref_loss(vm, flow)) / (2 * eps)
        assert abs(float(v1.grad[idx]) - fd) < 1e-3
        fp, fm = flow.clone(), flow.clone()
        fp[idx] += eps
        fm[idx] -= eps
        fd = (ref_loss(values, fp) - ref_loss(values, fm)) / (2 * eps)
        assert abs(float(f1.grad[idx]) - fd) < 2e-3


def test_splat_keeps_constant_image_constant_where_covered() -> None:
    values = torch.full((1, 3, 12, 10), 0.37)
    flow = torch.randn(1, 2, 12, 10, generator=torch.Generator().manual_seed(3)) * 3
    out, mask = forward_splat(values, flow)
    covered = mask.expand_as(out) > 0
    assert torch.allclose(out[covered], torch.tensor(0.37), atol=1e-6)


def test_zero_flow_is_the_normalised_5x5_gaussian_blur() -> None:
    g = torch.Generator().manual_seed(4)
    values = torch.rand(1, 1, 10, 12, generator=g)
    out, mask = forward_splat(values, torch.zeros(1, 2, 10, 12))
    k1 = torch.exp(-(torch.arange(-2, 3, dtype=torch.float64) ** 2))  # sigma^2 = 0.5
    k = (k1[:, None] * k1[None, :])[None, None]
    num = torch.nn.functional.conv2d(values.double(), k, padding=2)
    den = torch.nn.functional.conv2d(torch.ones_like(values).double(), k, padding=2)
    torch.testing.assert_close(out.double(), num / den, atol=1e-6, rtol=0)
    assert torch.all(mask == 1)


def test_splat_window_truncates_toward_zero_and_uses_the_epsilon() -> None:
    # One live pixel at x = 0 with flow -3: q = -3, int(q + 2.5) = int(-0.5) = 0, so it lands
    # on column 0 (floor would drop it). Its weight there is exp(-9), still above the 1e-8.
    values = torch.zeros(1, 1, 1, 8)
    values[0, 0, 0, 0] = 1.0
    flow = torch.zeros(1, 2, 1, 8)
    flow[0, 0, 0, 0] = -3.0
    flow[0, 0, 0, 1:] = 100.0  # every other pixel leaves the image
    out, mask = forward_splat(values, flow)
    assert mask[0, 0, 0].tolist() == [1, 0, 0, 0, 0, 0, 0, 0]
    w = math.exp(-9.0)
    assert out[0, 0, 0, 0].item() == pytest.approx(w / (w + 1e-8), rel=1e-5)
    # A lone weight of e^-13 (q = 3.6055... from x=0, distance sqrt(13)) gives ~0.9956.
    values2 = torch.ones(1, 1, 3, 8)
    flow2 = torch.full((1, 2, 3, 8), 100.0)
    flow2[0, :, 0, 0] = torch.tensor([-2.0, -3.0])  # q = (-2, -3): window x 0..0, y 0..0
    out2, mask2 = forward_splat(values2, flow2)
    assert mask2.sum() == 1 and mask2[0, 0, 0, 0] == 1
    w2 = math.exp(-13.0)
    assert out2[0, 0, 0, 0].item() == pytest.approx(w2 / (w2 + 1e-8), rel=1e-4)
    assert out2[0, 0, 0, 0].item() < 0.997


def test_splat_rejects_bad_shapes() -> None:
    with pytest.raises(ValueError, match="flow"):
        forward_splat(torch.zeros(1, 3, 4, 4), torch.zeros(1, 3, 4, 4))


@pytest.mark.parametrize("h,w", [(160, 224), (150, 201), (1, 1), (17, 33)])
def test_input_padder_round_trips(h: int, w: int) -> None:
    x = torch.rand(1, 3, h, w)
    p = InputPadder(h, w)
    y = p.pad(x)
    assert y.shape[-2] % 16 == 0 and y.shape[-1] % 16 == 0
    assert torch.equal(p.unpad(y), x)
    # Replicate padding: the bottom-right corner value continues outward.
    assert torch.equal(y[..., -1, -1], x[..., -1, -1])
