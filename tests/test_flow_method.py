"""The classical flow method (``--method flow``) on exact rolling-shutter renderings.

Pairs come from ``rsfix.data.synth`` (training textures, 160x120): a textured plane seen by a
camera rotating at constant velocity, rendered row by row at each row's capture time. The
training set, not the validation one, so that these tests never look at evaluation data.
"""

from __future__ import annotations

import numpy as np
import pytest
from skimage.metrics import peak_signal_noise_ratio

from rsfix.data.synth import SynthConfig, render_pair
from rsfix.methods.base import Correction
from rsfix.methods.flow import FlowCorrector, FlowMethodConfig, correct_pair_flow, run_flow_method
from rsfix.methods.flow.wobble import MAX_SKIP, VibrationSchedule

W, H = 160, 120


def _u8(img: np.ndarray) -> np.ndarray:
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _psnr(gt: np.ndarray, img: np.ndarray) -> float:
    return float(peak_signal_noise_ratio(gt, img, data_range=1.0))


def _pair(seed: int, gamma: float = 1.0, width: int = W, height: int = H) -> dict:
    return render_pair(
        seed, SynthConfig(width=width, height=height, gamma=gamma, motion="rotation", scene="plane", textures="train")
    )


@pytest.fixture(scope="module")
def rotation_pairs() -> list[dict]:
    return [_pair(seed) for seed in (1, 2, 3)]


def test_recovers_global_shutter_frame_that_identity_misses(rotation_pairs: list[dict]) -> None:
    for pair in rotation_pairs:
        prev, cur = _u8(pair["rs"][0]), _u8(pair["rs"][1])
        out = correct_pair_flow(prev, cur)
        method = _psnr(pair["gs_f"], out.image.astype(np.float32) / 255.0)
        identity = _psnr(pair["gs_f"], cur.astype(np.float32) / 255.0)
        assert method >= identity + 8.0, (method, identity)
        assert method >= 28.0, method


def correct_pair_flow_float(
    prev: np.ndarray, cur: np.ndarray, cfg: FlowMethodConfig = FlowMethodConfig(), want_flow: bool = False
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The method's HxWx3 float32 [0, 1] image (its uint8 result / 255) and flows."""
    r = run_flow_method(prev, cur, cfg, want_flow=want_flow)
    return r.image.astype(np.float32) / np.float32(255.0), r.flow_prev, r.flow_cur


def test_zero_readout_is_a_global_shutter_no_op(rotation_pairs: list[dict]) -> None:
    prev, cur = _u8(rotation_pairs[0]["rs"][0]), _u8(rotation_pairs[0]["rs"][1])
    out = correct_pair_flow(prev, cur, FlowMethodConfig(readout=0.0))
    np.testing.assert_array_equal(out.image, cur)
    assert not out.flow_prev.any() and not out.flow_cur.any()
    # The limit of a vanishing readout gives (almost) the same frame back through the full
    # machinery: nothing moves, frame 1 is captured at the target time.
    tiny, _, _ = correct_pair_flow_float(prev, cur, FlowMethodConfig(readout=1e-6))
    assert _psnr(cur.astype(np.float32) / 255.0, tiny) > 40.0


def test_matching_readout_beats_wrong_readout() -> None:
    for seed in (4, 5):
        pair = _pair(seed, gamma=0.5)
        prev, cur = _u8(pair["rs"][0]), _u8(pair["rs"][1])
        right, _, _ = correct_pair_flow_float(prev, cur, FlowMethodConfig(readout=0.5))
        wrong, _, _ = correct_pair_flow_float(prev, cur, FlowMethodConfig(readout=1.0))
        assert _psnr(pair["gs_f"], right) > _psnr(pair["gs_f"], wrong) + 3.0


def test_target_selects_first_or_middle_scanline(rotation_pairs: list[dict]) -> None:
    for pair in rotation_pairs:
        prev, cur = _u8(pair["rs"][0]), _u8(pair["rs"][1])
        first, _, _ = correct_pair_flow_float(prev, cur, FlowMethodConfig(target="first"))
        middle, _, _ = correct_pair_flow_float(prev, cur, FlowMethodConfig(target="middle"))
        assert _psnr(pair["gs_f"], first) > _psnr(pair["gs_m"], first) + 3.0
        assert _psnr(pair["gs_m"], middle) > _psnr(pair["gs_f"], middle) + 3.0


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"readout": -0.1}, "readout"),
        ({"readout": 1.5}, "readout"),
        ({"readout": float("nan")}, "readout"),
        ({"target": "last"}, "target"),
        ({"preset": "slow"}, "preset"),
        ({"consistency_px": 0.0}, "consistency_px"),
        ({"patch_stride": 0}, "patch_stride"),
        ({"motion": "jelly"}, "motion model"),
        ({"motion": "wobble", "focal_px": -5.0}, "focal_px"),
    ],
)
def test_bad_knobs_raise_clear_value_errors(kwargs: dict, words: str) -> None:
    with pytest.raises(ValueError, match=words) as err:
        FlowMethodConfig(**kwargs)
    assert "\n" not in str(err.value)


