"""Proof of fidelity: rsfix's SUNet reproduces the authors' network on the golden fixture."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from rsfix.model.checkpoint import load_sunet

FIXTURES = Path(__file__).parent / "fixtures"


def test_official_checkpoint_reproduces_golden_outputs(official_weights_path: Path, golden_pair) -> None:
    model, info = load_sunet(official_weights_path)
    assert info.kind == "official-pth"
    a, b = (torch.from_numpy(x).permute(2, 0, 1)[None].float() / 255 for x in golden_pair)
    with torch.no_grad():
        ours = model(a, b).official_order()
    golden = np.load(FIXTURES / "golden.npz")
    assert set(golden.files) == set(ours)
    for name in golden.files:
        err = np.abs(ours[name].numpy() - golden[name])
        assert ours[name].shape == golden[name].shape, name
        if name.startswith("mask"):
            assert np.array_equal(ours[name].numpy(), golden[name]), name
            continue
        assert np.mean(err <= 1e-3) >= 0.999, f"{name}: {np.mean(err > 1e-3):.2%} of values off by > 1e-3"
        assert err.mean() <= 1e-5, f"{name}: mean abs error {err.mean():.2e}"


def test_golden_flows_are_large_enough_to_exercise_the_warp() -> None:
    # Guard against a fixture that would pass with a broken warp: flows reach many pixels.
    golden = np.load(FIXTURES / "golden.npz")
    assert np.abs(golden["flow_0"]).max() > 5
