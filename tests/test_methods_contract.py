"""Every registered method keeps the one Corrector contract (ptlflow-style: a new method gets
these tests by registering in rsfix.methods.registry)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from rsfix.data.synth import SynthConfig, render_sequence
from rsfix.methods.registry import METHODS, MethodError, build_corrector, method_names
from rsfix.model.checkpoint import save_safetensors
from rsfix.pipeline.stream import correct_frames

NAMES = sorted(METHODS)


@pytest.fixture(scope="module")
def options(official_weights_path: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """Build options per method: random weights for the learned ones (made here, nothing downloaded)."""
    from rsfix.methods.hybrid.corrector import MODEL_NAME
    from rsfix.methods.hybrid.model import HybridNet

    torch.manual_seed(0)
    net = HybridNet((8, 8, 8, 8))
    torch.nn.init.normal_(net.head.weight, std=0.02)
    hybrid = tmp_path_factory.mktemp("hybrid") / "h.safetensors"
    save_safetensors(net.state_dict(), hybrid, model=MODEL_NAME, widths="8,8,8,8")
    return {
        "sunet": {"weights": official_weights_path, "device": "cpu", "precision": "fp32"},
        "hybrid": {"weights": hybrid, "device": "cpu"},
    }


def _frames(width: int, height: int, n: int = 3) -> list[np.ndarray]:
    seq = render_sequence(5, SynthConfig(width=width, height=height, motion="smooth", textures="procedural"), n)
    return [(np.clip(f, 0, 1) * 255 + 0.5).astype(np.uint8) for f in seq["rs"]]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("size", [(37, 29), (9, 8)])
def test_frames_out_match_frames_in(name: str, size: tuple[int, int], options: dict[str, dict]) -> None:
    corrector = build_corrector(name, **options.get(name, {}))
    assert corrector.name == name and corrector.frame_dtype is np.uint8
    # A look-ahead is honoured only through a window call (the pipeline refuses it otherwise).
    assert corrector.lookahead == 0 or callable(getattr(corrector, "correct_window", None))
    desc = corrector.describe()
    assert desc["method"] == name and str(desc["device"]) == str(corrector.device)
    frames = _frames(*size)
    out = list(correct_frames(frames, corrector, want_flow=True))
    assert len(out) == len(frames)
    for c in out:
        assert c.image.shape == (size[1], size[0], 3) and c.image.dtype == np.uint8
        for flow in (c.flow_prev, c.flow_cur):
            assert flow is None or (
                flow.shape == (size[1], size[0], 2) and flow.dtype == np.float32 and np.isfinite(flow).all()
            )
    # The first frame: its own call, same contract.
    first = corrector.correct_first(frames[0], frames[1])
    assert first.image.shape == frames[0].shape and first.image.dtype == np.uint8


@pytest.mark.parametrize("name", NAMES)
def test_deterministic(name: str, options: dict[str, dict]) -> None:
    frames = _frames(48, 32)
    runs = [[c.image for c in correct_frames(frames, build_corrector(name, **options.get(name, {})))] for _ in range(2)]
    assert all(np.array_equal(a, b) for a, b in zip(*runs))


@pytest.mark.parametrize("name", NAMES)
def test_target_options_are_honoured_or_refused_in_one_line(name: str, options: dict[str, dict]) -> None:
    frames = _frames(48, 32)
    for extra in ({"readout": 0.5}, {"target": "middle"}):
        try:
            corrector = build_corrector(name, **options.get(name, {}), **extra)
        except MethodError as e:
            assert METHODS[name].learned and "\n" not in str(e) and "readout" in str(e)
            continue
        out = list(correct_frames(frames, corrector))
        assert len(out) == 3 and out[1].image.shape == frames[1].shape


def test_auto_is_a_registered_method_and_unknown_names_list_the_choices() -> None:
    assert build_corrector("auto").name in METHODS
    with pytest.raises(ValueError, match="choose one of: auto, flow, wobble, jello, accel, video, sunet, hybrid"):
        build_corrector("magic")
    with pytest.raises(ValueError, match="unknown option"):
        build_corrector("flow", speed=3)
    assert method_names()[0] == "auto"


def test_the_python_api_builds_and_streams() -> None:
    import rsfix

    frames = _frames(48, 32)
    out = list(rsfix.correct_frames(frames, rsfix.build_corrector("flow", readout=0.8)))
    assert len(out) == 3