def test_output_contract_on_odd_sizes() -> None:
    pair = _pair(7, width=161, height=119)
    prev, cur = _u8(pair["rs"][0]), _u8(pair["rs"][1])
    corrector = FlowCorrector(FlowMethodConfig())
    assert corrector.name == "flow"
    with_flow, without = (
        corrector.correct_batch([prev, prev], [cur, cur], want_flow=True),
        corrector.correct_batch([prev], [cur]),
    )
    assert len(with_flow) == 2 and len(without) == 1
    for out in (*with_flow, *without):
        assert isinstance(out, Correction)
        assert out.image.shape == (119, 161, 3) and out.image.dtype == np.uint8
    for out in with_flow:
        for flow in (out.flow_prev, out.flow_cur):
            assert flow.shape == (119, 161, 2) and flow.dtype == np.float32 and np.isfinite(flow).all()
    assert without[0].flow_prev is None and without[0].flow_cur is None
    np.testing.assert_array_equal(with_flow[0].image, without[0].image)  # deterministic
    # Frame 1 moves to the first scanline of its own capture: its top row barely moves,
    # frame 0 (a whole period earlier) moves much more.
    f = with_flow[0]
    assert np.abs(f.flow_cur[:3]).mean() < 0.2 * np.abs(f.flow_prev[:3]).mean()
    assert (
        _psnr(pair["gs_f"], f.image.astype(np.float32) / 255.0)
        > _psnr(pair["gs_f"], cur.astype(np.float32) / 255.0) + 5.0
    )


def test_rejects_wrong_frames() -> None:
    cur = np.zeros((12, 16, 3), np.uint8)
    with pytest.raises(ValueError, match="uint8"):
        correct_pair_flow(cur.astype(np.float32), cur)
    with pytest.raises(ValueError, match="differ"):
        correct_pair_flow(np.zeros((12, 18, 3), np.uint8), cur)
    with pytest.raises(ValueError, match="frames"):
        FlowCorrector().correct_batch([cur], [cur, cur])


def test_constant_velocity_displacement_matches_closed_form() -> None:
    from rsfix.methods.flow.timing import displacement_to_target, target_time

    h, w, u, gamma = 10, 4, 6.0, 0.5
    ys = np.arange(h, dtype=np.float32)[:, None]
    # Horizontal image motion of u px per frame period: rows of both frames are a whole
    # period apart, so frame 0 row y (captured at gamma*y/H) moves u*(tau - gamma*y/H).
    f01 = np.zeros((h, w, 2), np.float32)
    f01[..., 0] = u
    for target in ("first", "middle"):
        tau = target_time(target, gamma)
        d0 = displacement_to_target(f01, 0, gamma, tau)
        d1 = displacement_to_target(-f01, 1, gamma, tau)
        np.testing.assert_allclose(d0[..., 0], np.broadcast_to(u * (tau - gamma * ys / h), (h, w)), rtol=1e-6)
        np.testing.assert_allclose(
            d1[..., 0], np.broadcast_to(u * (tau - 1 - gamma * ys / h), (h, w)), rtol=1e-6, atol=1e-6
        )
        assert not d0[..., 1].any() and not d1[..., 1].any()
    assert target_time("middle", gamma) == pytest.approx(1.25)


