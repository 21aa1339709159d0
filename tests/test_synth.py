"""The rolling-shutter simulator: timing, exact geometry, ground-truth flows, seeds, textures, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from rsfix.data.synth import Motion, SynthConfig, render_pair, render_sequence

W, H = 96, 64
STILL = Motion(omega=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0))
# A strong handheld-like motion: rotation on all axes, translation (parallax) and jitter.
SHAKY = Motion(
    omega=(0.04, -0.06, 0.03),
    velocity=(0.05, -0.03, 0.02),
    alpha=(0.01, 0.0, -0.01),
    jitter_amp=0.004,
    jitter_freq=2.5,
    jitter_phase=(0.0, 1.0, 2.0),
)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    return float(10.0 * np.log10(1.0 / np.mean((a - b) ** 2)))


def test_zero_motion_makes_rs_equal_gs() -> None:
    out = render_pair(3, SynthConfig(width=W, height=H, textures="procedural"), STILL)
    for key in ("gs_f", "gs_m", "gs_f0"):
        np.testing.assert_allclose(out["rs"][0], out[key], atol=1e-6)
        np.testing.assert_allclose(out["rs"][1], out[key], atol=1e-6)
    assert out["mask"].all() and out["flow_valid"].all()
    np.testing.assert_allclose(out["flow"], 0.0, atol=1e-3)
    assert out["rs"].std() > 0.05, "the scene must be textured"


def test_gamma_zero_makes_rs_a_global_shutter() -> None:
    out = render_pair(4, SynthConfig(width=W, height=H, gamma=0.0, textures="procedural"), SHAKY)
    np.testing.assert_allclose(out["rs"][1], out["gs_f"], atol=1e-5)
    np.testing.assert_allclose(out["rs"][0], out["gs_f0"], atol=1e-5)
    assert np.abs(out["rs"][1] - out["rs"][0]).mean() > 0.02, "the camera moved between the frames"


def test_rows_are_exposed_at_their_scanline_time() -> None:
    # Row y of RS frame k is seen at t = k + gamma * y / H: row 0 of frame 1 is the GS image at
    # t = 1 (gs_f), row H/2 the one at t = 1 + gamma / 2 (gs_m), row 0 of frame 0 gs_f0.
    out = render_pair(5, SynthConfig(width=W, height=H, gamma=0.8, textures="procedural"), SHAKY)
    np.testing.assert_allclose(out["rs"][1][0], out["gs_f"][0], atol=1e-5)
    np.testing.assert_allclose(out["rs"][1][H // 2], out["gs_m"][H // 2], atol=1e-5)
    np.testing.assert_allclose(out["rs"][0][0], out["gs_f0"][0], atol=1e-5)
    assert np.abs(out["rs"][1][H // 2] - out["gs_f"][H // 2]).mean() > 0.02


@pytest.mark.parametrize("gamma", [1.0, 0.6])
def test_pure_rotation_flow_is_the_row_homography(gamma: float) -> None:
    omega = np.array([0.03, -0.05, 0.04])
    motion = Motion(omega=tuple(omega), velocity=(0.0, 0.0, 0.0))
    out = render_pair(6, SynthConfig(width=W, height=H, gamma=gamma, textures="procedural"), motion)
    K = np.array([[W, 0.0, (W - 1) / 2], [0.0, W, (H - 1) / 2], [0.0, 0.0, 1.0]])
    ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
    pix = np.stack([xs, ys, np.ones_like(xs)], axis=-1)
    for k in (0, 1):
        expected = np.empty((H, W, 2))
        for y in range(H):
            # Camera-to-world rotations R(t) = exp(omega (t - 1)); the target (t = 1) is I, so
            # the RS -> GS map of row y is K R_target^T R_row K^-1 = K R_row K^-1.
            r_row, _ = cv2.Rodrigues(omega * (k + gamma * y / H - 1.0))
            q = pix[y] @ (K @ r_row @ np.linalg.inv(K)).T
            expected[y] = q[:, :2] / q[:, 2:]
        inside = (np.abs(expected[..., 0] - (W - 1) / 2) <= W / 2) & (np.abs(expected[..., 1] - (H - 1) / 2) <= H / 2)
        valid = out["flow_valid"][k]
        got = pix[..., :2] + out["flow"][k]
        assert np.abs(got - expected)[valid].max() < 5e-3
        # Pure rotation occludes nothing: valid exactly where the point lands in the image.
        assert (valid != inside).mean() < 0.002
        assert 0.5 < valid.mean() < 1.0


def _sample(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return cv2.remap(
        image,
        xy[..., 0].astype(np.float32),
        xy[..., 1].astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )


def test_ground_truth_flows_reproduce_the_target() -> None:
    w, h = 160, 120
    out = render_pair(7, SynthConfig(width=w, height=h, textures="train"), SHAKY)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    grid = np.stack([xs, ys], axis=-1)
    for t in (0, 1):
        valid = out["flow_valid"][t]
        assert valid.mean() > 0.6
        # The surface point of RS pixel p appears in the GS target at p + flow: sampling the
        # target there must give back the RS colour (bilinear interpolation error only).
        warped = _sample(out["gs_f"], grid + out["flow"][t])
        exact = psnr(warped[valid], out["rs"][t][valid])
        identity = psnr(out["gs_f"][valid], out["rs"][t][valid])
        assert exact > 30.0, exact
        assert exact > identity + 8.0, (exact, identity)


def test_forward_splat_of_rs_with_gt_flow_matches_target() -> None:
    import torch

    from rsfix.ops import forward_splat

    w, h = 160, 120
    out = render_pair(8, SynthConfig(width=w, height=h, textures="procedural"), SHAKY)
    rs = torch.from_numpy(out["rs"][1]).permute(2, 0, 1)[None]
    flow = torch.from_numpy(out["flow"][1]).permute(2, 0, 1)[None]
    keep = torch.from_numpy(out["flow_valid"][1])[None, None].float()
    # Invalid pixels are sent far outside the image so they splat nowhere.
    flow = torch.where(keep.bool(), flow, torch.full_like(flow, -1e4))
    warped, covered = forward_splat(rs, flow)
    sel = (covered[0, 0] > 0).numpy() & out["mask"]
    got = warped[0].permute(1, 2, 0).numpy()[sel]
    assert psnr(got, out["gs_f"][sel]) > 25.0
    assert psnr(got, out["gs_f"][sel]) > psnr(out["rs"][1][sel], out["gs_f"][sel]) + 5.0


def test_mask_marks_target_pixels_seen_by_the_later_rs_frame() -> None:
    w, h = 160, 120
    out = render_pair(9, SynthConfig(width=w, height=h, textures="procedural"), SHAKY)
    # Target pixels hit by a valid flow of RS frame 1 are seen by it: the mask must agree.
    q = np.rint(np.mgrid[0:h, 0:w].transpose(1, 2, 0)[..., ::-1] + out["flow"][1]).astype(int)
    v = out["flow_valid"][1]
    hit = np.zeros((h, w), bool)
    hit[q[v][:, 1], q[v][:, 0]] = True
    assert out["mask"][hit].mean() > 0.99
    assert 0.5 < out["mask"].mean() < 0.99, "strong motion leaves part of the target unseen"


def test_seeds_are_deterministic_and_distinct() -> None:
    cfg = SynthConfig(width=W, height=H)
    a, b, c = render_pair(11, cfg), render_pair(11, cfg), render_pair(12, cfg)
    for key in ("rs", "gs_f", "gs_m", "gs_f0", "mask", "flow", "flow_valid"):
        np.testing.assert_array_equal(a[key], b[key])
    assert a["meta"] == b["meta"]
    assert np.abs(a["rs"] - c["rs"]).mean() > 0.02
    assert json.dumps(a["meta"])  # plain values only


def test_validation_textures_are_disjoint_from_training_textures() -> None:
    train = [render_pair(s, SynthConfig(width=W, height=H, textures="train"))["meta"]["textures"] for s in range(8)]
    val = [render_pair(s, SynthConfig(width=W, height=H, textures="val"))["meta"]["textures"] for s in range(4)]
    train_sources = {t["source"] for m in train for t in m}
    val_sources = {t["source"] for m in val for t in m}
    assert train_sources <= {"bigbuckbunny", "procedural"} and "bigbuckbunny" in train_sources
    assert val_sources == {"bikes"}


def test_motion_presets_and_ranges() -> None:
    for kind in ("smooth", "vibration", "rotation"):
        meta = render_pair(
            13, SynthConfig(width=32, height=32, motion=kind, textures="procedural", max_rotation_deg=4.0)
        )["meta"]
        assert meta["motion_kind"] == kind
        assert max(abs(x) for x in meta["motion"]["omega"]) <= np.deg2rad(4.0)
        assert (meta["motion"]["jitter_amp"] > 0) == (kind == "vibration")
        assert (any(meta["motion"]["velocity"])) == (kind != "rotation")
    gammas = {
        round(
            render_pair(s, SynthConfig(width=32, height=32, gamma=(0.5, 0.9), textures="procedural"))["meta"]["gamma"],
            6,
        )
        for s in range(4)
    }
    assert len(gammas) == 4 and all(0.5 <= g <= 0.9 for g in gammas)
    with pytest.raises(ValueError, match="motion"):
        render_pair(0, SynthConfig(width=32, height=32, motion="wobbly"))
    # The CLI's --motion choices (rsfix synth, train, eval) are a copy; they must stay the simulator's.
    from rsfix.cli.common import MotionPreset as CliMotion
    from rsfix.data.synth import MOTIONS

    assert tuple(m.value for m in CliMotion) == MOTIONS


def test_single_plane_translation_moves_rows_by_their_time_offset() -> None:
    # One fronto-parallel plane, camera translating along x: a row exposed at time t moves by
    # c (1 - t) pixels to reach the target at t = 1, with c = -f v / Z the same for all rows.
    motion = Motion(omega=(0.0, 0.0, 0.0), velocity=(0.2, 0.0, 0.0))
    out = render_pair(14, SynthConfig(width=W, height=H, scene="plane", textures="procedural"), motion)
    assert len(out["meta"]["textures"]) == 1
    c = out["flow"][0][0, W // 2, 0]
    assert c < -0.5
    for k in (0, 1):
        t = k + np.arange(H) / H
        expected = c * (1.0 - t)[:, None]
        valid = out["flow_valid"][k]
        np.testing.assert_allclose(out["flow"][k][..., 0][valid], np.broadcast_to(expected, (H, W))[valid], atol=1e-3)
        np.testing.assert_allclose(out["flow"][k][..., 1][valid], 0.0, atol=1e-3)


def test_render_sequence_frames_and_flows() -> None:
    cfg = SynthConfig(width=48, height=32, gamma=0.0, textures="procedural")
    seq = render_sequence(15, cfg, 4, SHAKY, flows=True)
    assert (
        seq["rs"].shape == (4, 32, 48, 3) and seq["gs_f"].shape == (4, 32, 48, 3) and seq["mask"].shape == (4, 32, 48)
    )
    np.testing.assert_allclose(seq["rs"], seq["gs_f"], atol=1e-5)  # gamma 0: RS frames are GS
    assert not seq["flow_valid"][0].any() and seq["flow_valid"][1:].mean() > 0.5
    assert seq["rs"].dtype == np.float32 and 0.0 <= seq["rs"].min() and seq["rs"].max() <= 1.0


def test_pair_flows_map_each_rs_frame_onto_its_neighbour() -> None:
    # The exact optical flow between consecutive RS frames (each row at its own time): what DIS
    # should find, used to tell optical-flow errors from motion-model errors.
    w, h = 160, 120
    seq = render_sequence(16, SynthConfig(width=w, height=h, gamma=0.8, textures="train"), 3, SHAKY, pair_flows=True)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    grid = np.stack([xs, ys], axis=-1)
    assert not seq["pair_flow_valid"][0].any()
    for k in (1, 2):
        for j, (src, dst) in enumerate(((k - 1, k), (k, k - 1))):
            flow, valid = seq["pair_flow"][k, j], seq["pair_flow_valid"][k, j]
            assert valid.mean() > 0.6
            # Sampling the other RS frame at p + flow gives back this frame's colour at p.
            warped = _sample(seq["rs"][dst], grid + flow)
            exact = psnr(warped[valid], seq["rs"][src][valid])
            assert exact > 30.0, exact
            assert exact > psnr(seq["rs"][dst][valid], seq["rs"][src][valid]) + 8.0
        # Forward then backward returns to the start where both are valid.
        fwd, back = seq["pair_flow"][k, 0], seq["pair_flow"][k, 1]
        back_valid = _sample(seq["pair_flow_valid"][k, 1].astype(np.float32), grid + fwd) > 0.999
        both = seq["pair_flow_valid"][k, 0] & back_valid
        round_trip = fwd + _sample(back, grid + fwd)
        assert np.median(np.abs(round_trip[both])) < 0.05


def test_cli_writes_carla_layout_that_synthfolder_reads(tmp_path: Path) -> None:
    from rsfix.cli.main import app
    from rsfix.data.datasets import SynthFolder

    out = tmp_path / "synth"
    runner = CliRunner()
    args = [
        "synth",
        str(out),
        "--sequences",
        "2",
        "--frames",
        "3",
        "--width",
        "48",
        "--height",
        "32",
        "--gamma",
        "0.5:1",
        "--textures",
        "procedural",
        "--flows",
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    seqs = sorted(p.name for p in out.iterdir())
    assert seqs == ["seq_0000", "seq_0001"]
    names = {p.name for p in (out / "seq_0000").iterdir()}
    for k in range(3):
        assert {f"{k:04d}_rs.png", f"{k:04d}_gs_f.png", f"{k:04d}_gs_m.png", f"{k:04d}_mask.png"} <= names
    assert {"meta.json", "gt_vel.log", "0001_flow.npz", "0002_flow.npz"} <= names
    meta = json.loads((out / "seq_0000" / "meta.json").read_text())
    assert 0.5 <= meta["gamma"] <= 1.0 and "omega" in meta["motion"]
    data = SynthFolder(out)
    assert len(data) == 4
    sample = data[0]
    assert sample["rs"].shape == (2, 3, 32, 48) and sample["flow"].shape == (2, 2, 32, 48)
    # The written target is frame 1's gs_f.
    gs = cv2.imread(str(out / "seq_0000" / "0001_gs_f.png"))[..., ::-1] / 255.0
    np.testing.assert_allclose(sample["gs"].permute(1, 2, 0).numpy(), gs, atol=1e-6)

    again = runner.invoke(app, args)
    assert again.exit_code != 0 and "--force" in again.stderr
    assert runner.invoke(app, args + ["--force"]).exit_code == 0


@pytest.mark.parametrize(
    "bad",
    [["--gamma", "fast"], ["--motion", "wobbly"], ["--frames", "1"], ["--textures", "imagenet"], ["--gamma", "1:0.5"]],
)
def test_cli_bad_arguments_give_one_line_error(tmp_path: Path, bad: list[str]) -> None:
    from rsfix.cli.main import app

    result = CliRunner().invoke(app, ["synth", str(tmp_path / "o"), *bad])
    assert result.exit_code != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rsfix: error:"), result.stderr
    assert not (tmp_path / "o").exists()
