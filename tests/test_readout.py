"""``rsfix.methods.flow.readout``: estimating the readout from the footage (``--readout auto``)."""

from __future__ import annotations

from typing import Callable

import numpy as np
import pytest
from motions import turning_pan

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
    assert est.value is None and est.pick is None  # the correction takes the fallback
    assert est.reason.startswith("cannot tell")


def test_single_pair_cannot_tell() -> None:
    motion = Motion(omega=PAN, velocity=(0.0, 0.0, 0.0), jitter_amp=float(np.deg2rad(0.4)), jitter_freq=1.5)
    est = estimate_readout(_clip(1.0, motion, n_frames=2, width=160, height=120))
    assert est.value is None and "2 frames" in est.reason


def test_cannot_tell_corrects_a_video_with_the_fallback_nearest_what_the_footage_fits() -> None:
    """A video's "cannot tell" falls back to VIDEO_FALLBACK, clamped into the readouts the footage
    still fits (footage that fits readouts up to 0.65 only is corrected with 0.65), and the note
    says why; a two-frame input keeps 1.0, the datasets' convention; every other answer is kept."""
    from rsfix.methods.flow.readout import ReadoutEstimate
    from rsfix.methods.readout import FALLBACK, VIDEO_FALLBACK, ReadoutSpec, resolve_readout

    video, pair = [np.zeros((8, 8, 3), np.uint8)] * 3, [np.zeros((8, 8, 3), np.uint8)] * 2

    def resolved(est: ReadoutEstimate, frames: list = video):
        return resolve_readout(ReadoutSpec(auto=True), frames, 30.0, estimate=lambda: (est, "the whole clip"))

    low = resolved(ReadoutEstimate(None, (0.05, 0.65), "cannot tell: readouts from 0.05 to 0.65 ..."))
    assert (low.value, low.source, low.interval) == (0.65, "fallback", (0.05, 0.65))
    assert any(f"0.65 (21.7 ms), the readout nearest {VIDEO_FALLBACK:g} it fits" in n for n in low.notes), low.notes
    fast = resolved(ReadoutEstimate(None, (0.9, 1.0), "cannot tell: readouts from 0.90 to 1.00 ..."))
    assert (fast.value, fast.source) == (0.9, "fallback")
    flat_est = ReadoutEstimate(None, (0.0, 1.0), "cannot tell: the camera moves smoothly")
    flat = resolved(flat_est)
    assert (flat.value, flat.source) == (VIDEO_FALLBACK, "fallback") and VIDEO_FALLBACK < FALLBACK
    assert any(f"using {VIDEO_FALLBACK:.2f}" in n and "typical of measured cameras" in n for n in flat.notes)
    two = resolved(ReadoutEstimate(None, (0.0, 1.0), "cannot tell from 2 frames"), pair)
    assert (two.value, two.source) == (FALLBACK, "fallback")
    assert any(f"using {FALLBACK:g} of the frame period" in n for n in two.notes), two.notes
    # A long file whose look-ahead holds only two frames (very large frames) is still a video.
    big = resolve_readout(ReadoutSpec(auto=True), pair, 30.0, estimate=lambda: (flat_est, "the whole clip"), video=True)
    assert big.value == VIDEO_FALLBACK
    aliases = resolved(ReadoutEstimate(None, (0.3, 0.7), "cannot tell which", (0.31, 0.68)))
    assert (aliases.value, aliases.source) == (0.68, "estimate")
    value = resolved(ReadoutEstimate(0.55, (0.5, 0.6), "readout 0.55"))
    assert (value.value, value.source) == (0.55, "estimate")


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
    from rsfix.methods.readout import VIDEO_FALLBACK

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
    assert out["readout"] == VIDEO_FALLBACK and any(n.startswith("readout: cannot tell") for n in out["notes"])
    assert out["readout_source"] == "fallback"


def test_reads_the_readout_of_a_pan_that_slows_and_turns() -> None:
    est = estimate_readout(turning_pan(0.6, accelerating=True))
    assert est.value is not None, est.reason
    assert abs(est.value - 0.6) <= 0.05, est
    assert est.interval[0] <= 0.6 <= est.interval[1]
    assert est.approximate and "approximate" in est.reason