def test_a_correction_of_the_motion_model_enters_through_the_warp() -> None:
    """The pipeline's steps (estimate_flows, warp_frames, fuse_frames) take a correction of the
    constant-velocity displacements (how wobble and scripts/oracle_row_correction.py plug in):
    zero changes nothing; the simulator's exact residual under vibration, where constant
    velocity fails, lifts PSNR well above the method's own."""
    from rsfix.methods.flow.flows import dis_for, estimate_flows
    from rsfix.methods.flow.warp import fuse_frames, warp_frames

    d = render_pair(7, SynthConfig(width=W, height=H, motion="vibration", textures="train"))
    prev, cur = _u8(d["rs"][0]), _u8(d["rs"][1])
    cfg = FlowMethodConfig()
    base = run_flow_method(prev, cur, cfg, keep_parts=True)
    flows = estimate_flows(prev, cur, cfg, dis_for(cfg))
    fill = cfg.fill_px / flows.f01.shape[0]

    def with_extra(extra: list[np.ndarray] | None) -> np.ndarray:
        warped, weight, holes, *_ = warp_frames(prev, cur, flows.f01, flows.f10, 1.0, 1.0, 1.0, extra, fill)
        return fuse_frames(warped, weight, holes)[0]

    zeros = [np.zeros_like(base.flow_prev), np.zeros_like(base.flow_cur)]
    assert np.array_equal(with_extra(zeros), base.image) and np.array_equal(with_extra(None), base.image)
    residual = [
        np.where(d["flow_valid"][k][..., None], d["flow"][k] - f, 0.0).astype(np.float32)
        for k, f in enumerate((base.flow_prev, base.flow_cur))
    ]
    exact = with_extra(residual).astype(np.float32) / 255.0
    assert _psnr(d["gs_f"], exact) > _psnr(d["gs_f"], base.image.astype(np.float32) / 255.0) + 5.0
    # The parts' float image is exactly the uint8 result / 255.
    assert np.array_equal(base.parts.image, base.image.astype(np.float32) * np.float32(1 / 255))


def _vibrating_pair(seed: int, freq: float, width: int = 320, height: int = 240) -> dict:
    """A plane seen by a camera turning at constant velocity plus a 0.5-degree jitter of ``freq``
    cycles per frame (what a handheld or drone camera does within a frame's readout)."""
    from rsfix.data.synth import Motion

    motion = Motion(
        omega=(0.02, -0.03, 0.01),
        velocity=(0.0, 0.0, 0.0),
        jitter_amp=float(np.deg2rad(0.5)),
        jitter_freq=freq,
        jitter_phase=(0.3, 1.9, 4.0),
    )
    return render_pair(seed, SynthConfig(width=width, height=height, scene="plane", textures="train"), motion=motion)


@pytest.mark.parametrize("freq", [1.6, 3.3])
def test_wobble_model_finds_the_vibration_and_undoes_the_jello(freq: float) -> None:
    """Constant velocity cannot describe a camera shaking within a frame; the fitted rotation
    trajectory finds the shake's frequency and corrects far better."""
    from rsfix.methods.flow.flows import dis_for, estimate_flows, fb_error
    from rsfix.methods.flow.geometry import pixel_grid
    from rsfix.methods.flow.wobble import fit_wobble

    d = _vibrating_pair(11, freq)
    prev, cur = _u8(d["rs"][0]), _u8(d["rs"][1])
    plain, _, plain_flow = correct_pair_flow_float(prev, cur, want_flow=True)
    image, _, flow_cur = correct_pair_flow_float(
        prev, cur, FlowMethodConfig.quality("balanced", motion="wobble"), want_flow=True
    )
    constant, wobble = _psnr(d["gs_f"], plain), _psnr(d["gs_f"], image)
    assert wobble > constant + 5.0, (wobble, constant)
    # The returned undistortion flows are the wobble model's: much closer to the simulator's exact ones.
    valid = d["flow_valid"][1]
    err, err_plain = (np.median(np.linalg.norm(f - d["flow"][1], axis=-1)[valid]) for f in (flow_cur, plain_flow))
    assert err < 0.5 * err_plain, (err, err_plain)
    cfg = FlowMethodConfig.quality("balanced", motion="wobble")
    flows = estimate_flows(prev, cur, cfg, dis_for(cfg))
    f01, f10 = flows.full()
    grid = pixel_grid(*f01.shape[:2])
    fit = fit_wobble(f01, f10, flows.grey, 1.0, fb=(fb_error(f01, f10, grid), fb_error(f10, f01, grid)))
    assert fit.freq == pytest.approx(freq, abs=0.1)


