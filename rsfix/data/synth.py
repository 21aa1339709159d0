"""A physically exact rolling-shutter simulator: textured planes seen by a moving pinhole camera.

This module samples a scene and a camera motion from a seed (or takes an explicit
:class:`~rsfix.data.render.Motion`) and renders RS pairs and sequences with their GS targets
and exact ground truth (:func:`render_pair`, :func:`render_sequence`, :func:`render_rs_frames`).
The camera, the planes and the renderer are :mod:`rsfix.data.render` (its docstring has the
geometry; docs/data.md the full description); the realistic presets (``SynthConfig.realism``)
are :mod:`rsfix.data.realism`.

Timing: row y of RS frame k is exposed at ``t = k + gamma * y / H``; ``gs_f`` of frame k is
at t = k, ``gs_m`` at t = k + gamma / 2.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from rsfix.data import realism
from rsfix.data.realism import RealismParams
from rsfix.data.render import (
    Camera,
    Motion,
    Plane,
    View,
    pair_flow,
    recoverable_mask,
    render_gs,
    render_rs,
    rotvec_to_matrix,
    undistortion_flow,
)
from rsfix.data.textures import TEXTURE_SETS, sample_texture

MOTIONS = ("smooth", "vibration", "mixed", "rotation")
SCENES = ("planes", "plane")
REALISMS = ("clean", "driving", "handheld")  # "clean": the exact renders; others: rsfix.data.realism

# Depth ranges (scene units; the GS target camera sits at the origin looking along +z).
_BG_DEPTH = (8.0, 16.0)
_FG_NEAR = 2.0


@dataclass
class SynthConfig:
    """Simulator settings; every range is sampled per sequence from the seed.

    width, height: image size in pixels. gamma: readout time / frame period, a float or a
    (lo, hi) range sampled uniformly. motion: preset ("smooth", "vibration", "mixed",
    "rotation") used when no explicit Motion is given. scene: "planes" (background + 0 to
    ``max_foreground`` foreground planes) or "plane" (one fronto-parallel plane).
    textures: texture set ("train", "val", "procedural", "all"; see rsfix.data.textures).
    max_rotation_deg: bound of |omega| on each axis, degrees per frame period.
    max_translation: bound of |velocity| on x and y (z: half of it), scene units per frame
    period; foreground planes are at depth >= 2, so 0.06 moves them by up to 3 % of the width
    per frame and the background (depth 8-16) by under 0.75 %.
    jitter_amp_deg, jitter_freq: ranges of the vibration preset's jitter (degrees; cycles
    per frame period). max_foreground: most foreground planes. focal: focal length in pixels
    (None: the image width).
    realism: "clean" (default: the exact, noise-free renders of rsfix.data.render) or a preset calibrated on
    real pairs (rsfix.data.realism, docs/realistic-sim.md): "driving" (Carla-RS-like:
    forward-looking car camera, ground, buildings, sky, objects) or "handheld" (Fastec-RS-like:
    street-level tracking shots with near objects, multi-frequency shake). A realistic preset
    replaces the scene, the motion and the rotation/translation ranges above (``motion``,
    ``scene``, ``max_*``, ``jitter_*`` are ignored) and degrades the RS frames only (noise,
    blur, exposure and white-balance drift, JPEG); ``gs_*`` stay exact. realism_params:
    None (the preset's ranges) or a rsfix.data.realism.RealismParams overriding them.
    """

    width: int = 640
    height: int = 480
    gamma: float | tuple[float, float] = 1.0
    motion: str = "mixed"
    scene: str = "planes"
    textures: str = "train"
    max_rotation_deg: float = 5.0
    max_translation: float = 0.06
    jitter_amp_deg: tuple[float, float] = (0.1, 0.6)
    jitter_freq: tuple[float, float] = (0.5, 4.0)
    max_foreground: int = 3
    focal: float | None = None
    realism: str = "clean"
    realism_params: RealismParams | None = None


# ----------------------------------------------------------------------------- scenes and motion


def _tilted_frame(rng: np.random.Generator, max_tilt_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A unit normal tilted from +z by up to ``max_tilt_deg`` and in-plane axes e1 (~x), e2 (~y),
    rotated in-plane by up to +-17 degrees."""
    tilt = np.deg2rad(rng.uniform(0.0, max_tilt_deg))
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    rot = rotvec_to_matrix(tilt * np.array([np.cos(azimuth), np.sin(azimuth), 0.0]))
    spin = rotvec_to_matrix(np.array([0.0, 0.0, rng.uniform(-0.3, 0.3)]))
    frame = rot @ spin
    return frame[:, 2], frame[:, 0], frame[:, 1]


def _plane(
    rng: np.random.Generator,
    cfg: SynthConfig,
    focal: float,
    origin: np.ndarray,
    max_tilt_deg: float,
    extent_px: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, int, int]:
    """Plane frame and texture size for a plane through ``origin`` covering ``extent_px`` (w, h) image pixels."""
    normal, e1, e2 = _tilted_frame(rng, max_tilt_deg)
    # One texel spans 1.0-1.5 pixels at the origin's depth: textures are magnified, not aliased.
    texel = rng.uniform(1.0, 1.5) * origin[2] / focal
    tw = int(np.ceil(extent_px[0] * origin[2] / focal / texel)) + 8
    th = int(np.ceil(extent_px[1] * origin[2] / focal / texel)) + 8
    return normal, e1, e2, texel, tw, th


def sample_scene(rng: np.random.Generator, cfg: SynthConfig, focal: float) -> list[Plane]:
    """The planes of a scene in the world frame (camera at t_ref looking along +z).

    Background: depth 8-16, tilted up to 20 degrees (0 for scene="plane"), opaque, textured
    over 1.3x the view. Foreground ("planes" only): 0..max_foreground planes at depth
    2..0.6 x background, tilted up to 30 degrees, centred anywhere in the view, alpha-shaped
    as ellipses or star polygons 10-35 % of the width across.
    """
    w, h = cfg.width, cfg.height
    z_bg = rng.uniform(*_BG_DEPTH)
    flat = cfg.scene == "plane"
    origin = np.array([0.0, 0.0, z_bg])
    normal, e1, e2, texel, tw, th = _plane(rng, cfg, focal, origin, 0.0 if flat else 20.0, (1.3 * w, 1.3 * h))
    if flat:
        normal, e1, e2 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    tex, info = sample_texture(rng, cfg.textures, th, tw)
    planes = [Plane(normal, float(normal @ origin), origin, e1, e2, texel, tex, None, info)]
    if flat:
        return planes
    kinv = np.linalg.inv(np.array([[focal, 0.0, (w - 1) / 2.0], [0.0, focal, (h - 1) / 2.0], [0.0, 0.0, 1.0]]))
    for _ in range(int(rng.integers(0, cfg.max_foreground + 1))):
        z = rng.uniform(_FG_NEAR, 0.6 * z_bg)
        centre_px = np.array([rng.uniform(-0.1, 1.1) * w, rng.uniform(-0.1, 1.1) * h, 1.0])
        origin = z * (kinv @ centre_px)
        radius_px = rng.uniform(0.05, 0.175) * w
        normal, e1, e2, texel, tw, th = _plane(rng, cfg, focal, origin, 30.0, (2.2 * radius_px, 2.2 * radius_px))
        radius = radius_px * z / focal
        if rng.random() < 0.5:
            shape: tuple[Any, ...] = ("ellipse", radius, radius * rng.uniform(0.5, 1.0))
        else:
            n = int(rng.integers(3, 9))
            angles = 2.0 * np.pi * (np.arange(n) + rng.uniform(-0.3, 0.3, n)) / n + rng.uniform(0.0, 2.0 * np.pi)
            angles = np.sort(angles)
            shape = ("polygon", angles, radius * rng.uniform(0.5, 1.0, n))
        tex, info = sample_texture(rng, cfg.textures, th, tw)
        planes.append(Plane(normal, float(normal @ origin), origin, e1, e2, texel, tex, shape, info))
    return planes


def sample_motion(rng: np.random.Generator, cfg: SynthConfig, kind: str) -> tuple[str, Motion]:
    """Draw a Motion of preset ``kind``; returns the concrete preset ("mixed" picks one) and the Motion.

    smooth: omega per axis U(-m, m) with m = max_rotation_deg; half the time an angular
    acceleration U(-0.1 m, 0.1 m) per axis; velocity U(-v, v) on x, y and U(-v/2, v/2) on z,
    v = max_translation. vibration: smooth + jitter of amplitude U(jitter_amp_deg) and
    frequency U(jitter_freq) with random phases. rotation: omega only. mixed: smooth 45 %,
    vibration 45 %, rotation 10 %.
    """
    if kind == "mixed":
        kind = str(rng.choice(["smooth", "vibration", "rotation"], p=[0.45, 0.45, 0.1]))
    m = np.deg2rad(cfg.max_rotation_deg)
    omega = tuple(float(x) for x in rng.uniform(-m, m, 3))
    if kind == "rotation":
        return kind, Motion(omega=omega, velocity=(0.0, 0.0, 0.0))  # type: ignore[arg-type]
    v = cfg.max_translation
    velocity = tuple(float(x) for x in rng.uniform(-1.0, 1.0, 3) * np.array([v, v, v / 2]))
    alpha = tuple(float(x) for x in rng.uniform(-0.1 * m, 0.1 * m, 3)) if rng.random() < 0.5 else (0.0, 0.0, 0.0)
    motion = Motion(omega=omega, velocity=velocity, alpha=alpha)  # type: ignore[arg-type]
    if kind == "vibration":
        motion.jitter_amp = float(np.deg2rad(rng.uniform(*cfg.jitter_amp_deg)))
        motion.jitter_freq = float(rng.uniform(*cfg.jitter_freq))
        motion.jitter_phase = tuple(float(x) for x in rng.uniform(0.0, 2.0 * np.pi, 3))  # type: ignore[assignment]
    return kind, motion


def check_config(cfg: SynthConfig) -> None:
    """Raise ValueError with a one-line message if ``cfg`` is unusable."""
    if cfg.width < 8 or cfg.height < 8:
        raise ValueError(f"image size must be at least 8x8, got {cfg.width}x{cfg.height}")
    if cfg.motion not in MOTIONS:
        raise ValueError(f"unknown motion {cfg.motion!r}; choose one of {', '.join(MOTIONS)}")
    if cfg.scene not in SCENES:
        raise ValueError(f"unknown scene {cfg.scene!r}; choose one of {', '.join(SCENES)}")
    if cfg.textures not in TEXTURE_SETS:
        raise ValueError(f"unknown texture set {cfg.textures!r}; choose one of {', '.join(TEXTURE_SETS)}")
    lo, hi = _gamma_range(cfg.gamma)
    if not (0.0 <= lo <= hi <= 2.0):
        raise ValueError(f"gamma must lie in [0, 2] (readout time / frame period), got {cfg.gamma}")
    if cfg.max_foreground < 0 or cfg.max_rotation_deg < 0 or cfg.max_translation < 0:
        raise ValueError("max_foreground, max_rotation_deg and max_translation must be >= 0")
    if cfg.realism not in REALISMS:
        raise ValueError(f"unknown realism {cfg.realism!r}; choose one of {', '.join(REALISMS)}")


def _gamma_range(gamma: float | tuple[float, float]) -> tuple[float, float]:
    if isinstance(gamma, (tuple, list)):
        return float(gamma[0]), float(gamma[1])
    return float(gamma), float(gamma)


def _setup(
    seed: int, cfg: SynthConfig, motion: Motion | None, t_ref: float
) -> tuple[Camera, list[Plane], dict[str, Any]]:
    """Camera, scene and meta of a seed. Separate random streams for gamma, motion and scene,
    so passing an explicit Motion keeps the seed's scene."""
    check_config(cfg)
    root = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x5EED])
    g_rng, m_rng, s_rng = (np.random.default_rng(s) for s in root.spawn(3))
    lo, hi = _gamma_range(cfg.gamma)
    gamma = float(g_rng.uniform(lo, hi)) if hi > lo else lo
    focal = float(cfg.focal) if cfg.focal else float(cfg.width)
    if cfg.realism != "clean":
        kind, sampled, planes = realism.sample_scene_and_motion(s_rng, m_rng, cfg, focal)
        motion, kind = (sampled, kind) if motion is None else (motion, "custom")
    else:
        if motion is None:
            kind, motion = sample_motion(m_rng, cfg, cfg.motion)
        else:
            kind = "custom"
        planes = sample_scene(s_rng, cfg, focal)
    camera = Camera(cfg.width, cfg.height, focal, motion, gamma, t_ref)
    meta = {
        "seed": int(seed),
        "gamma": gamma,
        "motion_kind": kind,
        "motion": {k: _plain(v) for k, v in dataclasses.asdict(motion).items()},
        "focal": focal,
        "scene": cfg.scene,
        "textures": [p.info for p in planes],
    }
    if cfg.realism != "clean":
        meta["realism"] = cfg.realism
    return camera, planes, meta


