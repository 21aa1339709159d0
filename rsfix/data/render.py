"""The exact renderer of the rolling-shutter simulator: a moving pinhole camera, textured planes,
per-row ray casting and the ground truth (:mod:`rsfix.data.synth` samples the scenes and
motions and renders pairs and sequences with it; :mod:`rsfix.data.realism` builds its
realistic scenes from the same pieces).

Geometry (all arrays numpy; docs/data.md has the full description):

- Camera: pinhole, focal ``f`` (default: image width), principal point at the image centre
  ``((W - 1) / 2, (H - 1) / 2)``; pixel centres at integer coordinates, x right, y down,
  z forward. Its pose at continuous time ``t`` (in frame periods) is a camera-to-world
  rotation ``R(t) = exp([r(t)]x)`` and a centre ``C(t)``, with
  ``r(t) = omega (t - t_ref) + alpha (t - t_ref)^2 / 2 + A (sin(2 pi f_j t + phi) - sin(2 pi f_j t_ref + phi))``
  ``+ sum_k A_k (sin(2 pi f_k t + phi_k) - sin(2 pi f_k t_ref + phi_k))`` (the optional
  multi-frequency shake, per axis) and ``C(t) = velocity (t - t_ref)``. The world frame is
  the camera at ``t_ref`` (the GS target time of a pair, 1.0), so constant ``omega`` is a
  constant angular velocity.
- Timing: row y of RS frame k is exposed at ``t = k + gamma * y / H``; a GS image at time t
  has every pixel at t.
- Rendering casts, for every pixel, the ray of its own exposure time, intersects every plane
  analytically, keeps the nearest hit that passes the plane's alpha test and samples the
  plane's texture bilinearly (cv2.remap, whose weights are quantised to 1/32 texel). No
  frame interpolation, no iteration.
- Ground truth: a pixel's surface point X is projected into the GS target camera; it is
  visible there when the target ray through that projection hits the same plane first (a ray
  meets a plane once, so "same plane" means "same point": an exact depth test).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

# Rays whose direction makes a grazing angle with a plane (|cos| below this) miss it.
_GRAZING = 1e-4


@dataclass
class Motion:
    """Camera motion over continuous time t (frame periods), see the module docstring.

    omega: rotation-vector rate, rad per frame period (x, y, z camera axes at t_ref).
    velocity: camera-centre velocity, scene units per frame period (world = camera at t_ref).
    alpha: angular acceleration, rad per frame period^2.
    jitter_amp: amplitude of the sinusoidal rotation jitter on each axis, rad.
    jitter_freq: jitter frequency, cycles per frame period (> 1 wobbles within a frame).
    jitter_phase: jitter phase per axis, rad.
    shake_amp, shake_freq, shake_phase: an optional spectrum of rotation shake, K components
        of one (x, y, z) triple each (K x 3: amplitude rad, frequency cycles per frame period,
        phase rad), so each axis has frequencies of its own (handheld shake has no single
        frequency); empty (the default) adds nothing. Used by the realistic presets
        (rsfix.data.realism); it adds to, and is independent of, the single-frequency jitter.
    path_t, path_r, path_c: an optional time-varying trajectory (pans that slow, stop and turn
        back, damped bumps, a turn that accelerates; rsfix.data.trajectories): knot times [T]
        (frame periods, increasing) with the rotation vector [T, 3] (rad) and the camera-centre
        offset [T, 3] (scene units; empty: none) at each, interpolated by a natural cubic
        spline (C2: its acceleration is continuous) and added to the terms above, relative to
        their value at t_ref. Times outside the knots extrapolate the end polynomials.
    """

    omega: tuple[float, float, float]
    velocity: tuple[float, float, float]
    alpha: tuple[float, float, float] = (0.0, 0.0, 0.0)
    jitter_amp: float = 0.0
    jitter_freq: float = 0.0
    jitter_phase: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shake_amp: tuple[tuple[float, float, float], ...] = ()
    shake_freq: tuple[tuple[float, float, float], ...] = ()
    shake_phase: tuple[tuple[float, float, float], ...] = ()
    path_t: tuple[float, ...] = ()
    path_r: tuple[tuple[float, float, float], ...] = ()
    path_c: tuple[tuple[float, float, float], ...] = ()


def _path(times: tuple[float, ...], values: tuple[tuple[float, float, float], ...], t: np.ndarray, t_ref: float):
    """Natural cubic spline through (times, values [T, 3]) at ``t`` [...] minus its value at t_ref: [..., 3]."""
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(np.asarray(times), np.asarray(values), axis=0, bc_type="natural")
    return spline(t) - spline(t_ref)


@dataclass
class Plane:
    """A textured plane ``normal . X = offset`` (world frame).

    ``origin`` is the point on the plane at the texture centre, ``e1``/``e2`` the in-plane
    unit axes along texture columns/rows, ``texel`` the size of one texel in scene units,
    ``texture`` [h, w, 3] float32 RGB in [0, 1] (mirrored beyond its border, so the plane is
    infinite). ``shape`` is None (opaque everywhere) or the alpha shape in plane coordinates
    (a, b) = ((X - origin) . e1, (X - origin) . e2): ("ellipse", ra, rb),
    ("polygon", angles [n], radii [n]) for a star polygon around the origin, or
    ("rect", half_a, half_b) for |a| <= half_a, |b| <= half_b. ``mips``: empty
    (plain bilinear lookups, the exact clean renders) or the texture's coarser mip levels
    (level k = ``texture`` reduced 2^k times by cv2.pyrDown), which makes :func:`shade` filter
    minified texture trilinearly, as a GPU renderer does (a grazing ground would otherwise
    alias into moire that no camera records).
    """

    normal: np.ndarray
    offset: float
    origin: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    texel: float
    texture: np.ndarray
    shape: tuple[Any, ...] | None = None
    info: dict[str, Any] = field(default_factory=dict)
    mips: tuple[np.ndarray, ...] = field(default=(), repr=False)


@dataclass
class Camera:
    """Intrinsics, motion and timing of the simulated camera (see the module docstring)."""

    width: int
    height: int
    focal: float
    motion: Motion
    gamma: float
    t_ref: float
    rays: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Camera-frame ray directions K^-1 (x, y, 1) of every pixel centre, [H, W, 3] float32;
        # computed once because every view of the camera casts the same pixel grid.
        ys, xs = np.mgrid[0 : self.height, 0 : self.width].astype(np.float64)
        kinv = np.linalg.inv(self.K)
        self.rays = np.stack([xs, ys, np.ones_like(xs)], axis=-1).dot(kinv.T).astype(np.float32)

    @property
    def K(self) -> np.ndarray:
        """[3, 3] float64 intrinsic matrix."""
        return np.array(
            [[self.focal, 0.0, (self.width - 1) / 2.0], [0.0, self.focal, (self.height - 1) / 2.0], [0.0, 0.0, 1.0]]
        )


# ----------------------------------------------------------------------------- poses


def rotvec_to_matrix(r: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: rotation vectors [..., 3] (rad) -> rotation matrices [..., 3, 3] float64."""
    r = np.asarray(r, dtype=np.float64)
    theta = np.linalg.norm(r, axis=-1, keepdims=True)
    k = r / np.where(theta > 1e-12, theta, 1.0)
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    zero = np.zeros_like(kx)
    cross = np.stack([zero, -kz, ky, kz, zero, -kx, -ky, kx, zero], axis=-1).reshape(*r.shape[:-1], 3, 3)
    s = np.sin(theta)[..., None]
    c = np.cos(theta)[..., None]
    outer = k[..., :, None] * k[..., None, :]
    return c * np.eye(3) + s * cross + (1.0 - c) * outer