def test_wobble_model_leaves_steady_motion_to_constant_velocity(rotation_pairs: list[dict]) -> None:
    """Without vibration the fit accepts no jitter term and the result is exactly the
    constant-velocity method's (no smooth-motion pair gets worse)."""
    for pair in rotation_pairs:
        prev, cur = _u8(pair["rs"][0]), _u8(pair["rs"][1])
        plain = correct_pair_flow(prev, cur)
        wobble = correct_pair_flow(prev, cur, FlowMethodConfig.quality("balanced", motion="wobble"))
        assert np.array_equal(plain.image, wobble.image)


def _fitted(s: VibrationSchedule, pairs: int) -> list[bool]:
    """Which of the next ``pairs`` pairs the schedule fits, every fit finding nothing."""
    fitted = []
    for _ in range(pairs):
        fitted.append(s.take())
        if fitted[-1]:
            s.record(False)
    return fitted


def test_vibration_schedule_fits_every_shaking_pair_and_backs_off_on_steady_footage() -> None:
    """Steady footage from the start: a fit that finds nothing leaves out MAX_SKIP pairs. A
    pair with vibration brings back a fit on every pair, so vibration that starts mid-clip is
    taken up within MAX_SKIP pairs; once it stops, the gaps grow 1, 2, 4, then MAX_SKIP."""
    s = VibrationSchedule()
    fitted = _fitted(s, 40)
    assert fitted[0] and set(np.diff(np.flatnonzero(fitted)) - 1) == {MAX_SKIP}
    waited = 0
    while not s.take():  # the shake starts: it is fitted within MAX_SKIP pairs...
        waited += 1
    assert waited <= MAX_SKIP
    s.record(True)
    for _ in range(10):  # ...and then on every pair while it lasts
        assert s.take()
        s.record(True)
    gaps = np.diff(np.flatnonzero(_fitted(s, 40))) - 1  # it stops: the fit retries soon, then less often
    assert list(gaps[:4]) == [1, 2, 4, MAX_SKIP] and set(gaps[4:]) == {MAX_SKIP}


def test_wobble_video_corrects_every_shaking_frame_like_its_pairs() -> None:
    """Through the streaming pipeline, a clip that shakes throughout is corrected with the
    vibration model on every frame: each output equals the two-frame wobble result of its pair,
    and beats constant velocity."""
    from rsfix.data.synth import Motion, render_sequence
    from rsfix.pipeline.stream import correct_frames

    motion = Motion(
        omega=(0.02, -0.03, 0.01),
        velocity=(0.0, 0.0, 0.0),
        jitter_amp=float(np.deg2rad(0.5)),
        jitter_freq=2.4,
        jitter_phase=(0.3, 1.9, 4.0),
    )
    clip = render_sequence(11, SynthConfig(width=320, height=240, scene="plane", textures="train"), 5, motion)
    frames = [_u8(f) for f in clip["rs"]]
    cfg = FlowMethodConfig.quality("balanced", motion="wobble")
    out = [c.image for c in correct_frames(frames, FlowCorrector(cfg))]
    for k in range(1, len(frames)):
        pair = run_flow_method(frames[k - 1], frames[k], cfg, want_flow=False).image
        assert np.array_equal(out[k], pair), k
        plain = correct_pair_flow(frames[k - 1], frames[k]).image
        gs = clip["gs_f"][k]
        assert _psnr(gs, out[k] / 255.0) > _psnr(gs, plain / 255.0) + 3.0, k


