"""The realistic simulator presets (rsfix.data.realism): determinism, old presets untouched,
degradations present on the RS frames only, multi-frequency shake in pairs and sequences."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest

from rsfix.data.realism import PRESETS, RealismParams
from rsfix.data.render import rotation_vector
from rsfix.data.synth import (
    Motion,
    SynthConfig,
    render_pair,
    render_sequence,
)

W, H = 64, 48
KINDS = ("driving", "handheld")


def _clean_params(kind: str, **over: object) -> RealismParams:
    """The preset with every degradation switched off (then ``over`` applied)."""
    off = {
        "noise": (0.0, 0.0),
        "row_noise": (0.0, 0.0),
        "defocus": (0.0, 0.0),
        "exposure": (0.0, 0.0),
        "jpeg": None,
        "gain_drift": 0.0,
        "wb_drift": 0.0,
    }
    return dataclasses.replace(PRESETS[kind], **{**off, **over})


def _digest(out: dict) -> str:
    h = hashlib.sha256()
    for k in ("rs", "gs_f", "gs_m", "gs_f0", "mask", "flow", "flow_valid"):
        if k in out:
            h.update(np.ascontiguousarray(out[k]).tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize(
    "motion,digest",
    # Recorded with main at f46e446 (before rsfix.data.realism existed): the clean presets must
    # render bit-identically. A numpy/OpenCV upgrade that changes float rounding changes these
    # too; re-record them from the pre-realism code, never from the code under test.
    [
        ("smooth", "fad065d4f5725d9b"),
        ("vibration", "f8c0c9cf10a8a53c"),
        ("rotation", "686745d4978973dd"),
        ("mixed", "baf8433f850761ce"),
    ],
)
def test_clean_presets_render_bit_identically(motion: str, digest: str) -> None:
    out = render_pair(1, SynthConfig(width=48, height=32, motion=motion, textures="procedural"))
    assert _digest(out) == digest
    assert "rs_clean" not in out and "degradation" not in out["meta"]


def test_clean_sequence_renders_bit_identically() -> None:
    out = render_sequence(2, SynthConfig(width=48, height=32, motion="vibration", textures="procedural"), 3, flows=True)
    assert _digest(out) == "af9fd4fd808cba72"


@pytest.mark.parametrize("kind", KINDS)
def test_realistic_pairs_are_deterministic_and_distinct(kind: str) -> None:
    cfg = SynthConfig(width=W, height=H, realism=kind, textures="procedural")
    a, b, c = render_pair(21, cfg), render_pair(21, cfg), render_pair(22, cfg)
    for key in ("rs", "rs_clean", "gs_f", "gs_m", "mask", "flow", "flow_valid"):
        np.testing.assert_array_equal(a[key], b[key])
    assert a["meta"] == b["meta"] and json.dumps(a["meta"])  # plain values only
    assert a["meta"]["realism"] == kind and a["meta"]["degradation"]["noise"] > 0
    assert np.abs(a["rs"] - c["rs"]).mean() > 0.02
    # Decoded-video frames: 8-bit values.
    assert np.abs(a["rs"] * 255 - np.rint(a["rs"] * 255)).max() < 1e-3


@pytest.mark.parametrize("kind", KINDS)
def test_degradations_touch_the_rs_frames_only(kind: str) -> None:
    base = SynthConfig(width=W, height=H, realism=kind, textures="procedural")
    clean = render_pair(23, dataclasses.replace(base, realism_params=_clean_params(kind)))
    noisy = render_pair(23, dataclasses.replace(base, realism_params=_clean_params(kind, noise=(6.0, 6.0))))
    # Without degradations the RS frames are the exact renders, rounded to 8 bits.
    assert np.abs(clean["rs"] - clean["rs_clean"]).max() <= 0.5 / 255 + 1e-6
    # Noise raises the RS-vs-exact difference to about its std (6 levels at mid grey) ...
    err = (noisy["rs"] - noisy["rs_clean"]) * 255
    assert 3.0 < err.std() < 9.0, err.std()
    # ... and leaves the scene, the GS truth and the ground-truth flows as they were.
    for key in ("rs_clean", "gs_f", "gs_m", "gs_f0", "mask", "flow"):
        np.testing.assert_array_equal(clean[key], noisy[key])


def test_exposure_drift_jpeg_and_motion_blur_are_present() -> None:
    base = SynthConfig(width=W, height=H, realism="handheld", textures="procedural")
    ref = render_pair(24, dataclasses.replace(base, realism_params=_clean_params("handheld")))
    # Exposure drift: log gain linear in the row time, 1 at the GS target time (frame 1, row 0).
    gain = render_pair(24, dataclasses.replace(base, realism_params=_clean_params("handheld", gain_drift=0.2)))
    rate = gain["meta"]["degradation"]["gain_rate"]
    ratio0 = gain["rs"][0].mean() / ref["rs"][0].mean()
    assert abs(np.log(ratio0) - (-np.mean(rate) * 0.5)) < 0.05  # frame 0 sits ~1 frame before the target
    np.testing.assert_allclose(gain["rs"][1][0], ref["rs"][1][0], atol=1.5 / 255)
    # JPEG: 8x8 blocks; a low quality changes the frames, far more than rounding does.
    jpeg = render_pair(24, dataclasses.replace(base, realism_params=_clean_params("handheld", jpeg=(20, 20))))
    assert np.abs(jpeg["rs"] - ref["rs"]).mean() > 2.0 / 255
    # Motion blur averages sub-exposures: the frame gets smoother (lower gradient energy).
    blur = render_pair(
        24, dataclasses.replace(base, realism_params=_clean_params("handheld", exposure=(0.5, 0.5), blur_samples=3))
    )
    grad = lambda im: float(np.abs(np.diff(im, axis=1)).mean())  # noqa: E731
    assert grad(blur["rs"][1]) < 0.9 * grad(ref["rs"][1])
    np.testing.assert_array_equal(blur["gs_f"], ref["gs_f"])


def test_shake_spectrum_has_its_own_frequency_per_axis() -> None:
    freqs = (0.5, 1.25, 2.0)
    motion = Motion(
        omega=(0.0, 0.0, 0.0),
        velocity=(0.0, 0.0, 0.0),
        shake_amp=((0.003, 0.002, 0.001),),
        shake_freq=(freqs,),
        shake_phase=((0.0, 1.0, 2.0),),
    )
    t = np.arange(8 * 64) / 64.0  # 8 frame periods, 64 samples each
    r = rotation_vector(motion, t, t_ref=1.0)
    assert np.abs(r[64]).max() < 1e-12  # zero at t_ref
    spectrum = np.abs(np.fft.rfft(r - r.mean(axis=0), axis=0))
    peaks = np.fft.rfftfreq(len(t), d=1 / 64.0)[spectrum.argmax(axis=0)]
    np.testing.assert_allclose(peaks, freqs)
    # Sampled presets: 1-3 components, each axis drawing its own frequencies in the range.
    for seed in range(4):
        m = render_pair(seed, SynthConfig(width=32, height=24, realism="handheld", textures="procedural"))["meta"][
            "motion"
        ]
        f = np.asarray(m["shake_freq"])
        assert f.ndim == 2 and f.shape[1] == 3 and 1 <= f.shape[0] <= 3
        assert ((f >= 0.5) & (f <= 2.0)).all() and len(np.unique(f[0])) == 3


def test_shake_moves_pairs_and_sequences() -> None:
    # One trajectory definition (rotation_vector) for render_pair and render_sequence: the shake
    # (0.02 rad ~ 1.3 px at this focal length) moves the ground-truth flows of both.
    cfg = SynthConfig(width=W, height=H, textures="procedural")
    calm = Motion(omega=(0.01, -0.02, 0.0), velocity=(0.02, 0.0, 0.0))
    shaken = dataclasses.replace(
        calm, shake_amp=((0.02, 0.02, 0.02),), shake_freq=((0.7, 1.3, 1.9),), shake_phase=((0.0, 0.5, 1.0),)
    )
    pair = lambda m: render_pair(25, cfg, m)["flow"][0]  # noqa: E731
    seq = lambda m: render_sequence(25, cfg, 3, m, flows=True)["flow"][2, 0]  # noqa: E731
    for flow in (pair, seq):
        shift = np.abs(flow(shaken) - flow(calm)).mean()
        assert 0.3 < shift < 5.0, shift


@pytest.mark.parametrize("kind", KINDS)
def test_realistic_sequences_degrade_every_frame(kind: str) -> None:
    cfg = SynthConfig(width=W, height=H, realism=kind, textures="procedural")
    a = render_sequence(26, cfg, 3)
    b = render_sequence(26, cfg, 3)
    np.testing.assert_array_equal(a["rs"], b["rs"])
    assert a["rs_clean"].shape == a["rs"].shape == (3, H, W, 3)
    diffs = [np.abs(a["rs"][k] - a["rs_clean"][k]).mean() for k in range(3)]
    assert min(diffs) > 0.2 / 255
    # Each frame has its own noise: the residuals of two frames are not the same field.
    r0, r1 = a["rs"][0] - a["rs_clean"][0], a["rs"][1] - a["rs_clean"][1]
    assert abs(np.corrcoef(r0.ravel(), r1.ravel())[0, 1]) < 0.5


def test_unknown_realism_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown realism"):
        render_pair(0, SynthConfig(width=W, height=H, realism="cinematic"))


def test_cli_writes_realistic_sequences(tmp_path) -> None:
    import cv2
    from typer.testing import CliRunner

    from rsfix.cli.main import app
    from rsfix.cli.synth import REALISM_CHOICES
    from rsfix.data.synth import REALISMS

    assert REALISM_CHOICES == REALISMS  # the CLI's copy must stay the simulator's
    res = CliRunner().invoke(
        app,
        [
            "synth",
            str(tmp_path),
            "-n",
            "1",
            "--frames",
            "2",
            "--width",
            "48",
            "--height",
            "32",
            "--textures",
            "procedural",
            "--realism",
            "handheld",
        ],
    )
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "seq_0000" / "meta.json").read_text())
    assert meta["realism"] == "handheld" and meta["degradation"]["noise"] > 0
    assert cv2.imread(str(tmp_path / "seq_0000" / "0001_rs.png")).shape == (32, 48, 3)
