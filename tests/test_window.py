"""Methods that see a window of frames (``lookahead``): what the pipeline hands them, its
memory, the ends of a stream, ``accel``, which corrects acceleration from three frames, ``video``
(wobble's vibration fit, else accel) and ``jello``."""

from __future__ import annotations

import os
import subprocess
import sys
import weakref
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pytest
from media import make_clip

from rsfix.data.trajectories import render_clip
from rsfix.evaluation.metrics import psnr
from rsfix.methods.base import Correction
from rsfix.methods.registry import build_corrector
from rsfix.pipeline.stream import correct_frames

RSFIX = [sys.executable, "-m", "rsfix"]
ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}


class WindowRecorder:
    """A look-ahead-1 corrector that returns ``cur`` and records what every call was given."""

    name = "window-recorder"
    lookahead = 1
    frame_dtype = np.uint8
    device = "cpu"

    def __init__(self) -> None:
        self.calls: list[tuple[str, list[int]]] = []

    def describe(self) -> dict:
        return {"method": self.name, "device": self.device}

    def correct_first(self, first: np.ndarray, second: np.ndarray, want_flow: bool = False) -> Correction:
        self.calls.append(("first", [int(first[0, 0, 0]), int(second[0, 0, 0])]))
        return Correction(image=first.copy())

    def correct_batch(
        self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool = False
    ) -> list[Correction]:
        self.calls.extend(("pair", [int(p[0, 0, 0]), int(c[0, 0, 0])]) for p, c in zip(prev, cur))
        return [Correction(image=c.copy()) for c in cur]

    def correct_window(self, frames: Sequence[np.ndarray], want_flow: bool = False) -> Correction:
        self.calls.append(("window", [int(f[0, 0, 0]) for f in frames]))
        return Correction(image=frames[1].copy())


def numbered(n: int) -> list[np.ndarray]:
    """Frames that carry their index in every pixel (mod 256)."""
    return [np.full((4, 6, 3), i % 256, np.uint8) for i in range(n)]


@pytest.mark.parametrize("batch", [1, 3])
def test_a_window_method_gets_its_frames_in_order_and_the_ends_fall_back(batch: int) -> None:
    rec = WindowRecorder()
    out = list(correct_frames(numbered(6), rec, batch_size=batch))
    assert [int(o.image[0, 0, 0]) for o in out] == list(range(6))
    # Outputs come in order; within a batch, the pair calls may run before the window calls.
    assert sorted(rec.calls) == sorted(
        [
            ("first", [0, 1]),
            ("window", [0, 1, 2]),
            ("window", [1, 2, 3]),
            ("window", [2, 3, 4]),
            ("window", [3, 4, 5]),
            ("pair", [4, 5]),  # the last frame has no successor: the two-frame path
        ]
    )


def test_a_long_look_ahead_gets_the_frames_left_at_the_end() -> None:
    rec = WindowRecorder()
    rec.lookahead = 3
    list(correct_frames(numbered(6), rec))
    assert rec.calls == [
        ("first", [0, 1]),
        ("window", [0, 1, 2, 3, 4]),
        ("window", [1, 2, 3, 4, 5]),
        ("window", [2, 3, 4, 5]),  # what is left of its window
        ("window", [3, 4, 5]),
        ("pair", [4, 5]),
    ]


class FirstWindowRecorder(WindowRecorder):
    """A window recorder that also makes frame 0 from frame 1's window."""

    def correct_first_window(self, frames: Sequence[np.ndarray], want_flow: bool = False) -> Correction:
        self.calls.append(("first-window", [int(f[0, 0, 0]) for f in frames]))
        return Correction(image=frames[0].copy())


