"""Realistic presets of the rolling-shutter simulator: scenes, motions and capture degradations
calibrated on real RS pairs (docs/realistic-sim.md has the measurements and the table).

``SynthConfig(realism="driving")`` (Carla-RS-like) or ``realism="handheld"`` (Fastec-RS-like)
makes :func:`rsfix.data.synth.render_pair` / ``render_sequence`` use this module:

- :func:`sample_scene_and_motion`: a rig (camera height, pitch, roll) above a ground plane, a
  layered scene (buildings or backdrops with finite tops, a flat sky behind them, objects
  standing on the ground: cars, poles, people, signs) and a motion of the kind (driving:
  forward speed + yaw; handheld: lateral tracking with parallax or a pan), plus a
  multi-frequency rotation shake (``Motion.shake_*``, a different frequency per axis).
- :func:`sample_degradation` / :func:`capture`: what a camera and a video codec do to each
  RS frame (motion blur from sub-exposure renders, exposure and white-balance drift,
  defocus, signal-dependent and row noise, 8-bit quantisation, JPEG). Only the RS frames are
  degraded; the GS frames and the ground truth stay exact.

Scene coordinates are built in a *vehicle frame* V (x right, y down, z forward, origin at the
camera centre at t_ref, ground at y = camera height) and rotated into the world frame (the
camera at t_ref) by the rig's pitch and roll. Everything is drawn from the streams that
rsfix.data.synth hands in (scene, motion) or from the seed (degradations), so a seed renders
the same pair every time; no global state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from rsfix.data.render import Camera, Motion, Plane, render_rs, rotvec_to_matrix, row_times
from rsfix.data.textures import sample_texture

if TYPE_CHECKING:  # annotations only: rsfix.data.synth imports this module to run the presets
    from rsfix.data.synth import SynthConfig

# Key of the degradation random streams (separate from the scene/motion/gamma streams, so the
# degradations can change without moving a seed's scene).
_DEG_KEY = 0xDE6
# Most texels on a texture side: large planes (ground, walls) repeat their texture mirrored
# beyond it rather than decode ever larger crops.
_MAX_TEX = 1024
_SKY_DEPTH = 1000.0
_PERIODIC = ("checker", "stripes")  # procedural kinds of rsfix.data.textures the presets avoid


@dataclass(frozen=True)
class RealismParams:
    """Sampled ranges of a realistic preset; (lo, hi) pairs are drawn uniformly per sequence.

    Rig and scene (scene units ~ metres): cam_height, pitch_deg (positive looks down), roll_deg
    (+-); n_objects (integer range), object_depth (depth of the objects standing on the
    ground), flat_prob (probability that a wall, backdrop or object is textureless: a flat
    colour with faint shading), ground_contrast (contrast factor of the ground's texture:
    asphalt, pavement and lawns are dull), markings (probability of road markings on the
    ground), facade_prob (probability that a wall or backdrop shows a window grid), grain
    (amplitude range of a multiplicative grain 1-2 texels across on every textured plane; off
    in both presets: it made gradients and SSIM unlike the real pairs'), texel_px (one
    texel's size in pixels at a plane's reference depth; below 1 the mip filter blurs).
    Motion, per frame period: speed (driving: forward; handheld: lateral, units), yaw_deg
    (|yaw rate|, random sign), rot_deg (pitch and roll rates U(-r, r)), pan_prob and pan_deg
    (handheld: probability and |yaw rate| of a rotation-dominated pan instead of a tracking
    shot), shake_amp_deg (total shake amplitude per axis, split over the components),
    shake_freq (cycles per frame period, drawn per component and axis), shake_components.
    Degradations (8-bit levels for noise): noise (std at mid grey), shot (fraction of the
    noise variance that grows with the signal), row_noise (std of a per-row offset), defocus
    (Gaussian sigma, px), exposure (exposure time / frame period; motion blur is averaged from
    blur_samples sub-exposure renders), jpeg (quality range; None: no compression),
    gain_drift (|log-gain rate| per frame period), wb_drift (std of per-channel log-gain rates).
    """

    kind: str
    cam_height: tuple[float, float]
    pitch_deg: tuple[float, float]
    roll_deg: float
    n_objects: tuple[int, int]
    object_depth: tuple[float, float]
    flat_prob: float
    ground_contrast: tuple[float, float]
    markings: float
    facade_prob: float
    grain: tuple[float, float]
    texel_px: tuple[float, float]
    speed: tuple[float, float]
    yaw_deg: tuple[float, float]
    rot_deg: float
    pan_prob: float
    pan_deg: tuple[float, float]
    shake_amp_deg: tuple[float, float]
    shake_freq: tuple[float, float]
    shake_components: tuple[int, int]
    noise: tuple[float, float]
    shot: tuple[float, float]
    row_noise: tuple[float, float]
    defocus: tuple[float, float]
    exposure: tuple[float, float]
    blur_samples: int
    jpeg: tuple[int, int] | None
    gain_drift: float
    wb_drift: float


# Calibrated on the real pairs' statistics with textures="train" and seeds below 2**31
# (docs/realistic-sim.md says how each range was set).
PRESETS: dict[str, RealismParams] = {
    "driving": RealismParams(
        kind="driving",
        cam_height=(1.5, 6.0),
        pitch_deg=(5.0, 35.0),
        roll_deg=3.0,
        n_objects=(4, 10),
        object_depth=(4.0, 40.0),
        flat_prob=0.15,
        ground_contrast=(0.8, 1.3),
        markings=0.8,
        facade_prob=0.7,
        grain=(0.0, 0.0),
        texel_px=(0.9, 1.2),
        speed=(0.05, 0.3),
        yaw_deg=(1.0, 3.5),
        rot_deg=1.5,
        pan_prob=0.0,
        pan_deg=(0.0, 0.0),
        shake_amp_deg=(0.05, 0.15),
        shake_freq=(0.2, 0.7),
        shake_components=(1, 2),
        noise=(1.5, 3.0),
        shot=(0.3, 0.8),
        row_noise=(0.0, 0.3),
        defocus=(0.0, 0.5),
        exposure=(0.0, 0.0),
        blur_samples=1,
        jpeg=None,
        gain_drift=0.01,
        wb_drift=0.003,
    ),
    "handheld": RealismParams(
        kind="handheld",
        cam_height=(1.0, 1.8),
        pitch_deg=(-8.0, 12.0),
        roll_deg=3.0,
        n_objects=(1, 5),
        object_depth=(3.0, 12.0),
        flat_prob=0.1,
        ground_contrast=(0.4, 1.0),
        markings=0.2,
        facade_prob=0.5,
        grain=(0.0, 0.0),
        texel_px=(0.9, 1.2),
        speed=(0.2, 0.8),
        yaw_deg=(0.0, 1.5),
        rot_deg=0.5,
        pan_prob=0.15,
        pan_deg=(2.0, 5.0),
        shake_amp_deg=(0.03, 0.2),
        shake_freq=(0.5, 2.0),
        shake_components=(1, 3),
        noise=(2.0, 3.5),
        shot=(0.3, 0.8),
        row_noise=(0.2, 0.8),
        defocus=(0.0, 0.3),
        exposure=(0.0, 0.08),
        blur_samples=3,
        jpeg=(92, 98),
        gain_drift=0.03,
        wb_drift=0.005,
    ),
}


def params_of(cfg: SynthConfig) -> RealismParams:
    """The ranges of ``cfg``'s preset (``cfg.realism_params`` when given)."""
    p = cfg.realism_params if cfg.realism_params is not None else PRESETS[cfg.realism]
    if not isinstance(p, RealismParams):
        raise TypeError(f"realism_params must be a RealismParams, got {type(p).__name__}")
    return p