def test_wobble_fits_every_independent_pair(rotation_pairs: list[dict]) -> None:
    """Pairs that do not continue each other (``rsfix eval`` scores a set of independent pairs
    with one corrector) are each fitted: a shaking pair after steady ones still gets its jello
    removed, exactly as on its own."""
    cfg = FlowMethodConfig.quality("balanced", motion="wobble")
    corrector = FlowCorrector(cfg)
    for pair in rotation_pairs:  # steady: the fit finds nothing (a video would then skip pairs)
        corrector.correct_batch([_u8(pair["rs"][0])], [_u8(pair["rs"][1])])
    d = _vibrating_pair(11, 2.4)
    prev, cur = _u8(d["rs"][0]), _u8(d["rs"][1])
    out = corrector.correct_batch([prev], [cur])[0].image
    assert np.array_equal(out, run_flow_method(prev, cur, cfg, want_flow=False).image)
    assert _psnr(d["gs_f"], out / 255.0) > _psnr(d["gs_f"], correct_pair_flow(prev, cur).image / 255.0) + 3.0


@pytest.mark.parametrize(
    ("size", "cfg"),
    [
        ((161, 119), {}),
        ((161, 119), {"target": "middle"}),
        ((161, 119), {"target_frame": 0}),
        ((9, 8), {}),
    ],
)
def test_wobble_output_contract_on_odd_and_tiny_sizes(size: tuple[int, int], cfg: dict) -> None:
    d = _vibrating_pair(12, 2.4, *size)
    prev, cur = _u8(d["rs"][0]), _u8(d["rs"][1])
    out = correct_pair_flow(prev, cur, FlowMethodConfig.quality("balanced", motion="wobble", **cfg), want_flow=True)
    assert out.image.shape == (size[1], size[0], 3) and out.image.dtype == np.uint8
    for flow in (out.flow_prev, out.flow_cur):
        assert flow.shape == (size[1], size[0], 2) and flow.dtype == np.float32 and np.isfinite(flow).all()
    if size[0] > 100:  # enough texture to see the vibration: the model changed the result
        assert not np.array_equal(out.image, correct_pair_flow(prev, cur, FlowMethodConfig(**cfg)).image)


@pytest.mark.parametrize("offset_px", [3.0, 3.5])
def test_refined_flow_keeps_a_small_row_pattern_that_dis_locks_to_whole_pixels(offset_px: float) -> None:
    # A shift growing by 1 px down the frame: a vibration's row pattern at the work resolution.
    # Plain DIS read it 0.89x as steep from 3 px and 1.20x from 3.5 px on these textures.
    # The estimators are jello's band flows' (what `video` fits a drone's vibration to).
    import cv2

    from rsfix.data.textures import sample_texture
    from rsfix.methods.flow.flows import make_dis, refined_dis_flow
    from rsfix.methods.flow.jello import DIS_PRESET, RESIDUAL_PRESET

    for seed in (1, 2):
        tex, _ = sample_texture(np.random.default_rng(seed), "train", 240, 320)
        a = cv2.cvtColor((tex * 255 + 0.5).astype(np.uint8), cv2.COLOR_RGB2GRAY)
        h, w = a.shape
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
        b = cv2.remap(a, xs - (offset_px + ys / h), ys, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
        f = refined_dis_flow(make_dis(DIS_PRESET), a, b, make_dis(RESIDUAL_PRESET))[16:-16, 16:-16]  # as jello's
        slope, at_top = np.polyfit(ys[16:-16, 0] / h, np.median(f[..., 0], axis=1), 1)
        assert abs(slope - 1.0) < 0.05 and abs(at_top - offset_px) < 0.05, (seed, slope, at_top)
        assert np.abs(np.median(f[..., 1])) < 0.02