def test_the_same_pan_at_a_constant_rate_cannot_tell() -> None:
    est = estimate_readout(turning_pan(0.6, accelerating=False))
    assert est.value is None and est.reason.startswith("cannot tell"), est


def _exact_second_differences(
    xy: np.ndarray,
    theta: Callable[[np.ndarray], np.ndarray],
    extra: Callable[[np.ndarray, np.ndarray], np.ndarray],
    gamma: float,
    rng: np.random.Generator,
    h: int = 240,
    w: int = 320,
    focal: float = 320.0,
):
    """Second differences of cells at xy [n, 2] over frames 1..29: flows to both neighbours that
    obey the model's own timing (each match's row time, the Jacobian at the flow's midpoint),
    solved by fixed-point iteration, for the rotation ``theta(t) -> [n, 3]`` rad plus the image
    displacement ``extra(t, t2) -> [n, 2]`` px that no rotation makes (parallax, looming), plus
    0.05 px of flow noise (cell medians of DIS flow, the realistic clips' noise scale)."""
    from rsfix.methods.flow.smooth_readout import SecondDifferences, _jacobian

    n = len(xy)
    frames, fwds, backs = [], [], []
    for k in range(1, 30):
        t = k + gamma * (xy[:, 1] + 0.5) / h
        flows = []
        for step in (1, -1):
            d = np.zeros((n, 2))
            for _ in range(8):
                t2 = k + step + gamma * (xy[:, 1] + d[:, 1] + 0.5) / h
                rot = theta(t2) - theta(t)
                d = np.einsum("mci,mi->mc", _jacobian(xy + d / 2, h, w, focal), rot) + extra(t, t2)
            flows.append(d)
        frames.append(np.full(n, k))
        fwds.append(flows[0])
        backs.append(flows[1])
    fwd = np.concatenate(fwds) + rng.normal(0.0, 0.05, (29 * n, 2))
    back = np.concatenate(backs) + rng.normal(0.0, 0.05, (29 * n, 2))
    return SecondDifferences(
        np.concatenate(frames), np.zeros(len(fwd), int), np.tile(xy, (29, 1)), fwd, back, fwd + back,
        np.ones(len(fwd)), h, w, focal,
    )  # fmt: skip


def test_second_differences_cancel_parallax() -> None:
    """Second differences of a rotating and translating camera (exact, plus flow noise), whose
    parallax is larger than the rotation's own second difference everywhere: the readout comes
    out right, and a steady rotation says nothing."""
    from rsfix.methods.flow.smooth_readout import estimate_smooth

    h, w, focal, gamma = 240, 320, 320.0, 0.7
    rng = np.random.default_rng(0)
    ys, xs = np.meshgrid(np.arange(10.0, h, 20.0), np.arange(10.0, w, 20.0), indexing="ij")
    xy = np.stack([xs.ravel(), ys.ravel()], 1)
    rho = rng.uniform(0.0, 3.0, len(xy))  # inverse depth per cell: 0 (far) to 3 (near)

    def theta(t: np.ndarray, turning: bool) -> np.ndarray:  # [n, 3] rad
        if not turning:  # a steady pan, nothing else
            return np.stack([0 * t, 0.04 * t, 0 * t], 1)
        yaw = -0.04 * 5.0 * np.log(np.cosh((t - 15.0) / 5.0))  # slows, stops, turns back
        tremor = [0.0005 * np.sin(2 * np.pi * 0.3 * t), 0.0003 * np.sin(2 * np.pi * 0.23 * t + 1)]
        return np.stack([tremor[0], yaw, tremor[1]], 1)

    def observations(turning: bool):
        par = np.stack([2.0 * rho, 0.3 * rho], 1)  # px per frame: sideways drift over near planes
        return _exact_second_differences(
            xy, lambda t: theta(t, turning), lambda t, t2: par * (t2 - t)[:, None], gamma, rng, h, w, focal
        )

    est = estimate_smooth(observations(turning=True))
    assert est.value is not None and abs(est.value - gamma) <= 0.03, est
    assert estimate_smooth(observations(turning=False)).value is None