def rotate_inverse(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Apply the inverse of the rotations with rotation vectors r [..., 3] to vectors v [..., 3]
    (Rodrigues' formula on vectors, no matrices: R^T v = v cos - (k x v) sin + k (k . v)(1 - cos))."""
    theta = np.sqrt(r[..., 0] ** 2 + r[..., 1] ** 2 + r[..., 2] ** 2)
    inv = 1.0 / np.where(theta > 1e-12, theta, 1.0)
    kx, ky, kz = r[..., 0] * inv, r[..., 1] * inv, r[..., 2] * inv
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    c, s = np.cos(theta), np.sin(theta)
    kv = (kx * vx + ky * vy + kz * vz) * (1.0 - c)
    return np.stack(
        [
            vx * c - (ky * vz - kz * vy) * s + kx * kv,
            vy * c - (kz * vx - kx * vz) * s + ky * kv,
            vz * c - (kx * vy - ky * vx) * s + kz * kv,
        ],
        axis=-1,
    )


def rotation_vector(motion: Motion, t: np.ndarray, t_ref: float) -> np.ndarray:
    """The camera-to-world rotation vector r(t) [..., 3] (rad) at times ``t`` [...]."""
    t = np.asarray(t, dtype=np.float64)[..., None]
    dt = t - t_ref
    r = np.asarray(motion.omega) * dt + 0.5 * np.asarray(motion.alpha) * dt**2
    if motion.jitter_amp != 0.0:
        w = 2.0 * np.pi * motion.jitter_freq
        phase = np.asarray(motion.jitter_phase)
        r = r + motion.jitter_amp * (np.sin(w * t + phase) - np.sin(w * t_ref + phase))
    if motion.shake_amp:
        # [K, 3] components; t [..., 1] -> [..., 1, 1] so the sum runs over the K components.
        amp, w = np.asarray(motion.shake_amp), 2.0 * np.pi * np.asarray(motion.shake_freq)
        phase = np.asarray(motion.shake_phase)
        r = r + (amp * (np.sin(w * t[..., None] + phase) - np.sin(w * t_ref + phase))).sum(axis=-2)
    if motion.path_t and motion.path_r:
        r = r + _path(motion.path_t, motion.path_r, t[..., 0], t_ref)
    return r


def camera_centre(camera: Camera, t: np.ndarray) -> np.ndarray:
    """Camera centres [..., 3] float64 (world) at times ``t`` [...]."""
    t = np.asarray(t, dtype=np.float64)
    c = np.asarray(camera.motion.velocity) * (t[..., None] - camera.t_ref)
    m = camera.motion
    if m.path_t and m.path_c:
        c = c + _path(m.path_t, m.path_c, t, camera.t_ref)
    return c


def camera_pose(camera: Camera, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-to-world rotations [..., 3, 3] and centres [..., 3] (float64) at times ``t`` [...]."""
    return rotvec_to_matrix(rotation_vector(camera.motion, t, camera.t_ref)), camera_centre(camera, t)


def row_times(camera: Camera, frame: int) -> np.ndarray:
    """Exposure times [H] of the rows of RS frame ``frame``: ``frame + gamma * y / H``."""
    return frame + camera.gamma * np.arange(camera.height, dtype=np.float64) / camera.height


# ----------------------------------------------------------------------------- rays


def rs_rays(camera: Camera, frame: int, dt: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """World ray origins [H, 1, 3] and directions [H, W, 3] (float32) of RS frame ``frame``, one
    pose per row; ``dt`` (frame periods) shifts every row's time (sub-exposures of motion blur)."""
    times = row_times(camera, frame)
    if dt != 0.0:
        times = times + dt
    rot, centre = camera_pose(camera, times)
    dirs = np.matmul(camera.rays, rot.transpose(0, 2, 1).astype(np.float32))
    return centre[:, None, :].astype(np.float32), dirs


def gs_rays(camera: Camera, t: float) -> tuple[np.ndarray, np.ndarray]:
    """World ray origins [1, 1, 3] and directions [H, W, 3] (float32) of a GS image at time ``t``."""
    rot, centre = camera_pose(camera, np.asarray(t))
    return centre[None, None, :].astype(np.float32), camera.rays @ rot.T.astype(np.float32)


def _inside_shape(shape: tuple[Any, ...] | None, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Alpha test: bool array, True where plane coordinates (a, b) lie inside ``shape``."""
    if shape is None:
        return np.ones(a.shape, bool)
    if shape[0] == "ellipse":
        return (a / shape[1]) ** 2 + (b / shape[2]) ** 2 <= 1.0
    if shape[0] == "rect":
        return (np.abs(a) <= shape[1]) & (np.abs(b) <= shape[2])
    # Star polygon: the boundary radius along the direction of (a, b) is where that ray
    # crosses the edge between the two vertices whose angles bracket it.
    angles, radii = shape[1], shape[2]
    n = len(angles)
    theta = np.mod(np.arctan2(b, a) - angles[0], 2.0 * np.pi) + angles[0]
    k = np.clip(np.searchsorted(angles, theta, side="right") - 1, 0, n - 1)
    vx, vy = radii * np.cos(angles), radii * np.sin(angles)
    ax, ay, bx, by = vx[k], vy[k], vx[(k + 1) % n], vy[(k + 1) % n]
    ux, uy = np.cos(theta), np.sin(theta)
    edge_x, edge_y = bx - ax, by - ay
    boundary = (ax * edge_y - ay * edge_x) / (ux * edge_y - uy * edge_x)
    return a * a + b * b <= boundary * boundary


def _shape_radius(shape: tuple[Any, ...]) -> float:
    """Radius of a circle around the plane origin that contains the alpha shape."""
    if shape[0] == "rect":
        return float(np.hypot(shape[1], shape[2]))
    return float(max(shape[1], shape[2])) if shape[0] == "ellipse" else float(np.max(shape[2]))


@dataclass
class Hits:
    """Nearest opaque hits of a ray bundle: plane index [...] int (-1: none), ray parameter
    s [...] (hit = origin + s * direction) and plane coordinates a, b [...] (float32)."""

    plane: np.ndarray
    s: np.ndarray
    a: np.ndarray
    b: np.ndarray


def cast(planes: list[Plane], origins: np.ndarray, dirs: np.ndarray, coords: bool = True) -> Hits:
    """Intersect rays (origins broadcastable to dirs [..., 3]) with the planes; nearest opaque hit wins.

    ``coords=False`` skips the plane coordinates of the hits (``a``, ``b`` left zero) for
    visibility tests, which only need the plane index.
    """
    frames = np.concatenate([np.stack([p.normal, p.e1, p.e2]) for p in planes]).astype(np.float32)  # [3P, 3]
    # Components first ([3P, ...], contiguous) so each per-plane slice is a dense array.
    d = np.tensordot(frames, dirs.astype(np.float32, copy=False), axes=([1], [-1]))
    o = np.tensordot(frames, origins.astype(np.float32, copy=False), axes=([1], [-1]))
    shape = dirs.shape[:-1]
    best = np.full(shape, -1, np.int32)
    s_best = np.full(shape, np.inf, np.float32)
    a_best = np.zeros(shape, np.float32)
    b_best = np.zeros(shape, np.float32)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for i, p in enumerate(planes):
            # Ray X = o + s d meets n . X = offset at s = (offset - n . o) / (n . d); rays parallel
            # to the plane give inf/nan, which the comparisons below reject.
            s = (np.float32(p.offset) - o[3 * i]) / d[3 * i]
            hit = (s > 1e-6) & (s < s_best)
            need_ab = coords or p.shape is not None
            if need_ab:
                a = (o[3 * i + 1] - np.float32(p.origin @ p.e1)) + s * d[3 * i + 1]
                b = (o[3 * i + 2] - np.float32(p.origin @ p.e2)) + s * d[3 * i + 2]
            if p.shape is not None:
                # Alpha test only inside the shape's bounding circle (cheap reject first).
                near = hit & (a * a + b * b <= np.float32(_shape_radius(p.shape) ** 2))
                idx = np.nonzero(near)
                hit = np.zeros_like(hit)
                hit[idx] = _inside_shape(p.shape, a[idx], b[idx])
            np.copyto(best, np.int32(i), where=hit)
            np.copyto(s_best, s, where=hit)
            if coords:
                np.copyto(a_best, a, where=hit)
                np.copyto(b_best, b, where=hit)
    return Hits(best, s_best, a_best, b_best)


def _lookup(texture: np.ndarray, mu: np.ndarray, mv: np.ndarray) -> np.ndarray:
    """Bilinear samples [n, 3] of ``texture`` at texel coordinates mu, mv [n] (mirrored beyond the border)."""
    n = len(mu)
    # cv2.remap wants 2-D maps under 32767 on a side: lay the samples out in rows of 1024.
    rows = -(-n // 1024)
    maps = np.zeros((2, rows * 1024), np.float32)
    maps[0, :n], maps[1, :n] = mu, mv
    col = cv2.remap(
        texture,
        maps[0].reshape(rows, 1024),
        maps[1].reshape(rows, 1024),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REFLECT_101,
    )
    return col.reshape(-1, 3)[:n]


def _footprint(hits: Hits) -> np.ndarray:
    """Plane-coordinate length [H, W] (scene units) that one pixel of an image-grid ``hits``
    spans, for mip-level selection: from the plane coordinates of the neighbouring pixels on
    the same plane, like a GPU's screen-space derivatives. It is max(short axis, long axis / 2)
    of the footprint: a mild (2:1) anisotropic filter, so a grazing plane is neither aliased
    into moire nor smeared flat. NaN where no neighbour is on the same plane."""

    def step(axis: int) -> np.ndarray:
        # Squared (a, b) step to the next pixel along ``axis``: forward difference, backward
        # at the far edge or where the next pixel shows another plane.
        d2 = np.diff(hits.a, axis=axis) ** 2 + np.diff(hits.b, axis=axis) ** 2
        d2[np.diff(hits.plane, axis=axis) != 0] = np.nan
        pad_end, pad_start = [(0, 0), (0, 0)], [(0, 0), (0, 0)]
        pad_end[axis], pad_start[axis] = (0, 1), (1, 0)
        fwd = np.pad(d2, pad_end, constant_values=np.nan)
        return np.where(np.isnan(fwd), np.pad(d2, pad_start, constant_values=np.nan), fwd)

    with np.errstate(invalid="ignore"):
        lx, ly = np.sqrt(step(1)), np.sqrt(step(0))
        return np.maximum(np.fmin(lx, ly), 0.5 * np.fmax(lx, ly))


def shade(planes: list[Plane], hits: Hits) -> np.ndarray:
    """Texture colours of the hits, [..., 3] float32 RGB in [0, 1] (0 where nothing was hit).

    Planes with ``mips`` are filtered trilinearly when ``hits`` covers an image grid [H, W]."""
    out = np.zeros(hits.plane.shape + (3,), np.float32)
    footprint: np.ndarray | None = None  # computed once, on the first plane with mips
    for i, p in enumerate(planes):
        sel = hits.plane == i
        n = int(sel.sum())
        if n == 0:
            continue
        th, tw = p.texture.shape[:2]
        mu = hits.a[sel] / np.float32(p.texel) + np.float32((tw - 1) / 2.0)
        mv = hits.b[sel] / np.float32(p.texel) + np.float32((th - 1) / 2.0)
        if not p.mips or hits.plane.ndim != 2:
            out[sel] = _lookup(p.texture, mu, mv)
            continue
        if footprint is None:
            footprint = _footprint(hits)
        levels = (p.texture,) + p.mips
        with np.errstate(divide="ignore", invalid="ignore"):
            level = np.log2(footprint[sel] / np.float32(p.texel))
        level = np.clip(np.nan_to_num(level, nan=0.0), 0.0, len(p.mips))
        base = np.minimum(np.floor(level).astype(np.int64), len(p.mips) - 1)
        frac = (level - base).astype(np.float32)[:, None]
        col = np.empty((n, 3), np.float32)
        for k in range(int(base.min()), int(base.max()) + 1):
            m = base == k
            if not m.any():
                continue
            # pyrDown's pixel j sits on texel 2j of the level below: coordinates halve per level.
            lo = _lookup(levels[k], mu[m] / np.float32(2**k), mv[m] / np.float32(2**k))
            hi = _lookup(levels[k + 1], mu[m] / np.float32(2 ** (k + 1)), mv[m] / np.float32(2 ** (k + 1)))
            col[m] = lo + frac[m] * (hi - lo)
        out[sel] = col
    return out


def hit_points(origins: np.ndarray, dirs: np.ndarray, hits: Hits) -> np.ndarray:
    """World points [..., 3] float32 of the hits (NaN where nothing was hit)."""
    s = np.where(hits.plane >= 0, hits.s, np.float32(np.nan))
    return origins + s[..., None] * dirs


def project(camera: Camera, t: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project world points [..., 3] into the camera posed at times ``t`` (scalar or [...]).

    Returns pixel coordinates [..., 2] (x, y) and camera-frame depth z [...].
    """
    t = np.asarray(t, dtype=np.float64)
    rel = points - camera_centre(camera, t)
    if t.ndim == 0:
        # One pose: camera-frame point = R^T (X - C), a row-vector product with R.
        local = rel @ rotvec_to_matrix(rotation_vector(camera.motion, t, camera.t_ref))
    else:
        local = rotate_inverse(rotation_vector(camera.motion, t, camera.t_ref), rel)
    z = local[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = camera.focal * local[..., 0] / z + (camera.width - 1) / 2.0
        y = camera.focal * local[..., 1] / z + (camera.height - 1) / 2.0
    return np.stack([x, y], axis=-1), z


def visible_from(
    camera: Camera, planes: list[Plane], t: np.ndarray, points: np.ndarray, plane_idx: np.ndarray
) -> np.ndarray:
    """True where points [..., 3] on planes ``plane_idx`` [...] are the nearest opaque hit of
    the ray from the camera centre at time ``t`` (scalar or [...]) through them (exact occlusion test)."""
    centre = camera_centre(camera, np.asarray(t)).astype(np.float32)
    dirs = np.nan_to_num(points - centre, nan=0.0)
    hits = cast(planes, centre, dirs, coords=False)
    return (hits.plane == plane_idx) & (plane_idx >= 0)


def _in_image(camera: Camera, xy: np.ndarray, z: np.ndarray) -> np.ndarray:
    """True where projections [..., 2] with depth z [...] fall inside the image: within the
    pixels' footprint [-0.5, W - 0.5] x [-0.5, H - 0.5] (pixel centres are integers)."""
    x, y = xy[..., 0], xy[..., 1]
    with np.errstate(invalid="ignore"):
        return (z > 0) & (x >= -0.5) & (x <= camera.width - 0.5) & (y >= -0.5) & (y <= camera.height - 0.5)


def rs_project(
    camera: Camera, frame: int, points: np.ndarray, iterations: int = 12
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where RS frame ``frame`` images world points [..., 3]: the (continuous) row y* whose
    exposure time ``frame + gamma * y* / H`` projects the point onto row y*.

    With g(r) the row a point projects to under the exact pose of integer row r, integer
    fixed-point steps r <- round(g(r)) find the row next to the solution (g contracts: the
    image moves far less than H pixels per readout); y* then solves the line through g(r) and
    g(r +- 1), exact up to the change of the motion within one row time (under 0.01 px even
    for strong 3-4 cycles-per-frame jitter; ~1e-4 px for smooth motion).

    Returns pixel coordinates [..., 2] (x*, y*), the exposure times [...] and ``ok`` [...]
    (row search converged and the point is in front of the camera).
    """
    shape = points.shape[:-1]
    h = camera.height
    rot, centre = camera_pose(camera, row_times(camera, frame))
    rot, centre = rot.astype(np.float32), centre.astype(np.float32)
    finite = np.isfinite(points.reshape(-1, 3)).all(axis=1)
    pts = np.nan_to_num(points.reshape(-1, 3).astype(np.float32))
    cx, cy, f = (camera.width - 1) / 2.0, (h - 1) / 2.0, camera.focal

    def at_row(r: np.ndarray, sel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # Camera-frame point R_r^T (X - C_r) for each point's own row r.
        local = np.einsum("nj,nji->ni", pts[sel] - centre[r], rot[r])
        z = local[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return f * local[:, 0] / z + cx, f * local[:, 1] / z + cy, z

    everything = np.arange(len(pts))
    mid = project(camera, np.asarray(frame + 0.5 * camera.gamma), pts)[0][:, 1]
    r = np.clip(np.rint(np.nan_to_num(mid)), 0, h - 1).astype(np.int64)
    active = everything
    for _ in range(iterations):
        _, y, _ = at_row(r[active], active)
        new_r = np.clip(np.rint(np.nan_to_num(y)), 0, h - 1).astype(np.int64)
        moved = new_r != r[active]
        r[active] = new_r
        active = active[moved]
        if active.size == 0:
            break
    converged = np.ones(len(pts), bool)
    converged[active] = False  # cycling rows: contraction failed (absurdly fast motion)
    x0, y0, z0 = at_row(r, everything)
    step = np.where(np.nan_to_num(y0) >= r, 1, -1)
    step = np.where((r + step < 0) | (r + step > h - 1), -step, step)
    x1, y1, _ = at_row(r + step, everything)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (y1 - y0) / step
        frac = (y0 - r) / (1.0 - slope)
        ys = r + frac
        xs = x0 + (x1 - x0) * frac / step
    t = frame + camera.gamma * ys.astype(np.float64) / h
    ok = converged & finite & (z0 > 0) & np.isfinite(ys)
    xy = np.stack([xs, ys], axis=-1).astype(np.float64)
    return xy.reshape(*shape, 2), t.reshape(shape), ok.reshape(shape)


# ----------------------------------------------------------------------------- rendering


@dataclass
class View:
    """A rendered view: image [H, W, 3] float32, hits, world points [H, W, 3] and pixel times [H, 1]."""

    image: np.ndarray
    hits: Hits
    points: np.ndarray
    times: np.ndarray


def render_rs(camera: Camera, planes: list[Plane], frame: int, dt: float = 0.0) -> View:
    """RS frame ``frame``: every row y cast at its own time ``frame + gamma * y / H`` (+ ``dt``)."""
    origins, dirs = rs_rays(camera, frame, dt)
    hits = cast(planes, origins, dirs)
    times = row_times(camera, frame) if dt == 0.0 else row_times(camera, frame) + dt
    return View(shade(planes, hits), hits, hit_points(origins, dirs, hits), times[:, None])


def render_gs(camera: Camera, planes: list[Plane], t: float, points: bool = True) -> View:
    """GS image at time ``t``: all pixels cast from the pose at t (``points=False``: skip the
    world points, for images that need no ground truth; ``View.points`` is then empty)."""
    origins, dirs = gs_rays(camera, t)
    hits = cast(planes, origins, dirs)
    times = np.full((camera.height, 1), float(t))
    pts = hit_points(origins, dirs, hits) if points else np.empty((0, 3), np.float32)
    return View(shade(planes, hits), hits, pts, times)


def undistortion_flow(
    camera: Camera, planes: list[Plane], view: View, t_target: float
) -> tuple[np.ndarray, np.ndarray]:
    """Flow [H, W, 2] (x, y) from each pixel of ``view`` to where its surface point appears in
    the GS image at ``t_target``, and validity [H, W] (point inside that image and not occluded)."""
    h, w = camera.height, camera.width
    xy, z = project(camera, t_target, view.points)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    flow = xy - np.stack([xs, ys], axis=-1)
    valid = _in_image(camera, xy, z) & visible_from(camera, planes, t_target, view.points, view.hits.plane)
    return np.where(valid[..., None], flow, 0.0).astype(np.float32), valid


def pair_flow(camera: Camera, planes: list[Plane], view: View, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """Flow [H, W, 2] float32 (x, y) from each pixel of the RS ``view`` to where its surface point
    appears in RS frame ``frame``, at that frame's own row time (:func:`rs_project`), and validity
    [H, W] bool (row search converged, inside that frame, not occluded there): the exact optical
    flow between two RS frames, what DIS estimates (zero where invalid)."""
    h, w = camera.height, camera.width
    xy, t, ok = rs_project(camera, frame, view.points)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    flow = xy - np.stack([xs, ys], axis=-1)
    valid = ok & _in_image(camera, xy, np.ones(t.shape)) & visible_from(camera, planes, t, view.points, view.hits.plane)
    return np.where(valid[..., None], flow, 0.0).astype(np.float32), valid


def recoverable_mask(camera: Camera, planes: list[Plane], target: View, frame: int) -> np.ndarray:
    """[H, W] bool: the GS target pixel's surface point is seen by RS frame ``frame``
    (projects inside that frame at its own row time and is not occluded there)."""
    xy, t, ok = rs_project(camera, frame, target.points)
    return (
        ok & _in_image(camera, xy, np.ones(t.shape)) & visible_from(camera, planes, t, target.points, target.hits.plane)
    )
