"""``rsfix.methods.flow.readout``: estimating the readout from the footage (``--readout auto``)."""

from __future__ import annotations

import numpy as np
import pytest

from rsfix.data.synth import Motion, SynthConfig, render_rs_frames
from rsfix.methods.flow.readout import estimate_readout


def _clip(
    gamma: float, motion: Motion, n_frames: int = 30, seed: int = 3, width: int = 320, height: int = 240
) -> list[np.ndarray]:
    """Consecutive RS frames (uint8 RGB) of a simulator scene; only the RS frames are rendered."""
    cfg = SynthConfig(width=width, height=height, gamma=gamma, scene="planes", textures="val")
    return render_rs_frames(seed, cfg, n_frames, motion)


PAN = (0.004, -0.012, 0.008)  # rad per frame (0.2-0.7 deg)


@pytest.mark.parametrize("gamma, freq", [(0.62, 0.45), (0.9, 0.7)])
def test_recovers_readout_of_a_shaking_camera(gamma: float, freq: float) -> None:
    motion = Motion(
        omega=PAN,
        velocity=(0.01, -0.005, 0.0),
        jitter_amp=float(np.deg2rad(0.3)),
        jitter_freq=freq,
        jitter_phase=(0.4, 2.1, 4.0),
    )
    est = estimate_readout(_clip(gamma, motion))
    # One shake frequency f: readout g f / (f + m) gives the same video for every integer m, so
    # the honest answer is the set of aliases (no value), its largest being the truth here.
    candidates = (est.value,) if est.value is not None else est.alternatives
    assert candidates, est.reason
    assert abs(max(candidates) - gamma) <= 0.05, est
    assert est.interval[0] <= gamma <= est.interval[1]
    for m in (1, 2):
        alias = gamma * freq / (freq + m)
        assert est.value is not None or min(abs(a - alias) for a in est.alternatives) <= 0.05, (alias, est)


def test_steady_pan_cannot_tell() -> None:
    est = estimate_readout(_clip(0.7, Motion(omega=PAN, velocity=(0.01, -0.005, 0.0))))
    assert est.value is None
    assert est.reason.startswith("cannot tell")


def test_single_pair_cannot_tell() -> None:
    motion = Motion(omega=PAN, velocity=(0.0, 0.0, 0.0), jitter_amp=float(np.deg2rad(0.4)), jitter_freq=1.5)
    est = estimate_readout(_clip(1.0, motion, n_frames=2, width=160, height=120))
    assert est.value is None and "2 frames" in est.reason


def test_rejects_bad_input() -> None:
    good = np.zeros((64, 64, 3), np.uint8)
    with pytest.raises(ValueError):
        estimate_readout([good])
    with pytest.raises(ValueError):
        estimate_readout([good, np.zeros((64, 64), np.uint8)])
    with pytest.raises(ValueError):
        estimate_readout([good, np.zeros((32, 64, 3), np.uint8)])
    with pytest.raises(ValueError):
        estimate_readout([good, good], frame_step=0)


def _write_folder(frames: list[np.ndarray], folder) -> None:
    import cv2

    folder.mkdir()
    for k, f in enumerate(frames):
        cv2.imwrite(str(folder / f"{k:03d}.png"), f[..., ::-1])


def test_cli_readout_auto_estimates_a_shaking_clip_and_notes_a_steady_pan(tmp_path) -> None:
    import json

    from typer.testing import CliRunner

    from rsfix.cli.main import app

    runner = CliRunner()
    shake = Motion(
        omega=PAN,
        velocity=(0.01, -0.005, 0.0),
        jitter_amp=float(np.deg2rad(0.3)),
        jitter_freq=0.45,
        jitter_phase=(0.4, 2.1, 4.0),
    )
    _write_folder(_clip(0.62, shake), tmp_path / "shake")
    r = runner.invoke(app, ["frames", str(tmp_path / "shake"), "-o", str(tmp_path / "o1"), "-m", "flow", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    # A one-frequency shake: the note names the aliases, the correction takes the slowest shake's.
    assert abs(out["readout"] - 0.62) <= 0.05 and any("slowest shake" in n for n in out["notes"]), out
    assert out["readout_source"] == "estimate" and out["readout_interval"][0] <= 0.62 <= out["readout_interval"][1]
    _write_folder(_clip(0.7, Motion(omega=PAN, velocity=(0.01, -0.005, 0.0)), n_frames=12), tmp_path / "pan")
    r = runner.invoke(app, ["frames", str(tmp_path / "pan"), "-o", str(tmp_path / "o2"), "-m", "flow", "--json"])
    out = json.loads(r.stdout)
    assert out["readout"] == 1.0 and any(n.startswith("readout: cannot tell") for n in out["notes"])
    assert out["readout_source"] == "fallback"