def _driving_second_differences(gamma: float, bumps: bool):
    """Second differences of a car-mounted camera (:func:`_exact_second_differences`): damped
    pitch bumps and a drive into a bend and out of it (or, without ``bumps``, a steady pitch and
    yaw rate), over a road whose looming does not cancel in the sum of the two flows. Each point
    below the horizon speeds up away from the image centre as the car nears it, by up to 0.6 px
    per frame squared (larger than the readout's own row pattern), and by more when a bump tilts
    the camera down."""
    h, w = 240, 320
    ys, xs = np.meshgrid(np.arange(10.0, h, 20.0), np.arange(10.0, w, 20.0), indexing="ij")
    xy = np.stack([xs.ravel(), ys.ravel()], 1)
    below = np.clip((xy[:, 1] - 100.0) / 140.0, 0.0, None)  # 0 at the horizon, 1 at the bottom row
    away = (xy - np.array([(w - 1) / 2.0, (h - 1) / 2.0])) / 160.0
    looming = 0.6 * below[:, None] ** 2 * away  # px per frame squared

    def theta(t: np.ndarray) -> np.ndarray:  # [n, 3] rad
        if not bumps:
            return np.stack([0.002 * t, 0.01 * t, 0 * t], 1)
        s = np.clip(t - 6.0, 0.0, None)
        pitch = 0.02 * np.exp(-s / 12.0) * np.sin(np.pi * s / 10.0) ** 2  # 1.1 deg bumps, no kink at the onset
        yaw = 0.03 * 5.0 * np.log(np.cosh((t - 15.0) / 5.0))  # into a bend and out of it
        return np.stack([pitch, yaw, 0 * t], 1)

    def loom(t: np.ndarray, t2: np.ndarray) -> np.ndarray:  # grows as the camera pitches down
        return looming * ((1.0 + 20.0 * theta(t)[:, 0]) * (t2 - t) ** 2 / 2.0)[:, None]

    return _exact_second_differences(xy, theta, loom, gamma, np.random.default_rng(2), h, w)


def test_a_forward_drives_looming_does_not_hide_the_readout() -> None:
    """A car's pitch bumps and turn over a looming road (which does not cancel in the second
    differences, and moves with the pitch): the readout comes out right; the same road at a
    steady pitch and yaw rate says nothing."""
    from rsfix.methods.flow.smooth_readout import estimate_smooth

    for gamma in (0.6, 0.65):
        # Without the looming terms (smooth_readout._looming) both say "cannot tell".
        est = estimate_smooth(_driving_second_differences(gamma, bumps=True))
        assert est.value is not None and abs(est.value - gamma) <= 0.06, est
        assert est.interval[0] <= gamma <= est.interval[1]
    assert estimate_smooth(_driving_second_differences(0.65, bumps=False)).value is None


def _exact_tracks(gamma: float, turning: bool, bob: bool):
    """Point tracks of a rotating and translating camera that obey the model's own timing (each
    step's row times, the Jacobian at its midpoint; fixed-point iteration), plus 0.05 px of flow
    noise: a new 32x24 grid every 8 frames, followed 16 steps. Parallax: a steady drift
    (per-point inverse depth 0-3, larger than the readout's row pattern) and, with ``bob``, a
    walking bob (vertical, 1 px per frame at the nearest points) whose parallax differs per point."""
    from rsfix.methods.flow.smooth_readout import _jacobian
    from rsfix.methods.flow.track_readout import Tracks

    h, w, focal = 240, 320, 320.0
    rng = np.random.default_rng(1)
    ys, xs = np.meshgrid(np.arange(5.0, h, 10.0), np.arange(5.0, w, 10.0), indexing="ij")
    seeds = np.stack([xs.ravel(), ys.ravel()], 1)

    def theta(t: np.ndarray) -> np.ndarray:  # [n, 3] rad
        if not turning:
            return np.stack([0 * t, 0.03 * t, 0 * t], 1)
        yaw = -0.04 * 6.0 * np.log(np.cosh((t - 16.0) / 6.0))  # slows, stops, turns back
        return np.stack([0.004 * np.sin(2 * np.pi * t / 13.0), yaw, 0.0005 * np.sin(2 * np.pi * 0.3 * t)], 1)

    def centre(t: np.ndarray) -> np.ndarray:  # [n, 2] camera path (sideways, vertical) in px at rho 1
        bobbing = 1.0 / (2 * np.pi / 15.0) * np.sin(2 * np.pi * t / 15.0) if bob else 0 * t
        return np.stack([0.6 * t, 0.1 * t + bobbing], 1)

    track, frame, pos, flow = [], [], [], []
    n_id = 0
    for s in range(0, 32, 8):
        p, rho = seeds.copy(), rng.uniform(0.0, 3.0, len(seeds))
        ids = n_id + np.arange(len(p))
        n_id += len(p)
        for k in range(s, min(s + 16, 32)):
            t = k + gamma * (p[:, 1] + 0.5) / h
            d = np.zeros_like(p)
            for _ in range(8):
                t2 = k + 1 + gamma * (p[:, 1] + d[:, 1] + 0.5) / h
                rot = np.einsum("mci,mi->mc", _jacobian(p + d / 2, h, w, focal), theta(t2) - theta(t))
                d = rot + rho[:, None] * (centre(t2) - centre(t))
            ok = (
                (p[:, 0] + d[:, 0] > 0)
                & (p[:, 0] + d[:, 0] < w - 1)
                & (p[:, 1] + d[:, 1] > 0)
                & (p[:, 1] + d[:, 1] < h - 1)
            )
            track.append(ids[ok])
            frame.append(np.full(int(ok.sum()), k))
            pos.append(p[ok])
            flow.append(d[ok] + rng.normal(0.0, 0.05, d[ok].shape))
            p, rho, ids = (p + d)[ok], rho[ok], ids[ok]
    return Tracks(np.concatenate(track), np.concatenate(frame), np.concatenate(pos), np.concatenate(flow), h, w, focal)


