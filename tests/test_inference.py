"""The inference runner: fast path agrees with the float32 reference; any frame size works."""

from __future__ import annotations

import copy

import pytest
import torch
import torch.nn.functional as F
from skimage.metrics import peak_signal_noise_ratio

from rsfix.methods.device import select_device
from rsfix.methods.sunet.runner import InferenceConfig, SUNetRunner, cpu_has_amx_bf16, select_precision
from rsfix.model import SUNet
from rsfix.model.checkpoint import map_official_state_dict
from rsfix.model.fused import fuse_for_inference, fusion_available
from rsfix.model.sunet import cost_pair_reference
from rsfix.ops import forward_splat
from rsfix.ops.fast import cost_pair_fast, forward_splat_tiled

CPU = torch.device("cpu")


@pytest.fixture(scope="module")
def model() -> SUNet:
    from make_weights import official_layout_weights

    net = SUNet().eval()
    net.load_state_dict(map_official_state_dict(official_layout_weights(), net)[0])
    return net


@pytest.fixture(scope="module")
def pair(golden_pair) -> tuple[torch.Tensor, torch.Tensor]:
    a, b = (torch.from_numpy(x).permute(2, 0, 1)[None].float() / 255 for x in golden_pair)
    return a[..., 16:112, 32:160], b[..., 16:112, 32:160]  # [1, 3, 96, 128]: the golden pair's centre


def test_fp32_runner_is_the_reference_model(model: SUNet, pair) -> None:
    runner = SUNetRunner(model, InferenceConfig(CPU, "fp32", channels_last=False))
    image, flow1, flow2 = runner(*pair)
    with torch.no_grad():
        out = model(*pair)
    assert torch.equal(image, out.image.clamp(0, 1))
    half = out.flows[0][0]
    expected = 2 * F.interpolate(half, scale_factor=2.0, mode="bilinear", align_corners=False)
    assert torch.equal(flow1, expected)
    assert flow2.shape == (1, 2, 96, 128) and not torch.equal(flow1, flow2)


def test_fast_path_matches_reference_and_leaves_model_alone(model: SUNet, pair) -> None:
    before = {k: v.clone() for k, v in model.state_dict().items()}
    ref = SUNetRunner(model, InferenceConfig(CPU, "fp32", channels_last=False))(*pair)
    precision = select_precision("auto", CPU)
    fast = SUNetRunner(model, InferenceConfig(CPU, precision, channels_last=True))(*pair)
    psnr = peak_signal_noise_ratio(ref[0].numpy(), fast[0].numpy(), data_range=1.0)
    assert psnr >= 40, f"{precision} fast path only {psnr:.1f} dB from the float32 reference"
    # Flows drive the warp: they must agree to a small fraction of a pixel on average.
    assert (fast[1] - ref[1]).abs().mean() < 0.1
    assert all(f.dtype == torch.float32 for f in fast)
    assert all(torch.equal(v, model.state_dict()[k]) for k, v in before.items())
    assert next(model.parameters()).dtype == torch.float32


@pytest.mark.parametrize("h,w", [(150, 201), (17, 33)])
def test_odd_sizes_come_back_at_their_size(model: SUNet, h: int, w: int) -> None:
    g = torch.Generator().manual_seed(h)
    a, b = torch.rand(2, 1, 3, h, w, generator=g)
    for cfg in (InferenceConfig(CPU, "fp32", channels_last=False), InferenceConfig(CPU, select_precision("auto", CPU))):
        image, flow1, flow2 = SUNetRunner(model, cfg)(a, b)
        assert image.shape == (1, 3, h, w) and flow1.shape == flow2.shape == (1, 2, h, w)
        assert image.min() >= 0 and image.max() <= 1
        assert torch.isfinite(flow1).all() and torch.isfinite(flow2).all()


def test_runner_rejects_mismatched_frames(model: SUNet) -> None:
    runner = SUNetRunner(model, InferenceConfig(CPU, "fp32", channels_last=False))
    with pytest.raises(ValueError, match="one shape"):
        runner(torch.rand(1, 3, 16, 16), torch.rand(1, 3, 16, 32))


