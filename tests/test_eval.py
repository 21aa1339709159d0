"""Evaluation: PSNR / SSIM against hand-computed values, the method runners and ``rsfix eval``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from typer.testing import CliRunner

from rsfix.evaluation.evaluate import IdentityMethod, build_method, evaluate, summarize
from rsfix.evaluation.metrics import (
    C1,
    C2,
    paper_window,
    psnr,
    residual_rms,
    row_residual,
    ssim,
    ssim_paper,
    ssim_paper_map,
    temporal_change,
)


def test_psnr_unmasked_and_masked_like_crm() -> None:
    gt = np.full((4, 6, 3), 0.5)
    pred = gt + 0.1
    assert psnr(pred, gt) == pytest.approx(20.0)  # 10 log10(1 / 0.01)
    mask = np.zeros((4, 6), bool)
    mask[:, :3] = True
    pred[:, 3:] = 0.5 + 0.3  # a larger error outside the mask
    assert psnr(pred, gt, mask) == pytest.approx(20.0)
    assert psnr(pred, gt) == pytest.approx(10 * np.log10(1 / ((0.01 + 0.09) / 2)))
    assert psnr(gt, gt) == float("inf")


def test_row_residual_is_the_per_row_model_error_and_ignores_outliers_and_invalid_pixels() -> None:
    """A per-row shear error (what a wrong readout leaves) shows as that shear; a few wild pixels
    per row (occlusion edges) and invalid pixels do not move it; the temporal change of two
    frames is the mean size of the difference of their curves."""
    h, w = 6, 10
    truth = np.random.default_rng(0).normal(size=(h, w, 2))
    shear = np.stack([0.5 * np.arange(h), np.zeros(h)], 1)  # x error 0, 0.5, ..., 2.5 px by row
    flow = truth + shear[:, None, :]
    flow[:, :2] += 40.0  # two wild pixels per row
    valid = np.ones((h, w), bool)
    valid[:, -3:] = False
    flow[:, -3:] = -1e3  # invalid: never counted
    valid[2] = False  # a row without valid pixels
    curve = row_residual(flow, truth, valid)
    assert np.allclose(np.delete(curve, 2, 0), np.delete(shear, 2, 0))
    assert np.isnan(curve[2]).all()
    assert residual_rms(curve) == pytest.approx(np.sqrt(np.mean(np.delete(shear[:, 0], 2) ** 2)))
    later = curve + np.array([0.3, 0.4])  # the whole curve moved by 0.5 px
    assert temporal_change([curve, later, later]) == pytest.approx(0.25)  # 0.5, then 0
    with pytest.raises(ValueError):
        row_residual(flow[..., :1], truth, valid)


def _luminance(a: float, b: float) -> float:
    """SSIM of two constant images: only the luminance term differs from 1."""
    return (2 * a * b + C1) / (a * a + b * b + C1)


def test_scikit_image_ssim_of_constant_images_is_the_luminance_term() -> None:
    a, b = np.full((16, 16, 3), 0.2), np.full((16, 16, 3), 0.6)
    assert ssim(a, b) == pytest.approx(_luminance(0.2, 0.6), rel=1e-9)
    assert ssim(a, a) == pytest.approx(1.0)


def test_paper_window_is_centred_at_5_5() -> None:
    w = paper_window()
    assert w.shape == (11, 11) and w.sum() == pytest.approx(1.0)
    assert w[5, 5] == pytest.approx(w[6, 6]) and w[5, 5] == pytest.approx(w.max())
    assert w[0, 0] < w[10, 10]  # the window leans toward the bottom-right


def test_paper_ssim_matches_a_torch_conv_reference_with_zero_padding() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.random((20, 24, 3)), rng.random((20, 24, 3))
    w = torch.from_numpy(paper_window())[None, None].repeat(3, 1, 1, 1)
    x, y = (torch.from_numpy(v).permute(2, 0, 1)[None] for v in (a, b))
    f = lambda t: F.conv2d(t, w, padding=5, groups=3)  # noqa: E731 - zero padding, like the official code
    mx, my = f(x), f(y)
    sxx, syy, sxy = f(x * x) - mx**2, f(y * y) - my**2, f(x * y) - mx * my
    ref = ((2 * mx * my + C1) * (2 * sxy + C2)) / ((mx**2 + my**2 + C1) * (sxx + syy + C2))
    assert np.allclose(ssim_paper_map(a, b), ref[0].permute(1, 2, 0).numpy(), atol=1e-10)
    assert ssim_paper(a, b) == pytest.approx(float(ref.mean()))


def test_paper_ssim_of_constant_images_is_the_luminance_term_away_from_the_border() -> None:
    a, b = np.full((32, 32, 3), 0.2), np.full((32, 32, 3), 0.6)
    m = ssim_paper_map(a, b)
    assert m[8:-8, 8:-8] == pytest.approx(np.full((16, 16, 3), _luminance(0.2, 0.6)), rel=1e-9)
    assert ssim_paper(a, a) == pytest.approx(1.0)  # identical images: 1 everywhere, borders included


class Pairs(torch.utils.data.Dataset):
    """Two tiny pairs (50 x 70, not multiples of 16); GT = frame 2 for the first one."""

    def __init__(self) -> None:
        g = torch.Generator().manual_seed(0)
        rs = torch.rand(2, 2, 3, 50, 70, generator=g)
        self.items = [
            {"rs": rs[0], "gs": rs[0, 1].clone(), "mask": torch.ones(1, 50, 70)},
            {"rs": rs[1], "gs": (rs[1, 1] * 0.5).clone(), "mask": torch.ones(1, 50, 70)},
        ]

    def __len__(self) -> int:
        return 2

    def __getitem__(self, i: int) -> dict:
        return self.items[i]


def test_evaluate_scores_identity_and_sunet_at_any_size(tmp_path: Path) -> None:
    from rsfix.model import SUNet
    from rsfix.model.checkpoint import save_safetensors

    torch.manual_seed(0)
    save_safetensors(SUNet().state_dict(), tmp_path / "w.safetensors", dtype=torch.float16)
    sunet = build_method("sunet", weights=tmp_path / "w.safetensors", device="cpu")
    assert sunet.predict(Pairs()[0]["rs"]).shape == (50, 70, 3)
    scores = evaluate(Pairs(), [IdentityMethod(), sunet])
    assert [(s.pair, s.method) for s in scores] == [
        ("pair0000", "identity"),
        ("pair0000", "sunet"),
        ("pair0001", "identity"),
        ("pair0001", "sunet"),
    ]
    assert scores[0].psnr == float("inf") and scores[0].ssim == pytest.approx(1.0)
    summary = summarize(scores)
    # The perfect pair's inf PSNR is left out of the mean; SSIM averages both pairs.
    assert summary["identity"]["psnr"] == pytest.approx(scores[2].psnr)
    assert summary["identity"]["ssim"] == pytest.approx((1.0 + scores[2].ssim) / 2)
    assert summary["identity"]["pairs"] == 2


def test_cli_eval_on_synth_val_json_and_csv(tmp_path: Path) -> None:
    from rsfix.cli.main import app

    csv = tmp_path / "pairs.csv"
    res = CliRunner().invoke(
        app,
        [
            "eval",
            "--synth-val",
            "1",
            "--synth-width",
            "64",
            "--synth-height",
            "48",
            "--method",
            "flow",
            "--json",
            "--csv",
            str(csv),
            "-q",
        ],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert set(out["methods"]) == {"identity", "flow"}
    assert out["methods"]["flow"]["psnr"] > out["methods"]["identity"]["psnr"]  # the flow method corrects RS
    lines = csv.read_text().splitlines()
    assert lines[0] == "pair,subset,method,psnr,psnr_masked,ssim,ssim_paper" and len(lines) == 3


def test_cli_eval_needs_data_and_weights() -> None:
    from rsfix.cli.main import app

    runner = CliRunner()
    res = runner.invoke(app, ["eval", "--method", "flow"])
    expected = "rsfix: error: pass exactly one of --data DIR, --pairs DIR or --synth-val N\n"
    assert res.exit_code == 1 and res.stderr == expected
    res = runner.invoke(app, ["eval", "--method", "sunet", "--synth-val", "1"])
    assert res.exit_code == 1 and "--weights" in res.stderr and res.stdout == ""


def test_cli_eval_scores_the_wobble_model_under_vibration() -> None:
    from rsfix.cli.main import app

    res = CliRunner().invoke(
        app, ["eval", "--synth-val", "1", "--motion", "vibration", "-m", "flow", "-m", "wobble", "--json", "-q"]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)["methods"]
    assert set(out) == {"identity", "flow", "wobble"}
    assert out["wobble"]["psnr"] > out["flow"]["psnr"] + 3.0  # the shake model fixes what constant velocity cannot


def test_eval_pairs_agrees_with_synth_val_and_scores_references(tmp_path: Path) -> None:
    import json
    import shutil

    from rsfix.cli.main import app

    runner = CliRunner()
    pairs = tmp_path / "pairs"
    r = runner.invoke(
        app,
        [
            "synth",
            str(pairs),
            "--layout",
            "pairs",
            "-n",
            "2",
            "--width",
            "96",
            "--height",
            "64",
            "--textures",
            "val",
            "--motion",
            "smooth",
            "--seed",
            str(2**31),
        ],
    )
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in pairs.iterdir()) == ["synth-0000", "synth-0001"]
    # Another method's output next to the truth is scored as a reference: here frame 2 itself.
    for folder in pairs.iterdir():
        shutil.copy(folder / "rs_1.png", folder / "copy_first.png")
        (folder.with_name("other-" + folder.name.split("-")[1])).mkdir()
        for name in ("rs_0.png", "rs_1.png", "gs_first.png"):
            shutil.copy(folder / name, folder.with_name("other-" + folder.name.split("-")[1]) / name)
    r = runner.invoke(app, ["eval", "--pairs", str(pairs), "-m", "flow", "--json", "-q"])
    assert r.exit_code == 0, r.output
    got = json.loads(r.stdout)
    assert set(got["subsets"]) == {"synth", "other"} and got["subsets"]["synth"]["flow"]["pairs"] == 2
    assert got["subsets"]["synth"]["copy"]["psnr"] == pytest.approx(got["subsets"]["synth"]["identity"]["psnr"])
    r = runner.invoke(
        app, ["eval", "--synth-val", "2", "--synth-width", "96", "--synth-height", "64", "-m", "flow", "--json", "-q"]
    )
    same = json.loads(r.stdout)["methods"]
    # The same renders: equal up to the 8-bit rounding of the written truth.
    for m in ("identity", "flow"):
        assert got["subsets"]["synth"][m]["psnr"] == pytest.approx(same[m]["psnr"], abs=0.1)
        assert got["subsets"]["synth"][m]["ssim"] == pytest.approx(same[m]["ssim"], abs=0.005)
    # --target middle scores against gs_middle.png (the "other" folders have none: one error line).
    shutil.rmtree(pairs / "other-0000")
    shutil.rmtree(pairs / "other-0001")
    r = runner.invoke(app, ["eval", "--pairs", str(pairs), "--target", "middle", "-m", "flow", "--json", "-q"])
    middle = json.loads(r.stdout)["methods"]
    assert middle["flow"]["psnr"] > middle["identity"]["psnr"] + 10
    bad = runner.invoke(app, ["eval", "--pairs", str(tmp_path), "-m", "flow"])
    assert bad.exit_code == 1 and "no pair folders" in bad.stderr


def test_eval_takes_the_realistic_presets_and_the_flow_quality(tmp_path: Path) -> None:
    from rsfix.cli.main import app

    runner = CliRunner()
    base = ["eval", "--synth-val", "1", "--synth-width", "96", "--synth-height", "64", "-m", "flow", "--json", "-q"]
    r = runner.invoke(app, [*base, "--realism", "handheld"])
    assert r.exit_code == 0, r.output
    assert "realism=handheld" in json.loads(r.stdout)["data"]
    clean = json.loads(runner.invoke(app, base).stdout)["methods"]["identity"]["psnr"]
    assert json.loads(r.stdout)["methods"]["identity"]["psnr"] != clean  # another scene and capture
    legacy = runner.invoke(app, [*base, "--quality", "legacy"])
    assert legacy.exit_code == 0 and "flow" in json.loads(legacy.stdout)["methods"]
    bad = runner.invoke(app, [*base, "--quality", "ultra"])
    assert bad.exit_code == 1 and "quality" in bad.stderr


def test_eval_readout_auto_resolves_each_pair_and_two_frames_fall_back_to_one(tmp_path: Path) -> None:
    """Pairs never tell their readout (two frames), so auto scores exactly as --readout 1.0 and
    says so; --synth-val renders at a readout and needs a number."""
    import json

    from rsfix.cli.main import app

    runner = CliRunner()
    pairs = tmp_path / "pairs"
    args = ["synth", str(pairs), "--layout", "pairs", "-n", "2", "--width", "96", "--height", "64"]
    r = runner.invoke(app, [*args, "--textures", "val", "--motion", "smooth", "--seed", "5"])
    assert r.exit_code == 0, r.output
    runs = {}
    for readout in ("auto", "1.0", "0.5"):
        r = runner.invoke(app, ["eval", "--pairs", str(pairs), "-m", "flow", "--readout", readout, "--json", "-q"])
        assert r.exit_code == 0, r.output
        runs[readout] = json.loads(r.stdout)
    assert runs["auto"]["readout"] == "auto" and runs["auto"]["readout_resolved"] == ["flow: 2 pairs fallback 1.00"]
    assert runs["auto"]["methods"]["flow"] == runs["1.0"]["methods"]["flow"]
    assert runs["auto"]["methods"]["flow"]["psnr"] != runs["0.5"]["methods"]["flow"]["psnr"]
    bad = runner.invoke(app, ["eval", "--synth-val", "2", "--readout", "auto"])
    assert bad.exit_code == 1 and "give --readout a number" in bad.stderr
    for text, says in (("24ms", "auto or a fraction"), ("2", "in [0, 1]")):
        bad = runner.invoke(app, ["eval", "--pairs", str(pairs), "-m", "flow", "--readout", text])
        assert bad.exit_code == 1 and says in bad.stderr and "Traceback" not in bad.output, bad.output