def test_point_tracks_read_a_turning_pan_through_parallax() -> None:
    """The track model reads the readout through a parallax larger than its row pattern, and a
    steady rotation over the same scene says nothing."""
    from rsfix.methods.flow.track_readout import estimate_tracks

    est = estimate_tracks(_exact_tracks(0.7, turning=True, bob=False))
    assert est.value is not None and abs(est.value - 0.7) <= 0.05, est
    assert est.interval[0] <= 0.7 <= est.interval[1]
    assert estimate_tracks(_exact_tracks(0.7, turning=False, bob=False)).value is None


def test_point_tracks_are_not_misled_by_a_walking_bob() -> None:
    """A bob whose parallax differs per point misleads the model without a translation path (its
    best fit is far off); with the path beside it, the answer's interval still holds the truth."""
    from rsfix.methods.flow.smooth_readout import profile_interval
    from rsfix.methods.flow.track_readout import _windows, estimate_tracks

    tracks = _exact_tracks(0.7, turning=True, bob=True)
    (window,) = _windows(tracks, 1.0)
    window.reweight(0.6)
    grid = np.round(np.arange(0.0, 1.0 + 1e-9, 0.1), 4)
    best, lo, hi, _ = profile_interval(window.costs(grid))
    assert abs(grid[best] - 0.7) > 0.1  # the model without the path alone
    est = estimate_tracks(tracks)
    assert est.interval[0] <= 0.7 <= est.interval[1], est
    assert est.value is None or abs(est.value - 0.7) <= 0.1, est


def test_point_tracks_follow_the_flows_of_a_turning_pan() -> None:
    """Tracks built from the DIS flows of a rendered pan that slows and turns (planes at several
    depths, readout 0.6) give its readout on their own."""
    from rsfix.methods.flow.readout import band_observations
    from rsfix.methods.flow.track_readout import estimate_tracks

    obs = band_observations(turning_pan(0.6, accelerating=True))
    assert obs.tracks is not None and len(np.unique(obs.tracks.track)) > 500
    est = estimate_tracks(obs.tracks)
    assert est.value is not None and abs(est.value - 0.6) <= 0.05, est
    assert estimate_tracks(band_observations(turning_pan(0.6, accelerating=False)).tracks).value is None


def _exact_bands(
    gamma: float, freqs: tuple[float, float, float], noise: float = 0.01, pairs: int = 30, bands: int = 20
):
    """Band observations of a camera shaking at one sinusoid per axis (``freqs`` cycles per frame,
    1 mrad: 0.3 px at a focal length of 320 px), read out in ``gamma`` of the frame period:
    exact increments plus Gaussian noise of ``noise`` times the amplitude."""
    from rsfix.methods.flow.readout import BandObservations

    rng = np.random.default_rng(0)
    y = np.tile((np.arange(bands) + 0.5) / bands, (pairs, 1))
    k = np.arange(pairs, dtype=np.float64)[:, None]
    phase = np.array([0.3, 1.9, 4.2])
    f = np.asarray(freqs)
    s = lambda t: 1e-3 * np.sin(2 * np.pi * f * t[..., None] + phase)  # noqa: E731
    delta = s(k + 1 + gamma * y) - s(k + gamma * y)
    delta += noise * 1e-3 * rng.standard_normal(delta.shape)
    return BandObservations(delta, y, y.copy(), np.ones((pairs, bands)), 240, 320.0)