# ----------------------------------------------------------------------------- scenes


def _rot_x(a: float) -> np.ndarray:
    return rotvec_to_matrix(np.array([a, 0.0, 0.0]))


def _rectangle(half_a: float, half_b: float) -> tuple[Any, ...]:
    """The alpha shape |a| <= half_a, |b| <= half_b."""
    return ("rect", float(half_a), float(half_b))


def flat_texture(rng: np.random.Generator, h: int, w: int, sky: bool = False) -> np.ndarray:
    """A textureless surface [h, w, 3] float32 RGB in [0, 1]: one colour with faint, smooth
    shading (0.5-3 % amplitude; real walls and skies are never exactly flat). ``sky``: pale
    blue to grey, brighter, with a vertical gradient."""
    if sky:
        base = np.array([0.55, 0.68, 0.85], np.float32) * rng.uniform(0.85, 1.15) + rng.uniform(-0.08, 0.08, 3).astype(
            np.float32
        )
        grey = rng.uniform(0.0, 0.8)  # overcast skies are grey
        base = (1.0 - grey) * base + grey * np.float32(base.mean())
        ramp = np.linspace(-1.0, 1.0, h, dtype=np.float32)[:, None, None] * np.float32(rng.uniform(0.0, 0.08))
    else:
        base = rng.uniform(0.1, 0.9, 3).astype(np.float32)
        ramp = np.float32(0.0)
    shade = cv2.resize(rng.standard_normal((4, 4)).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    amp = np.float32(rng.uniform(0.005, 0.03))
    tex = base[None, None, :] * (1.0 + ramp + amp * shade[..., None])
    return np.ascontiguousarray(np.clip(tex, 0.0, 1.0), dtype=np.float32)


def _paint_markings(rng: np.random.Generator, tex: np.ndarray, texel: float) -> np.ndarray:
    """Road markings on a ground texture [h, w, 3] (texture columns along x, rows along z):
    1-4 lane lines along the travel direction, 0.1-0.2 units wide, white or yellow, half of them
    dashed, and sometimes transverse lines (stop lines, parking bays). High-contrast edges at the
    scale of the motion are what makes real road scenes differ so much between frames."""
    h, w = tex.shape[:2]
    out = tex.copy()
    mask = np.zeros((h, w), np.float32)
    cols = np.arange(w, dtype=np.float32) * np.float32(texel)
    rows = np.arange(h, dtype=np.float32) * np.float32(texel)
    for _ in range(int(rng.integers(1, 5))):
        a0, half = rng.uniform(0.0, w * texel), rng.uniform(0.05, 0.1)
        line = (np.abs(cols - a0) <= half).astype(np.float32)[None, :]
        if rng.random() < 0.5:
            dash, gap = rng.uniform(1.5, 4.0), rng.uniform(2.0, 8.0)
            line = line * (np.mod(rows + rng.uniform(0.0, dash + gap), dash + gap) < dash).astype(np.float32)[:, None]
        mask = np.maximum(mask, np.broadcast_to(line, (h, w)))
    if rng.random() < 0.4:
        period, half = rng.uniform(2.0, 6.0), rng.uniform(0.05, 0.2)
        across = (np.abs(np.mod(rows, period) - period / 2.0) <= half).astype(np.float32)[:, None]
        mask = np.maximum(mask, np.broadcast_to(across, (h, w)))
    # Antialias the painted edges (about one texel) so only the mip filter decides the blur.
    mask = cv2.GaussianBlur(mask, (0, 0), 0.7)[..., None]
    paint = np.array([0.92, 0.92, 0.9] if rng.random() < 0.75 else [0.9, 0.75, 0.25], np.float32) * np.float32(
        rng.uniform(0.75, 1.0)
    )
    return np.clip(out * (1.0 - mask) + paint * mask, 0.0, 1.0).astype(np.float32)


def _facade(rng: np.random.Generator, tex: np.ndarray, texel: float) -> np.ndarray:
    """A building front on top of a texture [h, w, 3]: a grid of windows (0.8-2 units wide,
    1-2 high, dark or sky-reflecting) on a wall whose colour is the texture's, dulled."""
    h, w = tex.shape[:2]
    wall = tex.mean(axis=(0, 1), keepdims=True) + np.float32(0.3) * (tex - tex.mean(axis=(0, 1), keepdims=True))
    wall = np.clip(wall * np.float32(rng.uniform(0.8, 1.3)), 0.0, 1.0)
    wx, wy = rng.uniform(0.8, 2.0), rng.uniform(1.0, 2.0)
    sx, sy = wx + rng.uniform(0.5, 2.0), wy + rng.uniform(1.0, 2.5)
    u = np.mod(np.arange(w, dtype=np.float32) * np.float32(texel) + rng.uniform(0.0, sx), sx) < wx
    v = np.mod(np.arange(h, dtype=np.float32) * np.float32(texel) + rng.uniform(0.0, sy), sy) < wy
    mask = cv2.GaussianBlur((v[:, None] & u[None, :]).astype(np.float32), (0, 0), 0.7)[..., None]
    glass = rng.uniform(0.03, 0.45, 3).astype(np.float32)
    return np.clip(wall * (1.0 - mask) + glass * mask, 0.0, 1.0).astype(np.float32)


def _grain(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Zero-mean fine grain [h, w] float32, unit std: white noise blurred over ~1 texel."""
    n = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 0.8)
    return n / np.float32(max(float(n.std()), 1e-6))


def _pyramid(tex: np.ndarray) -> tuple[np.ndarray, ...]:
    """Mip levels 1.. of a texture (cv2.pyrDown, halving each side) down to about 8 texels."""
    levels: list[np.ndarray] = []
    while min(tex.shape[:2]) >= 16 and len(levels) < 7:
        tex = cv2.pyrDown(tex)
        levels.append(tex)
    return tuple(levels)


class _Builder:
    """Collects the planes of a scene built in the vehicle frame V and turns them into world
    (camera at t_ref) planes: X_world = rig^T X_V, rig = camera-to-vehicle rotation."""

    def __init__(
        self, rng: np.random.Generator, cfg: SynthConfig, p: RealismParams, focal: float, rig: np.ndarray
    ) -> None:
        self.rng, self.cfg, self.p, self.focal, self.rig = rng, cfg, p, focal, rig
        self.planes: list[Plane] = []

    def add(
        self,
        origin: np.ndarray,
        e1: np.ndarray,
        e2: np.ndarray,
        depth: float,
        extent: tuple[float, float],
        shape: tuple[Any, ...] | None,
        texture: str = "set",
        marked: bool = False,
        building: bool = False,
    ) -> None:
        """A plane through ``origin`` (V) with in-plane axes e1, e2 (V), textured over ``extent``
        (scene units along e1, e2), one texel spanning texel_px pixels at ``depth``.
        ``texture``: "set" (cfg.textures, or flat with probability flat_prob), "ground" (from
        cfg.textures at ground_contrast, partly desaturated), "flat", "sky". ``marked``: paint
        road markings on the texture (probability markings); ``building``: draw a window grid
        over it (probability facade_prob)."""
        rng = self.rng
        texel = rng.uniform(*self.p.texel_px) * depth / self.focal
        tw = int(min(_MAX_TEX, np.ceil(extent[0] / texel) + 8))
        th = int(min(_MAX_TEX, np.ceil(extent[1] / texel) + 8))
        if texture == "set" and rng.random() < self.p.flat_prob:
            texture = "flat"
        if texture in ("set", "ground"):
            tex, info = sample_texture(rng, self.cfg.textures, th, tw)
            # Full-contrast checkerboards and stripes over whole planes are rare in real scenes
            # and were the worst DIS failures (repeated patterns match at the wrong period):
            # with them, "train" (30 % procedural) scored 2.1-2.8 dB below "val" (no procedural).
            # Redraw them (a few tries; a mirrored clip crop or noise texture usually comes).
            for _ in range(4):
                if info.get("kind") not in _PERIODIC:
                    break
                tex, info = sample_texture(rng, self.cfg.textures, th, tw)
            if texture == "ground":
                mean = tex.mean(axis=(0, 1), keepdims=True)
                grey = tex.mean(axis=2, keepdims=True)
                sat = np.float32(rng.uniform(0.5, 1.0))
                tex = sat * tex + (1.0 - sat) * grey
                tex = np.clip(mean + np.float32(rng.uniform(*self.p.ground_contrast)) * (tex - mean), 0.0, 1.0).astype(
                    np.float32
                )
            if marked and rng.random() < self.p.markings:
                tex = _paint_markings(rng, tex, texel)
            if building and rng.random() < self.p.facade_prob:
                tex = _facade(rng, tex, texel)
            g = rng.uniform(*self.p.grain)
            if g > 0.0:
                tex = np.clip(tex * (1.0 + np.float32(g) * _grain(rng, th, tw)[..., None]), 0.0, 1.0)
        else:
            tex, info = flat_texture(rng, th, tw, sky=texture == "sky"), {"source": "procedural", "kind": texture}
        o, a, b = (self.rig.T @ np.asarray(v, np.float64) for v in (origin, e1, e2))
        n = np.cross(a, b)
        self.planes.append(Plane(n, float(n @ o), o, a, b, texel, tex, shape, info, mips=_pyramid(tex)))


def _object(b: _Builder, h: float, depth: tuple[float, float], lateral: float) -> None:
    """An object standing on the ground (y_V = h): a car, pole, person, sign, tree or box,
    as a vertical plane facing the camera (yawed by up to 50 degrees), cut to its outline."""
    rng = b.rng
    kind = str(rng.choice(["car", "pole", "person", "sign", "tree", "box"]))
    width, height = {
        "car": (rng.uniform(1.6, 4.5), rng.uniform(1.3, 2.0)),
        "pole": (rng.uniform(0.1, 0.4), rng.uniform(2.5, 8.0)),
        "person": (rng.uniform(0.4, 0.7), rng.uniform(1.5, 1.9)),
        "sign": (rng.uniform(0.5, 1.2), rng.uniform(0.5, 1.2)),
        "tree": (rng.uniform(1.5, 4.0), rng.uniform(2.0, 6.0)),
        "box": (rng.uniform(0.8, 6.0), rng.uniform(0.8, 4.0)),
    }[kind]
    z = rng.uniform(*depth)
    x = rng.uniform(-lateral, lateral) * z / 10.0 + rng.uniform(-2.0, 2.0)
    # Signs and tree crowns sit on a post/trunk above the ground; the rest stands on it.
    lift = rng.uniform(1.5, 2.5) if kind == "sign" else (rng.uniform(0.5, 2.0) if kind == "tree" else 0.0)
    yaw = np.deg2rad(rng.uniform(-50.0, 50.0))
    e1 = np.array([np.cos(yaw), 0.0, np.sin(yaw)])
    origin = np.array([x, h - lift - height / 2.0, z])
    if kind in ("sign", "tree") or (kind == "person" and rng.random() < 0.5):
        shape: tuple[Any, ...] = ("ellipse", width / 2.0, height / 2.0)
    else:
        shape = _rectangle(width / 2.0, height / 2.0)
    b.add(origin, e1, np.array([0.0, 1.0, 0.0]), z, (width, height), shape)


def _ground_sky(b: _Builder, h: float, pitch: float, backdrop: tuple[float, float], top: tuple[float, float]) -> None:
    """Ground y_V = h (infinite), a backdrop (facades, tree line) at depth ``backdrop`` whose top
    edge is ``top`` above the ground, and a textureless sky behind everything."""
    rng, H, f = b.rng, b.cfg.height, b.focal
    # Reference depth of the ground: where the ray through the row 3/4 down the image meets it.
    down = pitch + np.arctan(0.25 * H / f)
    z_ref = float(np.clip(h / np.tan(max(down, 0.02)), 2.0, 60.0))
    b.add(
        np.array([0.0, h, z_ref]),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 0.0, 1.0]),
        z_ref,
        (4.0 * z_ref, 8.0 * z_ref),
        None,
        texture="ground",
        marked=True,
    )
    zb = rng.uniform(*backdrop)
    height = rng.uniform(*top)
    b.add(
        np.array([0.0, h - height / 2.0, zb]),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 1.0, 0.0]),
        zb,
        (1.5 * zb, height),
        _rectangle(50.0 * zb, height / 2.0),
        building=True,
    )
    b.add(
        np.array([0.0, 0.0, _SKY_DEPTH]),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 1.0, 0.0]),
        _SKY_DEPTH,
        (2.0 * _SKY_DEPTH, 2.0 * _SKY_DEPTH),
        None,
        texture="sky",
    )


def _driving_scene(b: _Builder, h: float, pitch: float) -> None:
    """A road seen from a car: ground, buildings along the road (walls parallel to the travel
    direction, finite height), a backdrop and sky, objects on the ground."""
    rng, p = b.rng, b.p
    _ground_sky(b, h, pitch, backdrop=(40.0, 150.0), top=(5.0, 40.0))
    for side in (-1.0, 1.0):
        if rng.random() < 0.7:
            x = side * rng.uniform(5.0, 15.0)
            z0, length, height = rng.uniform(-5.0, 15.0), rng.uniform(20.0, 120.0), rng.uniform(3.0, 25.0)
            zc = z0 + length / 2.0
            b.add(
                np.array([x, h - height / 2.0, zc]),
                np.array([0.0, 0.0, 1.0]),
                np.array([0.0, 1.0, 0.0]),
                float(np.hypot(x, max(z0, 5.0))),
                (length, height),
                _rectangle(length / 2.0, height / 2.0),
                building=True,
            )
    for _ in range(int(rng.integers(p.n_objects[0], p.n_objects[1] + 1))):
        _object(b, h, p.object_depth, lateral=8.0)


def _handheld_scene(b: _Builder, h: float, pitch: float) -> None:
    """A street-level view: ground, far backdrop (tree line, facades) and sky, often a mid-depth
    facade, and near objects (cars, people, poles, signs) that give strong parallax."""
    rng, p = b.rng, b.p
    _ground_sky(b, h, pitch, backdrop=(15.0, 80.0), top=(3.0, 25.0))
    if rng.random() < 0.6:
        z, width, height = rng.uniform(6.0, 20.0), rng.uniform(5.0, 30.0), rng.uniform(3.0, 12.0)
        yaw = np.deg2rad(rng.uniform(-30.0, 30.0))
        b.add(
            np.array([rng.uniform(-8.0, 8.0), h - height / 2.0, z]),
            np.array([np.cos(yaw), 0.0, np.sin(yaw)]),
            np.array([0.0, 1.0, 0.0]),
            z,
            (width, height),
            _rectangle(width / 2.0, height / 2.0),
            building=True,
        )
    for _ in range(int(rng.integers(p.n_objects[0], p.n_objects[1] + 1))):
        _object(b, h, p.object_depth, lateral=6.0)


def _shake(rng: np.random.Generator, p: RealismParams) -> dict[str, tuple[tuple[float, float, float], ...]]:
    """Motion.shake_* fields: K components, each axis with its own frequencies and phases and
    a total amplitude U(shake_amp_deg) split over the components by random weights."""
    k = int(rng.integers(p.shake_components[0], p.shake_components[1] + 1))
    total = np.deg2rad(rng.uniform(*p.shake_amp_deg, size=3))
    weights = rng.dirichlet(np.ones(k), size=3).T  # [K, 3], each axis' weights sum to 1
    amp = weights * total
    freq = rng.uniform(*p.shake_freq, size=(k, 3))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(k, 3))
    as_tuples = lambda a: tuple(tuple(float(x) for x in row) for row in a)  # noqa: E731
    return {"shake_amp": as_tuples(amp), "shake_freq": as_tuples(freq), "shake_phase": as_tuples(phase)}


def sample_scene_and_motion(
    s_rng: np.random.Generator, m_rng: np.random.Generator, cfg: SynthConfig, focal: float
) -> tuple[str, Motion, list[Plane]]:
    """The planes (world frame) and the Motion of a realistic preset; returns (motion kind, Motion, planes).

    The rig (height, pitch, roll) comes from the scene stream, so an explicit Motion keeps the
    seed's scene; the motion stream draws speeds, rates and shake, expressed in the camera
    axes at t_ref (rotation rates about the vehicle's vertical are rotated into them).
    """
    p = params_of(cfg)
    h = s_rng.uniform(*p.cam_height)
    pitch = np.deg2rad(s_rng.uniform(*p.pitch_deg))
    roll = np.deg2rad(s_rng.uniform(-p.roll_deg, p.roll_deg))
    # Camera-to-vehicle rotation: pitch down about x (rotating +z towards +y, the ground), then roll.
    rig = _rot_x(-pitch) @ rotvec_to_matrix(np.array([0.0, 0.0, roll]))
    b = _Builder(s_rng, cfg, p, focal, rig)
    (_driving_scene if p.kind == "driving" else _handheld_scene)(b, h, pitch)

    r = np.deg2rad(p.rot_deg)
    sign = lambda: float(m_rng.choice([-1.0, 1.0]))  # noqa: E731
    speed = m_rng.uniform(*p.speed)
    if p.kind == "driving":
        kind = "driving"
        vel_v = np.array([m_rng.uniform(-0.05, 0.05) * speed, m_rng.uniform(-0.02, 0.02) * speed, speed])
        yaw = sign() * np.deg2rad(m_rng.uniform(*p.yaw_deg))
    elif m_rng.random() < p.pan_prob:
        kind = "pan"
        vel_v = 0.2 * speed * m_rng.uniform(-1.0, 1.0, 3)
        yaw = sign() * np.deg2rad(m_rng.uniform(*p.pan_deg))
    else:
        kind = "tracking"
        vel_v = np.array([sign() * speed, m_rng.uniform(-0.05, 0.05) * speed, m_rng.uniform(-0.15, 0.15) * speed])
        yaw = sign() * np.deg2rad(m_rng.uniform(*p.yaw_deg))
    omega_v = np.array([m_rng.uniform(-r, r), yaw, m_rng.uniform(-r, r)])
    motion = Motion(
        omega=tuple(float(x) for x in rig.T @ omega_v),  # type: ignore[arg-type]
        velocity=tuple(float(x) for x in rig.T @ vel_v),  # type: ignore[arg-type]
        **_shake(m_rng, p),
    )
    return kind, motion, b.planes


# ----------------------------------------------------------------------------- capture


@dataclass
class Degradation:
    """Degradation parameters of one sequence (see RealismParams): noise, shot, row_noise (8-bit
    levels), defocus (px), exposure (frame periods), blur_samples, jpeg_quality (0: none),
    gain_rate (per-channel log-gain rate per frame period, RGB)."""

    noise: float
    shot: float
    row_noise: float
    defocus: float
    exposure: float
    blur_samples: int
    jpeg_quality: int
    gain_rate: tuple[float, float, float]


def sample_degradation(seed: int, cfg: SynthConfig) -> Degradation:
    """The degradations of ``seed`` (their own random stream: deterministic from the seed)."""
    p = params_of(cfg)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, _DEG_KEY]))
    gain = rng.uniform(-p.gain_drift, p.gain_drift) + rng.normal(0.0, p.wb_drift, 3)
    return Degradation(
        noise=float(rng.uniform(*p.noise)),
        shot=float(rng.uniform(*p.shot)),
        row_noise=float(rng.uniform(*p.row_noise)),
        defocus=float(rng.uniform(*p.defocus)),
        exposure=float(rng.uniform(*p.exposure)),
        blur_samples=int(p.blur_samples),
        jpeg_quality=int(rng.integers(p.jpeg[0], p.jpeg[1] + 1)) if p.jpeg else 0,
        gain_rate=tuple(float(x) for x in gain),  # type: ignore[arg-type]
    )


def capture(
    seed: int, camera: Camera, planes: list[Plane], frame: int, clean: np.ndarray, deg: Degradation
) -> np.ndarray:
    """RS frame ``frame`` as a camera and codec deliver it, [H, W, 3] float32 RGB, multiples of 1/255.

    ``clean`` [H, W, 3] is the exact render of the frame. In the order of a real capture:
    motion blur (mean of ``blur_samples`` renders over the exposure window, centred on each
    row's time so the ground truth still describes the frame), exposure / white-balance
    drift (log gain linear in each row's time, 1 at the GS target time t_ref, as the real
    datasets' targets share the exposure of the frame they are cut from), defocus, noise
    (variance ``noise^2 ((1 - shot) + shot * 2 I)``, plus a per-row offset like fixed-pattern
    row noise), rounding to 8 bits and JPEG (OpenCV's encoder, 4:2:0 chroma) at the sampled
    quality. The noise of frame k has its own stream, from (seed, k).
    """
    img = clean
    n = deg.blur_samples
    if deg.exposure > 0.0 and n > 1:
        acc = np.zeros_like(clean)
        for dt in deg.exposure * (np.arange(n) / (n - 1) - 0.5):
            acc += clean if abs(dt) < 1e-12 else render_rs(camera, planes, frame, float(dt)).image
        img = acc / np.float32(n)
    t = row_times(camera, frame) - camera.t_ref
    img = img * np.exp(t[:, None, None] * np.asarray(deg.gain_rate)[None, None, :]).astype(np.float32)
    if deg.defocus > 0.05:
        img = cv2.GaussianBlur(img, (0, 0), deg.defocus)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, _DEG_KEY, int(frame)]))
    h, w = img.shape[:2]
    var = np.float32((deg.noise / 255.0) ** 2) * ((1.0 - deg.shot) + deg.shot * 2.0 * np.clip(img, 0.0, 1.0))
    img = img + np.sqrt(var) * rng.standard_normal((h, w, 3), dtype=np.float32)
    img = img + np.float32(deg.row_noise / 255.0) * rng.standard_normal((h, 1, 1), dtype=np.float32)
    u8 = np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
    if deg.jpeg_quality:
        ok, buf = cv2.imencode(
            ".jpg", cv2.cvtColor(u8, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, deg.jpeg_quality]
        )
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        u8 = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return u8.astype(np.float32) * np.float32(1.0 / 255.0)


__all__ = [
    "PRESETS",
    "Degradation",
    "RealismParams",
    "capture",
    "flat_texture",
    "params_of",
    "sample_degradation",
    "sample_scene_and_motion",
]
