"""The hybrid method: flow method + refinement network (rsfix.methods.hybrid), its training loop and CLI."""

from __future__ import annotations

import json
from pathlib import Path

import av
import numpy as np
import pytest
import torch
from media import make_clip
from typer.testing import CliRunner

from rsfix.cli.main import app
from rsfix.methods.flow import FlowMethodConfig, correct_pair_flow, run_flow_method
from rsfix.methods.hybrid import HybridNet, refine
from rsfix.methods.hybrid.corrector import MODEL_NAME, HybridCorrector, flow_parts, inputs_from_parts, load_hybrid
from rsfix.methods.registry import HYBRID_WEIGHTS_NAME, WEIGHTS_DIR_ENV, build_corrector
from rsfix.model.checkpoint import save_safetensors
from rsfix.training.hybrid import build_cache, crop_batch

runner = CliRunner()


@pytest.fixture(scope="module")
def pair() -> tuple[np.ndarray, np.ndarray]:
    """A 70x52 simulator pair with rotation jitter (odd-ish size: not a multiple of 8), uint8 RGB."""
    from rsfix.data.synth import SynthConfig, render_pair

    rs = render_pair(3, SynthConfig(width=70, height=52, motion="vibration"))["rs"]
    u8 = (np.clip(rs, 0, 1) * 255 + 0.5).astype(np.uint8)
    return u8[0], u8[1]


def _biased_net(red: float) -> HybridNet:
    """A network whose only effect is a constant residual on the red channel."""
    net = HybridNet()
    with torch.no_grad():
        net.head.bias[5] = red
    return net


def _save(net: HybridNet, path: Path, **meta: str) -> Path:
    save_safetensors(net.state_dict(), path, dtype=torch.float16, model=MODEL_NAME, widths="24,32,48,64", **meta)
    return path


def _image(net: HybridNet, prev: np.ndarray, cur: np.ndarray) -> np.ndarray:
    return HybridCorrector(net).correct_batch([prev], [cur])[0].image


def test_parts_match_the_flow_method(pair: tuple[np.ndarray, np.ndarray]) -> None:
    prev, cur = pair
    p = flow_parts(prev, cur, FlowMethodConfig())
    r = run_flow_method(prev, cur)
    assert np.array_equal(p.image, r.image.astype(np.float32) * np.float32(1 / 255))
    assert np.array_equal(p.flow_prev, r.flow_prev) and np.array_equal(p.flow_cur, r.flow_cur)
    h, w = cur.shape[:2]
    assert all(x.shape == (h, w, 3) and 0 <= x.min() and x.max() <= 1 for x in p.warped)
    assert all(x.shape == (h, w) and x.min() >= 0 for x in p.weights)
    assert all(c.shape == (h, w, 2) for c in p.coords) and p.holes.shape == (h, w)


def test_untrained_network_reproduces_the_flow_method_exactly(pair: tuple[np.ndarray, np.ndarray]) -> None:
    prev, cur = pair
    net = HybridNet()  # zero-initialised head
    c = HybridCorrector(net).correct_batch([prev], [cur], want_flow=True)[0]
    ref = correct_pair_flow(prev, cur, FlowMethodConfig.quality("legacy"))  # what the networks were trained on
    assert c.image.dtype == np.uint8 and np.array_equal(c.image, ref.image)
    assert np.array_equal(c.flow_cur, ref.flow_cur)


def test_output_shapes_and_range(pair: tuple[np.ndarray, np.ndarray]) -> None:
    prev, cur = pair
    torch.manual_seed(0)
    net = HybridNet()
    torch.nn.init.normal_(net.head.weight, std=0.5)  # a wild network still gives a valid image
    inp = inputs_from_parts(prev, cur, flow_parts(prev, cur, FlowMethodConfig()))
    out = refine(net, inp)
    assert out.shape == (1, 3, 52, 70) and torch.isfinite(out).all()
    c = HybridCorrector(net).correct_batch([prev, cur], [cur, prev])
    assert len(c) == 2 and all(x.image.shape == (52, 70, 3) and x.image.dtype == np.uint8 for x in c)
    assert c[0].flow_prev is None
    assert not np.array_equal(c[0].image, correct_pair_flow(prev, cur).image)
    with pytest.raises(ValueError, match="target='first'"):
        HybridCorrector(net, FlowMethodConfig(target="middle"))