def test_fast_cost_pair_equals_reference_in_float32() -> None:
    g = torch.Generator().manual_seed(5)
    a, c = torch.randn(2, 2, 24, 9, 13, generator=g)
    for got, want in zip(cost_pair_fast(a, c, 4, 0.1), cost_pair_reference(a, c, 4)):
        torch.testing.assert_close(got, want, atol=1e-6, rtol=1e-5)


def test_fused_blocks_match_eager_and_keep_state_dict_keys(model: SUNet, pair) -> None:
    from rsfix.model.blocks import ResBlock
    from rsfix.model.encoder import EncoderStage
    from rsfix.model.flow_estimator import FlowEstimator

    fast = SUNetRunner(model, InferenceConfig(CPU, "fp32", channels_last=True))
    if not fusion_available(torch.float32, CPU):  # no oneDNN fused op in this build: runner stays unfused
        assert fast.fused == 0
        return
    blocks = sum(isinstance(m, (ResBlock, EncoderStage, FlowEstimator)) for m in model.modules())
    assert fast.fused == blocks == 44
    assert list(fast.net.state_dict()) == list(model.state_dict())
    assert all(
        type(m) in (ResBlock, EncoderStage, FlowEstimator)
        for m in model.modules()
        if isinstance(m, (ResBlock, EncoderStage, FlowEstimator))
    )
    unfused = SUNetRunner(model, InferenceConfig(CPU, "fp32", channels_last=True))
    unfused.net = copy.deepcopy(model).to(memory_format=torch.channels_last).eval()  # same ops, eager blocks
    for got, want in zip(fast(*pair), unfused(*pair)):
        torch.testing.assert_close(got, want, atol=1e-4, rtol=1e-4)
    assert fuse_for_inference(copy.deepcopy(model)) == blocks


def _flows(b: int, h: int, w: int, g: torch.Generator) -> list[torch.Tensor]:
    """Smooth flow plus per-pixel noise (collisions), a NaN, and a 10x compression towards the
    centre (thousands of sources per tile: the overflow path)."""
    smooth = F.interpolate(torch.randn(b, 2, 3, 4, generator=g) * 4, size=(h, w), mode="bilinear", align_corners=False)
    noisy = smooth + 0.7 * torch.randn(b, 2, h, w, generator=g)
    noisy[0, 0, 1, 2] = float("nan")
    ys, xs = torch.meshgrid(torch.arange(h, dtype=torch.float32), torch.arange(w, dtype=torch.float32), indexing="ij")
    squeeze = -0.9 * torch.stack([xs - w / 2, ys - h / 2]).expand(b, 2, h, w)
    return [noisy, squeeze, torch.full((b, 2, h, w), 40.0)]


def test_tiled_splat_equals_reference_splat_in_float32() -> None:
    g = torch.Generator().manual_seed(3)
    values = torch.rand(2, 5, 21, 35, generator=g)
    for flow in _flows(2, 21, 35, g):
        want, want_mask = forward_splat(values, flow)
        got, mask = forward_splat_tiled(values.contiguous(memory_format=torch.channels_last), flow)
        torch.testing.assert_close(got, want, atol=2e-6, rtol=1e-5)
        assert torch.equal(mask, want_mask)


def test_tiled_splat_in_bfloat16_is_close() -> None:
    g = torch.Generator().manual_seed(4)
    values = torch.rand(1, 40, 24, 32, generator=g)
    for flow in _flows(1, 24, 32, g)[:2]:
        want, want_mask = forward_splat(values, flow)
        got, mask = forward_splat_tiled(values.bfloat16(), flow, matmul_dtype=torch.bfloat16)
        assert got.dtype == torch.bfloat16 and torch.equal(mask.float(), want_mask)
        assert (got.float() - want).abs().max() < 0.02  # values in [0, 1]; bf16 keeps ~3 digits