def _plain(v: Any) -> Any:
    """Tuples (nested: the shake's K x 3) as lists, for JSON-like meta."""
    return [_plain(x) for x in v] if isinstance(v, tuple) else v


# ----------------------------------------------------------------------------- pairs and sequences


def render_pair(seed: int, cfg: SynthConfig, motion: Motion | None = None) -> dict[str, Any]:
    """Render an RS pair with its GS targets and exact ground truth, deterministic from ``seed``.

    The world frame is the camera at t = 1 (the GS target). Returns
    ``rs`` [2, H, W, 3] float32 RGB in [0, 1] (frames 0 and 1), ``gs_f`` [H, W, 3] (GS at t = 1,
    first scanline of frame 1), ``gs_m`` [H, W, 3] (t = 1 + gamma / 2), ``gs_f0`` [H, W, 3]
    (t = 0), ``mask`` [H, W] bool (gs_f pixel seen by RS frame 1, like Carla-RS's masks),
    ``flow`` [2, H, W, 2] float32 (x, y) RS frame t -> gs_f, ``flow_valid`` [2, H, W] bool and
    ``meta`` (seed, gamma, motion_kind, motion as plain lists, focal, scene, textures).
    With ``cfg.realism`` other than "clean", ``rs`` holds the degraded frames (multiples of
    1/255, like decoded video), ``rs_clean`` [2, H, W, 3] the exact ones the ground truth
    describes, and ``meta["degradation"]`` the sampled degradation parameters.
    """
    camera, planes, meta = _setup(seed, cfg, motion, t_ref=1.0)
    rs = [render_rs(camera, planes, k) for k in (0, 1)]
    gs_f = render_gs(camera, planes, 1.0)
    flows = [undistortion_flow(camera, planes, v, 1.0) for v in rs]
    extra: dict[str, Any] = {}
    if cfg.realism != "clean":
        deg = realism.sample_degradation(seed, cfg)
        meta["degradation"] = dataclasses.asdict(deg)
        extra["rs_clean"] = np.stack([v.image for v in rs])
        rs_images = np.stack([realism.capture(seed, camera, planes, k, v.image, deg) for k, v in zip((0, 1), rs)])
    else:
        rs_images = np.stack([v.image for v in rs])
    return {
        "rs": rs_images,
        **extra,
        "gs_f": gs_f.image,
        "gs_m": render_gs(camera, planes, 1.0 + 0.5 * camera.gamma, points=False).image,
        "gs_f0": render_gs(camera, planes, 0.0, points=False).image,
        "mask": recoverable_mask(camera, planes, gs_f, 1),
        "flow": np.stack([f for f, _ in flows]),
        "flow_valid": np.stack([v for _, v in flows]),
        "meta": meta,
    }