def test_aliases_are_exact_only_where_the_axes_share_one_frequency() -> None:
    """A one-frequency shake at f cycles and readout g is f + 1 cycles at g f / (f + 1): the leading
    frequency of every axis moves by one cycle at the alias, and the shake counts as one frequency
    (its aliases exact, the slowest taken). Different frequencies per axis are not one shake's aliases."""
    from rsfix.methods.flow.readout import _noise_scale, leading_frequencies, one_frequency

    one = _exact_bands(0.8, (1.3, 1.3, 1.3))
    scale = _noise_scale(one)
    whole = [slice(0, 30)]
    lead = leading_frequencies(one, whole[0], 0.8, 1.0, scale)
    assert np.allclose(lead[:, 0], 1.3, atol=0.021) and (lead[:, 1] > 0.9).all(), lead
    alias = 0.8 * 1.3 / 2.3
    assert np.allclose(leading_frequencies(one, whole[0], alias, 1.0, scale)[:, 0], 2.3, atol=0.041)
    assert one_frequency(one, whole, 0.8, 1.0, scale)
    several = _exact_bands(0.8, (1.3, 2.1, 0.7))
    assert not one_frequency(several, whole, 0.8, 1.0, _noise_scale(several))


def test_a_faint_shake_at_several_frequencies_is_read_from_its_best_fit() -> None:
    """Vibration at a different frequency per axis, as drones shake, read out in 0.7 of the frame
    period. Faint against the noise, the readouts it does not rule out span more than MAX_WIDTH,
    but it rules others out firmly: its best fit is the value, approximate, with the wide interval
    (a drone's, where "cannot tell" took the fallback before). Less faint, a second readout fits
    it with every frequency one cycle higher, but worse: not an exact alias, so the best is the
    value. The same shake at one frequency on every axis keeps its exact aliases: no value, and a
    correction takes the slowest shake."""
    from rsfix.methods.flow.readout import MAX_WIDTH, estimate_from_observations
    from rsfix.methods.readout import correction_readout

    faint = estimate_from_observations(_exact_bands(0.7, (1.4, 1.9, 2.7), noise=2.0))
    assert faint.value is not None and abs(faint.value - 0.7) <= 0.05 and faint.approximate, faint
    lo, hi = faint.interval
    assert hi - lo > MAX_WIDTH and lo <= 0.7 <= hi and not faint.alternatives, faint

    several = estimate_from_observations(_exact_bands(0.7, (1.4, 1.9, 2.7), noise=0.6))
    assert len(several.alternatives) >= 2 and several.approximate, several
    assert several.value is not None and abs(several.value - 0.7) <= 0.05, several

    one = estimate_from_observations(_exact_bands(0.7, (1.9, 1.9, 1.9), noise=0.1))
    assert one.value is None and len(one.alternatives) >= 2, one
    assert abs(correction_readout(one, video=True)[0] - 0.7) <= 0.05, one


def test_a_walk_whose_yaw_the_shake_model_misfits_is_not_read_as_global_shutter() -> None:
    """At readout exactly 0 all rows of a frame share one time and the shake model makes no row
    pattern: on this realistic walk (truth 0.705) its robust cost there was far below every other
    readout's, and the estimate was a confident 0.00 (no correction at all). The grid starts at
    0.01: whatever is answered keeps the truth in its interval."""
    from rsfix.data.trajectories import render_clip

    frames = list(render_clip(9410, "walk", 32, width=640, height=480, gamma=0.705, textures="val", truth=False)["rs"])
    est = estimate_readout(frames)
    assert est.value is None or est.value >= 0.3, est
    assert est.interval[0] <= 0.705 <= est.interval[1], est