def test_select_device() -> None:
    assert select_device("cpu") == CPU
    assert select_device("auto").type in ("cpu", "cuda", "mps")
    if not torch.cuda.is_available():
        assert select_device("auto") != torch.device("cuda")
        for name in ("cuda", "cuda:0"):
            with pytest.raises(ValueError, match="CUDA is not available"):
                select_device(name)
    else:
        with pytest.raises(ValueError, match="does not exist"):
            select_device(f"cuda:{torch.cuda.device_count()}")
    with pytest.raises(ValueError, match="unknown device"):
        select_device("tpu-please")


def test_select_precision() -> None:
    auto = select_precision("auto", CPU)
    has_amx = "amx_bf16" in open("/proc/cpuinfo").read() and torch.backends.cpu.get_cpu_capability() in (
        "AVX512",
        "AMX",
    )
    assert auto == ("bf16" if has_amx else "fp32") and cpu_has_amx_bf16() == has_amx
    assert select_precision("fp32", CPU) == "fp32" and select_precision("BF16", CPU) == "bf16"
    with pytest.raises(ValueError, match="fp16 is not supported on CPU"):
        select_precision("fp16", CPU)
    with pytest.raises(ValueError, match="unknown precision"):
        select_precision("int4", CPU)


def test_video_window_encodes_each_frame_once_with_the_same_result(model: SUNet) -> None:
    import numpy as np

    from rsfix.methods.sunet.predictor import SUNetPredictor

    g = np.random.default_rng(7)
    frames = [g.integers(0, 256, (40, 56, 3), dtype=np.uint8) for _ in range(5)]
    pred = SUNetPredictor(model, device="cpu")
    calls: list[int] = []
    encode = pred.runner.encode
    pred.runner.encode = lambda x: calls.append(x.shape[0]) or encode(x)  # type: ignore[method-assign]
    window = [pred.correct_batch([frames[i - 1]], [frames[i]])[0].image for i in range(1, 5)]
    batched = pred.correct_batch(frames[:4], frames[1:])  # prev[i] == cur[i - 1] inside the batch
    assert calls == [2, 1, 1, 1, 5]  # after the first pair only the new frame; the batch: its 5 distinct frames
    fresh = SUNetPredictor(model, device="cpu")
    for i in range(1, 5):
        want = fresh.runner(
            *(torch.from_numpy(f[None]).permute(0, 3, 1, 2).float() / 255 for f in (frames[i - 1], frames[i]))
        )[0]
        want = (want[0].permute(1, 2, 0) * 255).round().to(torch.uint8).numpy()
        assert np.array_equal(window[i - 1], want)
        assert np.abs(batched[i - 1].image.astype(int) - want).max() <= 8  # bf16 results vary a little with batch size


def test_refilled_frame_buffer_gets_fresh_features(model: SUNet) -> None:
    import numpy as np

    from rsfix.methods.sunet.predictor import SUNetPredictor

    g = np.random.default_rng(8)
    a, b, c = (g.integers(0, 256, (32, 48, 3), dtype=np.uint8) for _ in range(3))
    pred = SUNetPredictor(model, device="cpu")
    buf = b.copy()
    pred.correct_batch([a], [buf])
    buf[:] = c  # a reader that reuses one array: same object, new frame
    got = pred.correct_batch([buf], [a])[0].image
    want = SUNetPredictor(model, device="cpu").correct_batch([c], [a])[0].image
    assert np.array_equal(got, want)


@pytest.mark.parametrize("c,h,w", [(7, 9, 12), (3, 2, 5), (4, 1, 3)])
def test_subpixel_upconv_equals_upsample_then_conv(c: int, h: int, w: int) -> None:
    from rsfix.model.blocks import UpConv
    from rsfix.model.subpixel import subpixel_for_inference

    torch.manual_seed(c)
    up = UpConv(c)
    torch.nn.init.normal_(up.conv.bias)
    fast = copy.deepcopy(up)
    assert subpixel_for_inference(fast) == 1
    x = torch.randn(2, c, h, w)
    with torch.no_grad():
        torch.testing.assert_close(fast(x), up(x), atol=1e-5, rtol=1e-5)  # borders included
    assert list(fast.state_dict()) == list(up.state_dict())
