"""SUNet training losses: the paper's terms, the GT-flow supervision and the VGG19 feature net."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from rsfix.model import SUNet, SUNetOutput
from rsfix.training.losses import (
    LossWeights,
    VGG19Conv33,
    downsample_flow,
    flow_supervision,
    gt_pyramid,
    load_vgg19_conv33,
    masked_l1,
    smoothness,
    sunet_loss,
)


def _output_from(gt: torch.Tensor, flows_full: torch.Tensor, noise: float = 0.0) -> SUNetOutput:
    """A fake SUNetOutput whose images equal the GT pyramid and whose flows are the pooled GT flows (+ noise)."""
    g = torch.Generator().manual_seed(1)
    pyr = gt_pyramid(gt)
    valid = torch.ones_like(flows_full[:, :, :1])
    flows = []
    for s in (2, 4, 8):
        pair = []
        for t in range(2):
            f, _ = downsample_flow(flows_full[:, t], valid[:, t], s)
            pair.append(f + noise * torch.randn(f.shape, generator=g))
        flows.append(tuple(pair))
    ones = [(torch.ones_like(p[:, :1]), torch.ones_like(p[:, :1])) for p in pyr]
    return SUNetOutput(image=gt.clone(), images=[(p, p, p) for p in pyr], flows=flows, masks=ones)


def test_gt_pyramid_is_repeated_average_pooling() -> None:
    gt = torch.arange(64.0).view(1, 1, 8, 8)
    half, quarter, eighth = gt_pyramid(gt)
    assert half.shape[-1] == 4 and quarter.shape[-1] == 2 and eighth.shape[-1] == 1
    assert torch.isclose(eighth, gt.mean()).all()
    assert half[0, 0, 0, 0] == (0 + 1 + 8 + 9) / 4


def test_masked_l1_averages_over_covered_pixels_only() -> None:
    pred = torch.zeros(1, 3, 2, 2)
    gt = torch.zeros(1, 3, 2, 2)
    gt[..., 0, 0] = 0.5  # error only in the covered pixel
    gt[..., 1, 1] = 9.0  # huge error in an uncovered pixel
    mask = torch.zeros(1, 1, 2, 2)
    mask[..., 0, 0] = 1
    assert masked_l1(pred, gt, mask).item() == pytest.approx(0.5, rel=1e-5)


def test_smoothness_is_zero_for_constant_flow_and_slope_squared_for_a_ramp() -> None:
    assert smoothness(torch.full((1, 2, 5, 7), 3.0)).item() == 0
    ramp = torch.zeros(1, 2, 5, 7)
    ramp[:, 0] = 0.5 * torch.arange(7.0)  # d/dx = 0.5 on channel 0 only
    # mean over both channels of dx^2: (0.25 + 0) / 2; dy = 0.
    assert smoothness(ramp).item() == pytest.approx(0.125)


def test_downsample_flow_divides_by_the_scale_and_drops_mostly_invalid_cells() -> None:
    flow = torch.zeros(1, 2, 8, 8)
    flow[:, 0] = 8.0
    flow[:, 1] = -4.0
    valid = torch.ones(1, 1, 8, 8)
    valid[..., :4, :4] = 0  # the top-left 4x4 cell is invalid
    f, w = downsample_flow(flow, valid, 4)
    assert torch.allclose(f[0, :, 1, 1], torch.tensor([2.0, -1.0]))
    assert w[0, 0].tolist() == [[0.0, 1.0], [1.0, 1.0]]


def test_flow_loss_is_zero_for_perfect_flows_and_grows_with_error() -> None:
    gt = torch.rand(2, 3, 32, 48)
    flows = torch.randn(2, 2, 2, 32, 48) * 3
    valid = torch.ones(2, 2, 1, 32, 48)
    errs = [flow_supervision(_output_from(gt, flows, noise), flows, valid).item() for noise in (0.0, 0.5, 2.0)]
    assert errs[0] < 1e-4
    assert errs[0] < errs[1] < errs[2]
    # The zero-flow reference is the mean GT flow length over scales: |(dx, dy)| / scale.
    zero = flow_supervision(_output_from(gt, flows), flows, valid, zero=True).item()
    const = torch.zeros(2, 2, 2, 32, 48)
    const[:, :, 0] = 8.0
    assert flow_supervision(_output_from(gt, const), const, valid, zero=True).item() == pytest.approx((4 + 2 + 1) / 3)
    assert zero > errs[0]
    # Invalid pixels do not count: corrupting only them leaves the loss at 0.
    valid[:, :, :, :, :24] = 0
    wrong = flows.clone()
    wrong[..., :16] += 50
    assert flow_supervision(_output_from(gt, flows), wrong, valid).item() < 1e-4


def test_paper_loss_is_zero_for_a_perfect_prediction_and_weights_full_resolution_by_20() -> None:
    gt = torch.rand(1, 3, 32, 32)
    flows = torch.zeros(1, 2, 2, 32, 32)
    out = _output_from(gt, flows)
    assert sunet_loss(out, gt)["total"].item() == pytest.approx(0.0, abs=1e-6)
    out.image = gt + 0.1  # only the full-resolution image is off, by 0.1 everywhere
    terms = sunet_loss(out, gt)
    assert terms["recon_full"].item() == pytest.approx(0.1, rel=1e-4)
    assert terms["total"].item() == pytest.approx(20 * 0.1, rel=1e-4)
    with pytest.raises(ValueError, match="ground-truth flows"):
        sunet_loss(out, gt, LossWeights(flow=1.0))


def _flow_errors(flow_weight: float, steps: int = 10) -> list[float]:
    """Flow EPE of a fresh SUNet (fixed seed) over ``steps`` Adam steps on one fixed batch."""
    torch.manual_seed(0)
    model = SUNet()
    rs = torch.rand(1, 2, 3, 32, 64)
    gt = torch.rand(1, 3, 32, 64)
    flow = torch.zeros(1, 2, 2, 32, 64)
    flow[:, 0, 0] = 6.0  # stream 1 moves right, stream 2 left
    flow[:, 1, 0] = -6.0
    valid = torch.ones(1, 2, 1, 32, 64)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    errors = []
    for _ in range(steps):
        out = model(rs[:, 0], rs[:, 1])
        errors.append(flow_supervision(out, flow, valid).item())
        terms = sunet_loss(out, gt, LossWeights(flow=flow_weight), None, flow, valid)
        opt.zero_grad()
        terms["total"].backward()
        opt.step()
    return errors


def test_flow_supervision_reduces_flow_error_of_sunet_on_a_fixed_batch() -> None:
    supervised = _flow_errors(20.0)
    paper_only = _flow_errors(0.0)
    assert supervised[0] == pytest.approx(paper_only[0])  # same start
    assert supervised[-1] < 0.9 * supervised[0], supervised
    assert supervised[-1] < paper_only[-1], (supervised, paper_only)


def test_vgg19_conv33_has_torchvision_names_and_loads_a_local_file(tmp_path: Path) -> None:
    net = VGG19Conv33()
    names = sorted(net.state_dict())
    assert names == sorted(f"features.{i}.{p}" for i in (0, 2, 5, 7, 10, 12, 14) for p in ("weight", "bias"))
    assert net(torch.rand(1, 3, 32, 48)).shape == (1, 256, 8, 12)
    # A torchvision vgg19 state_dict has deeper layers and a classifier: they are ignored.
    sd = {k: torch.randn_like(v) for k, v in net.state_dict().items()}
    sd["features.16.weight"] = torch.zeros(256, 256, 3, 3)
    sd["classifier.0.weight"] = torch.zeros(4, 4)
    torch.save(sd, tmp_path / "vgg19.pth")
    loaded = load_vgg19_conv33(str(tmp_path / "vgg19.pth"))
    assert torch.equal(loaded.features[14].weight, sd["features.14.weight"])
    assert not any(p.requires_grad for p in loaded.parameters())
    torch.save({"features.0.weight": sd["features.0.weight"]}, tmp_path / "bad.pth")
    with pytest.raises(ValueError, match="not a torchvision VGG19"):
        load_vgg19_conv33(str(tmp_path / "bad.pth"))
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="cannot read VGG19 weights"):
        load_vgg19_conv33(str(tmp_path / "junk.pth"))


def test_perceptual_term_uses_the_feature_net() -> None:
    gt = torch.rand(1, 3, 32, 32)
    out = _output_from(gt, torch.zeros(1, 2, 2, 32, 32))
    out.image = gt * 0.5
    vgg = VGG19Conv33()
    terms = sunet_loss(out, gt, perceptual=vgg)
    assert terms["perceptual"].item() > 0
    assert terms["total"].item() == pytest.approx(
        20 * terms["recon_full"].item() + terms["perceptual"].item(), rel=1e-4
    )