def test_an_interval_holds_every_readout_the_test_does_not_exclude() -> None:
    """A profile with two basins (the best at 0.9, another at 0.0 that fits about as well, a
    ridge between that is excluded): the interval spans both, so it cannot claim 0.75-1.00 when
    0.0 fits as well (a pan at 0.625 read "0.95 (0.75-1.00)" that way, from a file)."""
    from rsfix.methods.flow.smooth_readout import profile_interval

    rng = np.random.default_rng(0)
    grid = np.round(np.arange(0.0, 1.0001, 0.1), 2)
    level = np.array([0.02, 0.2, 0.5, 1.0, 1.5, 1.5, 1.5, 1.0, 0.3, 0.0, 0.1])  # mean cost per frame
    costs = level[:, None] + 0.5 * rng.standard_normal((len(grid), 30))
    best, lo, hi, t = profile_interval(costs)
    assert grid[best] == 0.9 and t[5] > 3.0, t
    assert (grid[lo], grid[hi]) == (0.0, 1.0), (lo, hi, t)


def test_a_shake_fit_that_only_fits_readouts_near_0_does_not_bound_smooth_motion() -> None:
    """A realistic turning pan at 0.453 whose tremor the shake fit could only fit at readouts
    0.01-0.14: too wide a run for a value, and near 0, where a frequency and the next whole one
    look alike (as runs of aliases bunched there). It used to bound what smooth motion may say
    and pull the correction to its end, 0.14; its second differences read about 0.50."""
    from rsfix.data.trajectories import render_clip
    from rsfix.methods.readout import correction_readout

    frames = list(
        render_clip(7011, "pan_turn", 32, width=640, height=480, gamma=0.453, textures="val", truth=False)["rs"]
    )
    est = estimate_readout(frames)
    assert est.interval[0] <= 0.453 <= est.interval[1], est
    assert abs(correction_readout(est, video=True)[0] - 0.453) <= 0.1, est


def test_a_forward_drive_expands_the_view_and_a_turning_pan_does_not() -> None:
    """The forward-drive test of the smooth-motion step: exact second differences of a camera
    driving forward over points at random depths (they move away from the image centre) and of
    a pan that slows and turns back over the same points (a rotation moves them alike)."""
    from rsfix.methods.flow.smooth_readout import DRIVE_EXPANSION_PX, expansion_px

    h, w = 240, 320
    ys, xs = np.meshgrid(np.arange(10.0, h, 20.0), np.arange(10.0, w, 20.0), indexing="ij")
    xy = np.stack([xs.ravel(), ys.ravel()], 1)
    rho = np.random.default_rng(1).uniform(0.5, 1.5, len(xy))  # inverse depth per point
    away = (xy - np.array([(w - 1) / 2.0, (h - 1) / 2.0])) / 160.0

    def yaw(t: np.ndarray) -> np.ndarray:  # [n, 3] rad: slows, stops, turns back
        return np.stack([0 * t, -0.04 * 5.0 * np.log(np.cosh((t - 15.0) / 5.0)), 0 * t], 1)

    def driving(t: np.ndarray, t2: np.ndarray) -> np.ndarray:  # 6 px per frame at the edges, for rho 1
        return (6.0 * rho)[:, None] * away * (t2 - t)[:, None]

    drive = _exact_second_differences(xy, lambda t: np.zeros((len(t), 3)), driving, 0.6, np.random.default_rng(2))
    pan = _exact_second_differences(xy, yaw, lambda t, t2: np.zeros((len(t), 2)), 0.6, np.random.default_rng(3))
    assert expansion_px(drive) >= DRIVE_EXPANSION_PX
    assert abs(expansion_px(pan)) < 1.0


def test_a_forward_drive_that_cannot_tell_is_corrected_with_its_best_fit() -> None:
    """A realistic car clip at 0.498 whose looming leaves every readout fitting: "cannot tell"
    (so ``rsfix readout --save`` stores nothing), but the correction takes the smooth-motion
    fit's best readout, 0.525, where the video fallback 0.8 would be 0.3 off."""
    from rsfix.data.trajectories import render_clip
    from rsfix.methods.readout import correction_readout

    frames = list(render_clip(22232, "car", 32, width=640, height=480, gamma=0.498, textures="val", truth=False)["rs"])
    est = estimate_readout(frames)
    assert est.value is None and est.reason.startswith("cannot tell: driving forward"), est
    used, source = correction_readout(est, video=True)
    assert source == "estimate" and used == est.pick and abs(used - 0.498) <= 0.05, est