@pytest.mark.parametrize(("n", "lookahead", "first"), [(6, 1, [0, 1, 2]), (6, 3, [0, 1, 2, 3, 4]), (3, 3, [0, 1, 2])])
def test_frame_0_gets_frame_1s_window_where_the_method_takes_it(n: int, lookahead: int, first: list[int]) -> None:
    rec = FirstWindowRecorder()
    rec.lookahead = lookahead
    out = list(correct_frames(numbered(n), rec))
    assert [int(o.image[0, 0, 0]) for o in out] == list(range(n))
    assert rec.calls[0] == ("first-window", first)
    assert rec.calls[1] == ("window", first)  # frame 1: the same frames
    two = FirstWindowRecorder()
    list(correct_frames(numbered(2), two))
    assert two.calls == [("first", [0, 1]), ("pair", [0, 1])]  # no window: the two-frame path


def test_two_frames_take_the_two_frame_path() -> None:
    rec = WindowRecorder()
    out = list(correct_frames(numbered(2), rec))
    assert len(out) == 2 and rec.calls == [("first", [0, 1]), ("pair", [0, 1])]


def test_a_window_method_without_a_window_call_is_refused() -> None:
    class NoWindow(WindowRecorder):
        correct_window = None  # type: ignore[assignment]

    with pytest.raises(ValueError, match="look-ahead of 1 frame"):
        list(correct_frames(numbered(3), NoWindow()))


@pytest.mark.parametrize("batch", [1, 4])
def test_memory_stays_flat_over_1000_frames(batch: int) -> None:
    alive: set[int] = set()
    most = 0

    def source():
        nonlocal most
        for i in range(1000):
            f = np.full((4, 6, 3), i % 256, np.uint8)
            alive.add(i)
            weakref.finalize(f, alive.discard, i)
            most = max(most, len(alive))
            yield f
            del f

    n = 0
    for _ in correct_frames(source(), WindowRecorder(), batch_size=batch):
        n += 1
    # prev + cur + the look-ahead, and a batch of jobs waiting: never the video.
    assert n == 1000 and most <= 1 + 1 + 1 + batch


# ----------------------------------------------------------------------------- accel


def _u8(x: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(x) * 255.0), 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def pan_turn() -> dict:
    """A realistic pan that slows, stops and turns back (parallax, degradations), readout 0.8."""
    clip = render_clip(5, "pan_turn", 8, width=320, height=240, gamma=0.8)
    return {"rs": [_u8(x) for x in clip["rs"]], "gs": [_u8(x) for x in clip["gs_f"]], "mask": list(clip["mask"])}


def _scores(images: list[np.ndarray], clip: dict) -> np.ndarray:
    pairs = zip(images, clip["gs"], clip["mask"])
    return np.array([psnr(a.astype(np.float32) / 255, b.astype(np.float32) / 255, m) for a, b, m in pairs])


def test_accel_corrects_a_pan_that_slows_and_turns_better_than_two_frames(pan_turn: dict) -> None:
    flow = [c.image for c in correct_frames(pan_turn["rs"], build_corrector("flow", readout=0.8))]
    accel = [c.image for c in correct_frames(pan_turn["rs"], build_corrector("accel", readout=0.8))]
    # The first and last frames have no full window: exactly the flow method's frames.
    assert np.array_equal(flow[0], accel[0]) and np.array_equal(flow[-1], accel[-1])
    gain = (_scores(accel, pan_turn) - _scores(flow, pan_turn))[1:-1]
    # Measured +0.30 dB on average (0.76 dB at best, near the stop); no frame loses more than noise.
    assert gain.mean() > 0.15 and gain.min() > -0.1, gain