def render_sequence(
    seed: int,
    cfg: SynthConfig,
    n_frames: int,
    motion: Motion | None = None,
    flows: bool = False,
    pair_flows: bool = False,
) -> dict[str, Any]:
    """Render ``n_frames`` consecutive RS frames with their GS frames, deterministic from ``seed``.

    The world frame is the camera at the middle of the sequence. Returns ``rs``, ``gs_f``
    (t = k), ``gs_m`` (t = k + gamma / 2), each [N, H, W, 3] float32 RGB in [0, 1], ``mask``
    [N, H, W] bool (gs_f of frame k seen by RS frame k: the mask of pair (k-1, k)) and ``meta``.
    With ``flows``: ``flow`` [N, 2, H, W, 2] and ``flow_valid`` [N, 2, H, W], entry k holding
    the flows of RS frames k-1 and k to gs_f of frame k (entry 0 is all invalid).
    With ``pair_flows``: ``pair_flow`` [N, 2, H, W, 2] and ``pair_flow_valid`` [N, 2, H, W], entry
    k holding the exact optical flows between RS frames k-1 and k, forward (k-1 -> k) and
    backward (k -> k-1) (:func:`rsfix.data.render.pair_flow`; entry 0 is all invalid): what an
    optical-flow estimator should find, for telling flow errors from motion-model errors.
    With ``cfg.realism`` other than "clean": ``rs`` degraded as in :func:`render_pair`,
    ``rs_clean`` [N, H, W, 3] exact, ``meta["degradation"]``.
    """
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    camera, planes, meta = _setup(seed, cfg, motion, t_ref=(n_frames - 1) / 2.0)
    h, w = cfg.height, cfg.width
    realistic = cfg.realism != "clean"
    if realistic:
        deg = realism.sample_degradation(seed, cfg)
        meta["degradation"] = dataclasses.asdict(deg)
    out: dict[str, Any] = {k: [] for k in ("rs", "gs_f", "gs_m", "mask") + (("rs_clean",) if realistic else ())}
    flow = np.zeros((n_frames, 2, h, w, 2), np.float32)
    valid = np.zeros((n_frames, 2, h, w), bool)
    pflow = np.zeros((n_frames, 2, h, w, 2), np.float32) if pair_flows else None
    pvalid = np.zeros((n_frames, 2, h, w), bool) if pair_flows else None
    prev: View | None = None
    for k in range(n_frames):
        rs = render_rs(camera, planes, k)
        gs_f = render_gs(camera, planes, float(k))
        if realistic:
            out["rs_clean"].append(rs.image)
            out["rs"].append(realism.capture(seed, camera, planes, k, rs.image, deg))
        else:
            out["rs"].append(rs.image)
        out["gs_f"].append(gs_f.image)
        out["gs_m"].append(render_gs(camera, planes, k + 0.5 * camera.gamma, points=False).image)
        out["mask"].append(recoverable_mask(camera, planes, gs_f, k))
        if flows and prev is not None:
            for j, v in enumerate((prev, rs)):
                flow[k, j], valid[k, j] = undistortion_flow(camera, planes, v, float(k))
        if pflow is not None and pvalid is not None and prev is not None:
            pflow[k, 0], pvalid[k, 0] = pair_flow(camera, planes, prev, k)
            pflow[k, 1], pvalid[k, 1] = pair_flow(camera, planes, rs, k - 1)
        prev = rs
    result: dict[str, Any] = {k: np.stack(v) for k, v in out.items()}
    if flows:
        result["flow"], result["flow_valid"] = flow, valid
    if pair_flows:
        result["pair_flow"], result["pair_flow_valid"] = pflow, pvalid
    meta["n_frames"] = n_frames
    result["meta"] = meta
    return result


def render_rs_frames(seed: int, cfg: SynthConfig, n_frames: int, motion: Motion | None = None) -> list[np.ndarray]:
    """Only the RS frames of :func:`render_sequence` (same scene, motion and world frame), as
    HxWx3 uint8 RGB, about 3x faster: for evaluations that need no ground truth (e.g. readout
    estimation). A realistic preset degrades them as :func:`render_sequence` does."""
    camera, planes, _ = _setup(seed, cfg, motion, t_ref=(n_frames - 1) / 2.0)
    if cfg.realism == "clean":
        images = (render_rs(camera, planes, k).image for k in range(n_frames))
    else:
        deg = realism.sample_degradation(seed, cfg)
        images = (
            realism.capture(seed, camera, planes, k, render_rs(camera, planes, k).image, deg) for k in range(n_frames)
        )
    return [np.clip(im * 255.0 + 0.5, 0, 255).astype(np.uint8) for im in images]


def sample_seed(seed: int, index: int) -> int:
    """The simulator seed of item ``index`` (sample or sequence) of a run seeded ``seed``
    (well mixed, 31 bits, so nearby seeds and indices give unrelated scenes)."""
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(index)]).generate_state(1)[0] & 0x7FFFFFFF)
