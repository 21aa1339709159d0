"""The shipped SUNet model (weights/rsfix-sunet-synth.safetensors) and what --method auto does with it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from media import make_clip
from typer.testing import CliRunner

from rsfix.cli.main import app
from rsfix.methods.registry import SUNET_WEIGHTS_NAME, default_weights_path
from rsfix.methods.sunet.predictor import load_model
from rsfix.model.checkpoint import read_weights

SHIPPED = Path(__file__).resolve().parents[1] / "weights" / SUNET_WEIGHTS_NAME
runner = CliRunner()


@pytest.fixture
def shipped(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    monkeypatch.delenv("RSFIX_WEIGHTS", raising=False)
    assert default_weights_path() == SHIPPED  # a source checkout finds the shipped file by itself
    return read_weights(SHIPPED)[1].metadata


def test_shipped_file_is_a_small_fp16_sunet_with_a_model_card(shipped: dict[str, str]) -> None:
    assert SHIPPED.stat().st_size <= 25e6
    sd, info = read_weights(SHIPPED)
    assert info.parameters == 10_800_698 and all(t.dtype == torch.float16 for t in sd.values())
    assert shipped["auto_method"] in ("sunet", "flow") and shipped["target"] == "first" and shipped["readout"] == "1.0"
    assert "train" in shipped["training_data"] and "skimage" not in shipped["training_data"]
    model, _ = load_model()  # no path: the shipped model
    a, b = (torch.rand(1, 3, 32, 48, generator=torch.Generator().manual_seed(i)) for i in (0, 1))
    with torch.no_grad():
        assert torch.isfinite(model(a, b).image).all()


def test_auto_follows_the_model_card_and_sunet_says_when_flow_is_better(
    shipped: dict[str, str], tmp_path: Path
) -> None:
    clip = make_clip(tmp_path / "in.mkv", size="64x48", frames=3, source="mandelbrot", pix_fmt="yuv444p")
    r = runner.invoke(app, ["correct", str(clip), "-o", str(tmp_path / "auto.mkv"), "--json", "-q"])
    assert r.exit_code == 0, r.output
    # Without a learned model that measured better, auto falls back to the flow method with
    # the video motion model (the best measured, docs/flow-method.md).
    assert json.loads(r.stdout)["method"] == ("sunet" if shipped["auto_method"] == "sunet" else "video")
    r = runner.invoke(
        app, ["correct", str(clip), "-o", str(tmp_path / "sunet.mkv"), "--method", "sunet", "--json", "-q"]
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["method"] == "sunet" and Path(out["weights"]) == SHIPPED
    worse = shipped["auto_method"] != "sunet"
    assert any("measured below the flow method" in n for n in out["notes"]) == worse
    assert np.isfinite(out["fps"])


def test_weights_info_says_what_auto_really_runs(shipped: dict[str, str]) -> None:
    r = runner.invoke(app, ["weights", "info", str(SHIPPED)])
    assert r.exit_code == 0, r.output
    expected = "sunet" if shipped["auto_method"] == "sunet" else "video"
    assert f"rsfix correct --method auto runs {expected}" in r.stdout