def test_a_few_training_steps_beat_the_flow_method_on_a_fixed_batch() -> None:
    torch.manual_seed(0)
    cache = build_cache(2, 64, 48, "vibration", seed=5)
    assert cache["frames"].shape == (2, 2, 3, 48, 64) and cache["gt"].shape == (2, 3, 48, 64)
    idx, zero = torch.tensor([0, 1]), torch.tensor([0, 0])
    inp, gt = crop_batch(cache, idx, zero, zero, 40, 56)
    assert inp.coords.shape == (2, 2, 2, 40, 56) and inp.frames.shape == (2, 2, 3, 48, 64)
    net = HybridNet()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    flow_loss = float((inp.fused - gt).abs().mean())
    losses = []
    for _ in range(25):
        loss = (refine(net, inp) - gt).abs().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[0] == pytest.approx(flow_loss, rel=1e-5)  # starts exactly at the flow method
    assert min(losses[-5:]) < 0.9 * flow_loss


def test_save_load_round_trip(pair: tuple[np.ndarray, np.ndarray], tmp_path: Path) -> None:
    prev, cur = pair
    net = _biased_net(0.25)
    path = _save(net, tmp_path / "h.safetensors", auto_method="flow")
    loaded, meta = load_hybrid(path)
    assert meta["auto_method"] == "flow" and meta["model"] == MODEL_NAME
    # fp16 storage moves the image by at most one 8-bit step.
    assert np.abs(_image(loaded, prev, cur).astype(int) - _image(net, prev, cur)).max() <= 1
    other = tmp_path / "other.safetensors"
    save_safetensors({"x": torch.zeros(2)}, other)
    with pytest.raises(ValueError, match="not hybrid weights"):
        load_hybrid(other)


def _decode(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]


def test_cli_correct_with_hybrid_weights(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    clip = make_clip(tmp_path / "in.mkv", size="64x48", frames=4, source="mandelbrot", pix_fmt="yuv444p")
    weights = _save(_biased_net(0.3), tmp_path / "h.safetensors", auto_method="flow")
    outs = {}
    for method in ("flow", "hybrid"):
        out = tmp_path / f"{method}.mkv"
        args = ["correct", str(clip), "-o", str(out), "--method", method, "--pix-fmt", "yuv444p", "--json", "-q"]
        r = runner.invoke(app, args + (["--weights", str(weights)] if method == "hybrid" else []))
        assert r.exit_code == 0, r.output
        assert json.loads(r.stdout)["method"] == method
        outs[method] = _decode(out)
    assert len(outs["hybrid"]) == len(outs["flow"]) == 4
    # Frames 1..3 go through the network: its +0.3 red residual shows; frame 0 is the flow method's.
    for f, h in zip(outs["flow"][1:], outs["hybrid"][1:]):
        assert h[..., 0].mean() > f[..., 0].mean() + 30
    # Bad weights and missing weights: one error line, no traceback.
    r = runner.invoke(
        app, ["correct", str(clip), "-o", str(tmp_path / "x.mkv"), "--method", "hybrid", "--weights", str(clip)]
    )
    assert r.exit_code == 1 and r.stderr.startswith("rsfix: error:") and "Traceback" not in r.output
    monkeypatch.setenv(WEIGHTS_DIR_ENV, str(tmp_path))  # no shipped hybrid weights there
    r = runner.invoke(app, ["correct", str(clip), "-o", str(tmp_path / "y.mkv"), "--method", "hybrid"])
    assert r.exit_code == 1 and "needs a weights file" in r.stderr


@pytest.mark.parametrize("auto_method,expected", [("hybrid", "hybrid"), ("flow", "video")])
def test_auto_picks_hybrid_only_when_its_metadata_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, auto_method: str, expected: str
) -> None:
    # Shipped weights are looked up in $RSFIX_WEIGHTS_DIR first: a hybrid file there plays the shipped one.
    _save(HybridNet(), tmp_path / HYBRID_WEIGHTS_NAME, auto_method=auto_method)
    monkeypatch.setenv(WEIGHTS_DIR_ENV, str(tmp_path))
    assert build_corrector("auto", device="cpu").name == expected
    # The network is trained for a full readout only: auto falls back to video.
    assert build_corrector("auto", readout=0.5).name == "video"


def test_auto_with_hybrid_weights_runs_the_hybrid(tmp_path: Path) -> None:
    weights = _save(HybridNet(), tmp_path / "h.safetensors", auto_method="flow")
    corrector = build_corrector("auto", weights=weights)
    assert corrector.name == "hybrid" and corrector.describe()["weights"] == str(weights)


def test_psnr_loss_is_minus_the_mean_crop_psnr() -> None:
    from rsfix.training.hybrid import loss_fn

    gt = torch.zeros(2, 3, 4, 4)
    pred = torch.stack([torch.full((3, 4, 4), 0.1), torch.full((3, 4, 4), 0.01)])  # 20 dB and 40 dB
    assert loss_fn(pred, gt, "psnr").item() == pytest.approx(-30.0, abs=1e-3)
    assert loss_fn(pred, gt, "mse").item() == pytest.approx((0.01 + 0.0001) / 2)
    with pytest.raises(ValueError, match="unknown loss"):
        loss_fn(pred, gt, "huber")