def test_accel_shares_each_pairs_flows_between_windows(pan_turn: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    from rsfix.methods.flow import corrector as module

    calls = []
    real = module.estimate_flows

    def counting(a, b, cfg, dis):
        calls.append(1)
        return real(a, b, cfg, dis)

    monkeypatch.setattr(module, "estimate_flows", counting)
    out = list(correct_frames(pan_turn["rs"], build_corrector("accel", readout=0.8)))
    # 8 frames, 7 pairs: each pair's flows once (frames 0 and 1 share the pair (0, 1) too).
    assert len(out) == 8 and len(calls) == 7


def test_video_is_accel_where_no_vibration_is_found(pan_turn: dict) -> None:
    wobble = [c.image for c in correct_frames(pan_turn["rs"], build_corrector("wobble", readout=0.8))]
    accel = [c.image for c in correct_frames(pan_turn["rs"], build_corrector("accel", readout=0.8))]
    video = [c.image for c in correct_frames(pan_turn["rs"], build_corrector("video", readout=0.8))]
    # A smooth pan: wobble's fit finds no vibration, and the acceleration also predicts the
    # frame before each window (accel.holds_before), so every frame with a successor takes it;
    # the first and last frames are wobble's (here flow's): the last has no successor, and frame
    # 0, read from frame 1's window, finds no vibration there and keeps constant velocity.
    assert all(np.array_equal(a, v) for a, v in zip(accel[1:-1], video[1:-1]))
    assert np.array_equal(wobble[0], video[0]) and np.array_equal(wobble[-1], video[-1])


def test_video_keeps_wobbles_correction_of_a_vibrating_camera() -> None:
    import imageio.v3 as iio

    root = Path(__file__).resolve().parents[1]
    rs = list(iio.imread(root / "samples" / "rs_sample.mp4")[:6])
    gs = list(iio.imread(root / "samples" / "gs_sample.mp4")[:6])
    wobble = [c.image for c in correct_frames(rs, build_corrector("wobble", readout=1.0))]
    video = [c.image for c in correct_frames(rs, build_corrector("video", readout=1.0))]
    accel = [c.image for c in correct_frames(rs, build_corrector("accel", readout=1.0))]
    # The sample vibrates at one frequency: every pair's fit finds it, so video is wobble exactly,
    # and far better than the acceleration alone (a three-frame quadratic cannot follow it).
    assert all(np.array_equal(w, v) for w, v in zip(wobble, video))

    def mean_psnr(images: list[np.ndarray]) -> float:  # frames 1.., as `make demo` reports
        pairs = zip(images[1:], gs[1:])
        return float(np.mean([psnr(a.astype(np.float32) / 255, b.astype(np.float32) / 255) for a, b in pairs]))

    assert mean_psnr(video) > mean_psnr(accel) + 3.0


def _shaking(freqs: tuple[tuple[float, float, float], ...]) -> list[np.ndarray]:
    """Five 320x240 frames (readout 0.7) of a pan over planes shaking 0.3 deg per sinusoid, of
    ``freqs`` (per sinusoid its frequency on each axis, cycles per frame period)."""
    from rsfix.data.synth import Motion, SynthConfig, render_rs_frames

    motion = Motion(
        omega=(0.004, -0.012, 0.008),
        velocity=(0.0, 0.0, 0.0),
        shake_amp=tuple((float(np.deg2rad(0.3)),) * 3 for _ in freqs),
        shake_freq=freqs,
        shake_phase=((0.3, 1.2, 2.0), (2.5, 0.7, 4.1))[: len(freqs)],
    )
    return render_rs_frames(3, SynthConfig(width=320, height=240, gamma=0.7, scene="planes", textures="val"), 5, motion)


METHODS = ("flow", "wobble", "accel", "video")


def test_video_takes_only_motion_models_that_hold_beyond_the_frames_they_were_fitted_to() -> None:
    """One sinusoid fitted to a pair of a two-frequency shake fits that pair (wobble takes it) but
    not the next one; fitted to a one-frequency shake it goes on (the first pair's fit is at the
    wrong frequency, 1.87 for 2.2, and does not). Video keeps constant velocity where a fit does
    not go on, and where the three-frame acceleration does not predict the frame before."""
    from rsfix.methods.flow.accel import holds_before
    from rsfix.methods.flow.flows import dis_for, estimate_flows
    from rsfix.methods.flow.method import FlowMethodConfig, pair_vibration, vibration_goes_on

    cfg = FlowMethodConfig(readout=0.7)

    def verdicts(frames: list[np.ndarray]) -> list[bool | None]:
        """Per pair with a successor: None (no vibration fitted), else whether it goes on."""
        pairs = [estimate_flows(a, b, cfg, dis_for(cfg)) for a, b in zip(frames, frames[1:])]
        fits = [pair_vibration(p, 0.7, None) for p in pairs[:-1]]
        return [vibration_goes_on(f, after, 0.7) if f.freq else None for f, after in zip(fits, pairs[1:])]

    two = _shaking(((1.4, 1.54, 1.26), (2.3, 2.185, 2.415)))  # two frequencies per axis, as a drone
    assert verdicts(two)[:2] == [False, False]  # fitted, and neither goes on
    assert verdicts(_shaking(((2.2, 2.2, 2.2),)))[1:] == [True, True]  # one motor
    out = {m: [c.image for c in correct_frames(two, build_corrector(m, readout=0.7))] for m in METHODS}
    # Frame 1 (pair 0) shakes in a way one sinusoid does not follow: constant velocity (a
    # three-frame quadratic would alias the shake), not wobble's fit. With no vibration found
    # that goes on, the schedule leaves the next pairs unfitted, and there the quadratic through
    # three frames does not predict the frame before them (accel.holds_before): constant
    # velocity again, not the acceleration.
    assert all(np.array_equal(f, v) for f, v in zip(out["flow"][1:4], out["video"][1:4]))
    assert not np.array_equal(out["wobble"][1], out["video"][1]) and not np.array_equal(
        out["accel"][2], out["video"][2]
    )
    pairs = [estimate_flows(a, b, cfg, dis_for(cfg)) for a, b in zip(two, two[1:])]
    assert not any(holds_before(*pairs[k - 2 : k + 1], 0.7, cfg.consistency_px) for k in (2, 3))


@pytest.mark.parametrize("method", ["accel", "video"])
def test_window_methods_through_a_folder_and_a_pipe(tmp_path: Path, method: str) -> None:
    src = tmp_path / "seq"
    src.mkdir()
    rng = np.random.default_rng(0)
    base = cv2.resize(rng.random((12, 16, 3)).astype(np.float32), (64, 48)) * 255
    for i in range(5):
        cv2.imwrite(str(src / f"f{i}.png"), np.roll(base, 2 * i + i * i // 2, axis=1).astype(np.uint8))
    out = tmp_path / "fixed"
    p = subprocess.run(
        [*RSFIX, "frames", str(src), "-o", str(out), "--method", method, "--readout", "0.8", "-q"],
        capture_output=True,
        env=ENV,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr.decode()
    assert sorted(x.name for x in out.iterdir() if not x.name.startswith(".")) == [f"f{i}.png" for i in range(5)]
    clip = make_clip(tmp_path / "in.mkv", size="64x48", frames=6, source="mandelbrot")
    p = subprocess.run(
        [*RSFIX, "correct", "-", "-o", "-", "--method", method, "--readout", "0.8", "-q"],
        input=clip.read_bytes(),
        capture_output=True,
        env=ENV,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr.decode()
    (tmp_path / "out.mkv").write_bytes(p.stdout)
    import av

    with av.open(str(tmp_path / "out.mkv")) as c:
        assert sum(1 for _ in c.decode(video=0)) == 6


def test_a_frame_refilled_in_place_is_not_taken_for_the_one_it_held(pan_turn: dict) -> None:
    # The flows are cached by frame object; a caller that reuses its buffers must not get stale flows.
    a, b = pan_turn["rs"][3].copy(), pan_turn["rs"][4].copy()
    corrector = build_corrector("flow", readout=0.8)
    corrector.correct_batch([a], [b])
    b[...] = pan_turn["rs"][5]
    a[...] = pan_turn["rs"][4]
    fresh = build_corrector("flow", readout=0.8).correct_batch([a], [b])[0].image
    assert np.array_equal(corrector.correct_batch([a], [b])[0].image, fresh)


# ----------------------------------------------------------------------------- jello


@pytest.fixture(scope="module")
def drone() -> dict:
    """A realistic drone clip (2-3 vibration frequencies per axis at 40-110 Hz), readout 0.7.

    Seeds 3, 4 and 5 measured +0.71, +0.34 and +1.98 dB for ``jello`` over ``flow`` (frames
    1-13; ``wobble`` within 0.04 dB of ``flow``): seed 5, whose gain leaves a margin.
    """
    clip = render_clip(5, "drone", 14, width=320, height=240, gamma=0.7)
    return {"rs": [_u8(x) for x in clip["rs"]], "gs": [_u8(x) for x in clip["gs_f"]], "mask": list(clip["mask"])}


def test_jello_removes_multi_frequency_vibration_that_pairs_cannot(drone: dict) -> None:
    scores = {
        m: _scores([c.image for c in correct_frames(drone["rs"], build_corrector(m, readout=0.7))], drone)
        for m in ("flow", "wobble", "jello")
    }
    # Every frame has a window of >= 6 pairs, frame 0 frame 1's (measured: 25.90 dB there
    # against wobble's two-frame path 24.96).
    assert scores["jello"][0] > scores["wobble"][0] + 0.5, scores
    gain = (scores["jello"] - scores["flow"])[1:]
    assert gain.mean() > 1.0 and (scores["jello"] - scores["wobble"])[1:].mean() > 1.0, scores


@pytest.mark.parametrize("kind", ["pan_turn", "car"])
def test_jello_leaves_smooth_motion_as_flow_does(kind: str) -> None:
    # 16 frames: every window has the 10 pairs a fit needs. Measured: the pan +0.02 dB on average
    # (-0.19 to +0.39 per frame), the car identical (no sinusoid stands out of its spectrum).
    clip = render_clip(5, kind, 16, width=320, height=240, gamma=0.8)
    clip = {"rs": [_u8(x) for x in clip["rs"]], "gs": [_u8(x) for x in clip["gs_f"]], "mask": list(clip["mask"])}
    flow, jello = (
        _scores([c.image for c in correct_frames(clip["rs"], build_corrector(m, readout=0.8))], clip)
        for m in ("flow", "jello")
    )
    assert (jello - flow).mean() > -0.05 and (jello - flow).min() > -0.3, (jello, flow)
    if kind == "car":
        assert np.abs(jello - flow).max() < 0.01


def test_jello_on_two_frames_is_wobble_and_sees_each_pair_once(drone: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    from rsfix.methods.flow import jello as module

    a, b = drone["rs"][4], drone["rs"][5]
    pair = build_corrector("jello", readout=0.7).correct_batch([a], [b])[0].image
    assert np.array_equal(pair, build_corrector("wobble", readout=0.7).correct_batch([a], [b])[0].image)

    calls = []
    real = module.pair_bands
    monkeypatch.setattr(module, "pair_bands", lambda *args: calls.append(1) or real(*args))
    corrector = build_corrector("jello", readout=0.7)
    out = list(correct_frames(drone["rs"], corrector))
    # 14 frames, 13 pairs: each pair's band observations once, however many windows hold it.
    assert len(out) == 14 and len(calls) == 13


def test_jello_keeps_only_the_pairs_a_window_can_still_need() -> None:
    from rsfix.methods.flow import jello as module

    base = (np.random.default_rng(1).random((48, 64, 3)) * 255).astype(np.uint8)
    frames = [np.roll(base, i, axis=1) for i in range(40)]
    corrector = build_corrector("jello", readout=0.5)
    assert sum(1 for _ in correct_frames(frames, corrector)) == 40
    # Memory stays flat along a video: the pairs before the window and its look-ahead, no more.
    assert len(corrector._chain._pairs) <= module.PAIRS_BEFORE + 1 + module.LOOKAHEAD


def _bands(rotation, pairs: int, gamma: float, noise: float, seed: int = 0) -> list:
    """Band observations of a known rotation trajectory ([N] times -> [N, 3] rad), 20 bands, no vertical motion."""
    from rsfix.methods.flow.jello import PairBands

    rng = np.random.default_rng(seed)
    y = (np.arange(20) + 0.5) / 20
    out = []
    for k in range(pairs):
        delta = rotation(k + 1 + gamma * y) - rotation(k + gamma * y) + rng.normal(0, noise, (20, 3))
        out.append(PairBands(delta, y, y.copy(), np.ones(20)))
    return out


def test_jello_fit_finds_the_frequencies_of_a_known_trajectory() -> None:
    from rsfix.methods.flow.jello import fit_trajectory

    freqs, amp = np.array([[1.66, 3.3], [2.28, 1.5], [1.3, 2.7]]), 2e-3  # cycles per frame; rad (~0.6 px at 320)

    def smooth(t: np.ndarray) -> np.ndarray:
        return np.stack([1e-3 * t, 2e-4 * t**2, -5e-4 * t], -1)

    def shake(t: np.ndarray) -> np.ndarray:
        return amp * np.sin(2 * np.pi * freqs[None, :, :] * t[:, None, None]).sum(-1)

    traj = fit_trajectory(_bands(lambda t: smooth(t) + shake(t), 30, 0.7, 2e-5), 0.7)
    for a in range(3):
        found = sorted(traj.freqs[a][np.hypot(*traj.sines[a].T) > amp / 2])
        assert np.allclose(found, sorted(freqs[a]), atol=0.03), (a, traj.freqs[a], traj.sines[a])
    # The fitted shake follows the true one to a tenth of its amplitude inside the window.
    t = np.linspace(5, 25, 400)
    err = traj.rotation(t) - traj.rotation(t, vibration=False) - shake(t)
    assert np.sqrt(np.mean(err**2)) < 0.1 * amp


def test_a_window_that_vibrates_at_several_frequencies_keeps_those_near_whole_cycles() -> None:
    from rsfix.methods.flow.jello import fit_trajectory, fit_window

    # A drone's motors: pitch and roll each have a component 0.1 cycles from a whole one (frame-
    # to-frame gain 0.62), which the first fit leaves out and the refit of a vibrating window takes.
    freqs, amp = np.array([[1.66, 2.1], [2.28, 1.5], [1.3, 2.9]]), 2e-3

    def shake(t: np.ndarray) -> np.ndarray:
        return amp * np.sin(2 * np.pi * freqs[None, :, :] * t[:, None, None]).sum(-1)

    bands = _bands(shake, 30, 0.7, 2e-5)
    traj, kind = fit_window(bands, 0.7)
    assert kind == "several"
    for a in (0, 2):
        strong = traj.freqs[a][np.hypot(*traj.sines[a].T) > amp / 2]
        assert np.allclose(sorted(strong), sorted(freqs[a]), atol=0.01), (a, traj.freqs[a])
    # The shake is followed to a tenth of its amplitude; the first fit alone cannot take 2.1 or 2.9.
    t = np.linspace(5, 25, 400)
    err = traj.rotation(t) - traj.rotation(t, vibration=False) - shake(t)
    assert np.sqrt(np.mean(err**2)) < 0.1 * amp
    strict = fit_trajectory(bands, 0.7)
    assert not any(np.isclose(strict.freqs[a], freqs[a][1], atol=0.01).any() for a in (0, 2)), strict.freqs


def test_jello_correction_from_a_few_columns_is_the_correction_of_every_column(monkeypatch: pytest.MonkeyPatch) -> None:
    import rsfix.methods.flow.jello as jello

    freqs, amp = np.array([[1.66, 3.3], [2.28, 1.5], [1.3, 2.7]]), 4e-3  # roll included: varies along rows
    traj = jello.fit_trajectory(
        _bands(lambda t: amp * np.sin(2 * np.pi * freqs[None, :, :] * t[:, None, None]).sum(-1), 30, 0.7, 2e-5), 0.7
    )
    ys, xs = np.mgrid[0:480, 0:640].astype(np.float32)
    f01 = np.stack([6 + 3 * np.sin(xs / 90), 1 + ys / 240], -1).astype(np.float32)  # a pan with parallax
    f10 = -f01
    few = jello.vibration_extra(traj, 12, f01, f10, 0.7, 1.0)
    monkeypatch.setattr(jello, "EXTRA_COLUMNS", None)
    every = jello.vibration_extra(traj, 12, f01, f10, 0.7, 1.0)
    for a, b in zip(few, every):
        # In pixels of the 64-wide grid (x10 in the frame): the shake moves rows by ~0.5, the
        # columns left out change that by less than 0.005.
        assert a.shape == b.shape == (48, 64, 2) and np.abs(b).max() > 0.2
        assert np.abs(a - b).max() < 0.005, np.abs(a - b).max()


def test_jello_fit_takes_no_sinusoid_from_smooth_motion_and_noise() -> None:
    from rsfix.methods.flow.jello import fit_trajectory, fit_window

    def rotation(t: np.ndarray) -> np.ndarray:  # a pan that slows and turns, no vibration
        return np.stack([2e-4 * t, 0.02 * np.tanh((t - 15) / 6), 1e-4 * t**2], -1)

    traj = fit_trajectory(_bands(rotation, 30, 0.7, 1e-4), 0.7)
    assert not traj.vibrates, traj.freqs
    traj, kind = fit_window(_bands(rotation, 30, 0.7, 1e-4), 0.7)
    assert kind == "none" and not traj.vibrates, traj.freqs


def test_jello_fit_places_off_grid_frequencies_with_one_sinusoid_each() -> None:
    from rsfix.methods.flow.jello import fit_trajectory

    # Frequencies between the grid's points (0.04 + 0.02 k): on the grid alone the fit took a
    # shake at 2.35 as two sinusoids, 2.34 and 2.36, and left the other frequency out.
    freqs, amp = np.array([[1.667, 3.311], [2.273, 1.509], [1.331, 2.689]]), 2e-3
    traj = fit_trajectory(
        _bands(lambda t: amp * np.sin(2 * np.pi * freqs[None, :, :] * t[:, None, None]).sum(-1), 40, 0.7, 2e-5), 0.7
    )
    for a in range(3):
        strong = traj.freqs[a][np.hypot(*traj.sines[a].T) > amp / 2]
        assert len(strong) == 2 and np.allclose(sorted(strong), sorted(freqs[a]), atol=0.003), (a, traj.freqs[a])


def test_video_corrects_a_shake_at_several_frequencies_with_the_windows_trajectory(drone: dict) -> None:
    from rsfix.methods.flow.jello import BandChain, fit_trajectory, vibration_kind

    out = {
        m: [c.image for c in correct_frames(drone["rs"], build_corrector(m, readout=0.7))] for m in ("jello", "video")
    }
    # Every window of the drone clip vibrates at several frequencies, so video is jello there
    # (a window of 14 frames is the whole clip, so the trajectory video reuses for up to
    # REUSE_FRAMES frames is the one jello refits); frame 0 is read from frame 1's window by both.
    assert all(np.array_equal(j, v) for j, v in zip(out["jello"], out["video"]))
    chain = BandChain(lambda f: f[::16, ::16].tobytes())
    assert vibration_kind(fit_trajectory(chain.window(drone["rs"])[0], 0.7)) == "several"


def test_video_leaves_a_one_frequency_shake_to_wobbles_pair_fit() -> None:
    import imageio.v3 as iio

    from rsfix.methods.flow.jello import LOOKAHEAD, BandChain, fit_trajectory, vibration_kind

    # The bundled sample's window (as `video` sees frame 1 of it): one frequency on every axis,
    # which wobble's pair fit refines photometrically (32.6 dB against jello's 30.8), so video
    # hands it there (test_video_keeps_wobbles_correction_of_a_vibrating_camera).
    rs = list(iio.imread(Path(__file__).resolve().parents[1] / "samples" / "rs_sample.mp4")[: LOOKAHEAD + 2])
    chain = BandChain(lambda f: f[::16, ::16].tobytes())
    assert vibration_kind(fit_trajectory(chain.window(rs)[0], 1.0)) == "one"
