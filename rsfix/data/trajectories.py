"""Time-varying camera motion for whole simulated clips: the motion real footage has.

The constant-velocity, constant-acceleration and sinusoid terms of :class:`rsfix.data.synth.Motion`
cover pairs; a clip of real footage changes its acceleration all the time. Each kind below
draws one :class:`Motion` for a clip of ``n_frames`` frames (time in frame periods, 0 at the
first frame; rates are given per second and converted with ``fps``), with a knot path
(``Motion.path_*``, a natural cubic spline) for the parts that are not sinusoids:

- ``walk``: handheld walking: a slow pan (0.1-0.6 deg/frame), sway at 1-2.5 Hz on every axis
  (0.2-1 deg), tremor at 6-12 Hz (0.02-0.08 deg), vertical bob of the camera centre at the step
  rate (1.6-2.2 Hz, 1-3 cm) and a walking speed of ~1.2 m/s;
- ``pan_turn``: a pan that slows, stops and turns back: yaw rate ``peak tanh((t_stop - t) / tau)``
  (peak 2-3.5 deg/frame, tau 4-12 frames, the stop inside the clip's middle half), a small
  pitch drift and tremor;
- ``car``: a car-mounted camera: forward drive (8-18 m/s), 2-3 damped pitch bumps at 1.5-3 Hz
  (0.3-1.2 deg, decay 0.3-0.7 s) with the matching bounce of the centre, a turn whose yaw rate
  ramps up to 0.5-1.5 deg/frame;
- ``drone``: drone vibration: 2-3 sinusoids per axis at 40-110 Hz (0.03-0.15 deg each; 1.3-3.7
  cycles per frame at 30 fps) over a slow drift whose rate itself sways at 0.2-0.5 Hz;
- ``steady``: a steady pan and translation, nothing else (its readout cannot be told);
- ``rotor``: one motor's vibration: one sinusoid at the same frequency on every axis, 20-105 Hz
  (0.67-3.5 cycles per frame at 30 fps; 0.05-0.2 deg per axis), over a drone's slow drift:
  the one-frequency shake of the bundled sample, in a realistic scene.

Units: rotations rad (camera axes at t_ref: x right/pitch, y down/yaw, z forward/roll), scene
units ~ metres. :func:`scene_for` names the realistic preset whose scene suits the kind (a car
drives over a road; the rest use the street-level scene), so parallax is always present.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rsfix.data.synth import Motion, SynthConfig, render_rs_frames, render_sequence

KINDS = ("walk", "pan_turn", "car", "drone", "steady", "rotor")
KNOT_STEP = 0.25  # frame periods between path knots (the slowest path term has ~30 knots per cycle)
_MARGIN = 4.0  # frame periods of path before the first and after the last frame


def scene_for(kind: str) -> str:
    """The realistic preset (rsfix.data.realism) whose scene and degradations suit ``kind``."""
    _check(kind)
    return "driving" if kind == "car" else "handheld"


def _check(kind: str) -> None:
    if kind not in KINDS:
        raise ValueError(f"unknown trajectory kind {kind!r}; choose one of {', '.join(KINDS)}")


def _sines(rng: np.random.Generator, n: int, hz: tuple[float, float], deg: tuple[float, float], fps: float):
    """n sinusoid components per axis: (amp [n, 3] rad, freq [n, 3] cycles/frame, phase [n, 3])."""
    amp = np.deg2rad(rng.uniform(*deg, size=(n, 3)))
    freq = rng.uniform(*hz, size=(n, 3)) / fps
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(n, 3))
    return amp, freq, phase


def _tuples(a: np.ndarray) -> tuple:
    return tuple(tuple(float(x) for x in row) for row in np.atleast_2d(a))


def sample_trajectory(rng: np.random.Generator, kind: str, n_frames: int, fps: float = 30.0) -> Motion:
    """A :class:`Motion` of ``kind`` (module docstring) for frames 0..n_frames-1."""
    _check(kind)
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    t = np.arange(-_MARGIN, n_frames - 1 + _MARGIN + 1e-9, KNOT_STEP)
    rot = np.zeros((len(t), 3))
    centre = np.zeros((len(t), 3))
    sign = float(rng.choice([-1.0, 1.0]))
    omega = np.zeros(3)
    velocity = np.zeros(3)
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    if kind == "steady":
        omega = np.deg2rad(rng.uniform(-1.0, 1.0, 3)) * np.array([0.5, 1.0, 0.3])
        velocity = rng.uniform(-0.03, 0.03, 3)
    elif kind == "walk":
        omega[1] = sign * np.deg2rad(rng.uniform(0.1, 0.6))
        velocity = np.array([rng.uniform(-0.01, 0.01), 0.0, rng.uniform(0.03, 0.05)])
        parts.append(_sines(rng, 2, (1.0, 2.5), (0.1, 0.5), fps))  # sway
        parts.append(_sines(rng, 2, (6.0, 12.0), (0.01, 0.04), fps))  # tremor
        step = rng.uniform(1.6, 2.2) / fps
        bob = rng.uniform(0.01, 0.03)
        phase = rng.uniform(0.0, 2.0 * np.pi)
        centre[:, 1] = bob * np.sin(2.0 * np.pi * step * t + phase)
        centre[:, 0] = 0.5 * bob * np.sin(np.pi * step * t + phase)  # side to side at half the step rate
    elif kind == "pan_turn":
        peak = np.deg2rad(rng.uniform(2.0, 3.5))
        tau = rng.uniform(4.0, 12.0)
        t_stop = rng.uniform(0.25, 0.75) * (n_frames - 1)
        # Yaw angle: the integral of peak tanh((t_stop - t) / tau).
        rot[:, 1] = -sign * peak * tau * np.log(np.cosh((t - t_stop) / tau))
        omega[0] = np.deg2rad(rng.uniform(-0.2, 0.2))
        velocity = rng.uniform(-0.01, 0.01, 3)
        parts.append(_sines(rng, 2, (6.0, 12.0), (0.01, 0.03), fps))
    elif kind == "car":
        speed = rng.uniform(8.0, 18.0) / fps
        velocity = np.array([0.0, 0.0, speed])
        for _ in range(int(rng.integers(2, 4))):
            t_b = rng.uniform(-0.2, 0.8) * (n_frames - 1)
            f = rng.uniform(1.5, 3.0) / fps
            decay = rng.uniform(0.3, 0.7) * fps
            amp = np.deg2rad(rng.uniform(0.3, 1.2)) * float(rng.choice([-1.0, 1.0]))
            s = np.clip(t - t_b, 0.0, None)
            bump = amp * np.exp(-s / decay) * np.sin(2.0 * np.pi * f * s)
            rot[:, 0] += bump
            centre[:, 1] += 0.3 * bump  # the body bounces with its pitch (~0.3 m lever)
        ramp = rng.uniform(15.0, 40.0)
        t_turn = rng.uniform(-0.3, 0.5) * (n_frames - 1)
        r_max = sign * np.deg2rad(rng.uniform(0.5, 1.5))
        # Yaw rate r_max * smoothstep((t - t_turn) / ramp), integrated in closed form.
        u = np.clip((t - t_turn) / ramp, 0.0, 1.0)
        rot[:, 1] = r_max * ramp * (u**3 - 0.5 * u**4) + r_max * np.clip(t - t_turn - ramp, 0.0, None)
        parts.append(_sines(rng, 1, (8.0, 15.0), (0.01, 0.03), fps))  # engine and road
    elif kind == "rotor":
        omega = np.deg2rad(rng.uniform(-0.5, 0.5, 3)) * np.array([0.5, 1.0, 0.3])
        parts.append(_sines(rng, 1, (0.2, 0.5), (0.5, 2.0), fps))  # drift, as a drone's
        amp, freq, phase = _sines(rng, 1, (20.0, 105.0), (0.05, 0.2), fps)
        parts.append((amp, np.full_like(freq, freq[0, 0]), phase))  # one frequency on every axis
        velocity = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.02, 0.02), rng.uniform(0.0, 0.15)])
    else:  # drone
        omega = np.deg2rad(rng.uniform(-0.5, 0.5, 3)) * np.array([0.5, 1.0, 0.3])
        drift = _sines(rng, 1, (0.2, 0.5), (0.5, 2.0), fps)
        parts.append(drift)
        parts.append(_sines(rng, int(rng.integers(2, 4)), (40.0, 110.0), (0.03, 0.15), fps))
        velocity = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.02, 0.02), rng.uniform(0.0, 0.15)])
    amp = np.concatenate([p[0] for p in parts]) if parts else np.zeros((0, 3))
    freq = np.concatenate([p[1] for p in parts]) if parts else np.zeros((0, 3))
    phase = np.concatenate([p[2] for p in parts]) if parts else np.zeros((0, 3))
    has_path = bool(np.any(rot) or np.any(centre))
    return Motion(
        omega=tuple(float(x) for x in omega),  # type: ignore[arg-type]
        velocity=tuple(float(x) for x in velocity),  # type: ignore[arg-type]
        shake_amp=_tuples(amp) if len(amp) else (),
        shake_freq=_tuples(freq) if len(freq) else (),
        shake_phase=_tuples(phase) if len(phase) else (),
        path_t=tuple(float(x) for x in t) if has_path else (),
        path_r=_tuples(rot) if has_path else (),
        path_c=_tuples(centre) if has_path and np.any(centre) else (),
    )


def clip_motion(seed: int, kind: str, n_frames: int, fps: float = 30.0) -> Motion:
    """The Motion of clip ``seed`` of ``kind`` (its own random stream, deterministic from the seed)."""
    return sample_trajectory(
        np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x7A1])), kind, n_frames, fps
    )


def clip_config(
    kind: str, width: int = 640, height: int = 480, gamma: float = 1.0, textures: str = "train"
) -> SynthConfig:
    """The simulator settings of a clip of ``kind``: its realistic scene and degradations, this size and readout."""
    return SynthConfig(width=width, height=height, gamma=gamma, textures=textures, realism=scene_for(kind))


def render_clip(
    seed: int,
    kind: str,
    n_frames: int,
    *,
    width: int = 640,
    height: int = 480,
    gamma: float = 1.0,
    fps: float = 30.0,
    textures: str = "train",
    truth: bool = True,
    flows: bool = False,
    pair_flows: bool = False,
) -> dict[str, Any]:
    """A whole clip of ``kind``: :func:`rsfix.data.synth.render_sequence`'s dict (``rs`` degraded,
    ``gs_f``/``gs_m`` per frame, ``meta`` with ``trajectory`` = kind; with ``flows`` also the
    exact undistortion flows ``flow``/``flow_valid``; with ``pair_flows`` the exact optical flows
    between consecutive RS frames ``pair_flow``/``pair_flow_valid``) or, with ``truth=False``, only
    ``{"rs": [N, H, W, 3] uint8 RGB, "meta": {...}}`` (about 3x faster)."""
    cfg = clip_config(kind, width, height, gamma, textures)
    motion = clip_motion(seed, kind, n_frames, fps)
    if not truth:
        frames = render_rs_frames(seed, cfg, n_frames, motion)
        return {"rs": np.stack(frames), "meta": {"seed": int(seed), "gamma": gamma, "trajectory": kind}}
    out = render_sequence(seed, cfg, n_frames, motion, flows=flows, pair_flows=pair_flows)
    out["meta"]["trajectory"] = kind
    return out


__all__ = ["KINDS", "clip_config", "clip_motion", "render_clip", "sample_trajectory", "scene_for"]
