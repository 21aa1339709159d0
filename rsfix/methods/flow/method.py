"""Classical two-frame rolling-shutter correction: DIS optical flow + constant-velocity warping.

No learned weights. For a pair of top-to-bottom RS frames (prev = frame 0, cur = frame 1):

1. dense optical flow both ways with OpenCV DIS (F01: frame 0 -> 1, F10: frame 1 -> 0), on a
   copy downscaled to ``flow_max_side`` for large frames; with ``fill_px`` the vectors that
   fail the forward-backward check are replaced by the normalised convolution of the
   confident ones around them (:mod:`rsfix.methods.flow.fill`);
2. every pixel moves at constant image velocity between its two capture times, which gives
   the forward displacement D_k of each frame to the target time tau (see ``timing``); with
   ``motion="wobble"`` a camera-rotation trajectory fitted to the pair corrects D_k where
   the camera shook within the readout (see ``wobble``);
3. each frame is backward-warped to tau with ``cv2.remap`` through the inverse of D_k, found
   by fixed-point iteration (D_k is smooth, so a few iterations converge);
4. the two warped frames are fused with weights 1 / (|tau - capture time| + eps), dropping
   pixels whose flows fail a forward-backward check (occlusions, bad matches) or fall outside
   the frame; where both frames fail the check the unchecked blend is kept, and scene that
   lies outside both frames' views is inpainted (cv2.inpaint, Navier-Stokes).

docs/flow-method.md has the measurements behind each choice.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Any, Sequence

import cv2
import numpy as np

from rsfix.methods.base import Correction
from rsfix.methods.flow.fill import fill_pair
from rsfix.methods.flow.timing import check_readout, displacement_to_target, target_time
from rsfix.methods.flow.wobble import fit_wobble, wobble_extra

PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}
INVERT_ITERS = 2
WORK_SCALE = 2  # geometry runs on a grid this many times coarser than the frames
INPAINT_RADIUS = 3
MIN_SIZE = 8  # smaller frames carry too little texture for any flow
DIS_MIN_SIDE = 32  # see _dis_flow
TIME_EPS = 0.05  # frame periods; keeps the weight of a frame captured exactly at tau finite
MOTION_MODELS = ("constant", "wobble", "accel")
MODEL_GRID = 256  # longest side of the grid the wobble correction is evaluated on


@dataclass(frozen=True)
class FlowMethodConfig:
    """Knobs of the flow method.

    Attributes:
        readout: gamma, the readout time as a fraction of the frame period, in [0, 1];
            0 means a global shutter (the method then returns ``cur`` unchanged).
        target: ``first`` (first scanline of ``cur``, SUNet's target) or ``middle``.
        preset: DIS preset, ``ultrafast`` | ``fast`` | ``medium``.
        patch_stride: DIS patch stride in pixels (None: the preset's own; OpenCV's fast uses
            4). 3 with ``fast`` measured +2.2 dB for +30 % flow time (docs/flow-method.md).
        consistency_px: forward-backward flow error (pixels of the grid DIS ran on: the
            frame, or its copy downscaled to ``flow_max_side``) above which a pixel is treated
            as occluded or mismatched and left to the other frame.
        target_frame: 1 (default): the target scanline belongs to ``cur``; 0: to ``prev``
            (how the video pipeline corrects a video's first frame, which has no predecessor).
        motion: ``constant`` (each pixel at constant image velocity between its two
            captures), ``wobble``: a camera-rotation trajectory with one vibration
            frequency, fitted to the pair, corrects the constant-velocity displacements
            (:mod:`rsfix.methods.flow.wobble`; 4-6x slower end to end at 640x480), or
            ``accel``: per-pixel quadratic trajectories through the previous, current and
            next frame (:mod:`rsfix.methods.flow.accel`; a three-frame window, so the
            corrector declares a look-ahead of one frame).
        focal_px: focal length in pixels for ``wobble`` (None: the frame width).
        finest_scale: DIS finest pyramid level (0 = full resolution, 1 = half, ...; None:
            the preset's own, 2 for ``ultrafast``/``fast``, i.e. the flow is estimated on a
            quarter-resolution grid and upsampled). 1 is the ``best`` quality preset.
        var_iters: DIS variational-refinement iterations per level (None: the preset's own,
            0 / 5 / 5). 0 saves ~5 ms of DIS per 640x480 pair (the ``fast`` preset); with
            ``fill_px`` it moved the synthetic sets by +-0.1 dB and the real pairs by -0.4 to
            +2 dB, pair by pair (docs/flow-method.md).
        fill_px: forward-backward error (pixels of the grid DIS ran on) at which a flow vector
            keeps exp(-1) of its weight before unreliable vectors are replaced by the
            confident flow around them (:mod:`rsfix.methods.flow.fill`); None: flows used as
            DIS returns them (the method before quality presets).
        flow_max_side: DIS runs on a copy of the frames downscaled so that their longest side
            is at most this many pixels, and the flows are upsampled (None: full resolution).
            At 1920x1080 a 1024 px flow scored 0.05-0.25 dB below a full-resolution one for
            about half the end-to-end time (docs/flow-method.md).

    ``FlowMethodConfig.quality(name, **overrides)`` builds one of ``QUALITY_PRESETS``
    (``fast``, ``balanced`` = the defaults, ``best``, and ``legacy``: the method as it was
    before these knobs, bit for bit).
    """

    readout: float = 1.0
    target: str = "first"
    preset: str = "fast"
    patch_stride: int | None = 3
    consistency_px: float = 1.0
    target_frame: int = 1
    motion: str = "constant"
    focal_px: float | None = None
    finest_scale: int | None = None
    var_iters: int | None = None
    fill_px: float | None = 2.0
    flow_max_side: int | None = 1024

    def __post_init__(self) -> None:
        check_readout(self.readout)
        target_time(self.target, self.readout, self.target_frame)
        if self.preset not in PRESETS:
            raise ValueError(f"unknown DIS preset {self.preset!r}; choose one of: {', '.join(PRESETS)}")
        if self.patch_stride is not None and (not isinstance(self.patch_stride, int) or self.patch_stride < 1):
            raise ValueError(f"patch_stride must be a positive integer or None, got {self.patch_stride!r}")
        if not self.consistency_px > 0:
            raise ValueError(f"consistency_px must be > 0, got {self.consistency_px!r}")
        if self.motion not in MOTION_MODELS:
            raise ValueError(f"unknown motion model {self.motion!r}; choose one of: {', '.join(MOTION_MODELS)}")
        if self.focal_px is not None and not (np.isfinite(self.focal_px) and self.focal_px > 0):
            raise ValueError(f"focal_px must be a positive number of pixels or None, got {self.focal_px!r}")
        for name in ("finest_scale", "var_iters"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 0):
                raise ValueError(f"{name} must be a non-negative integer or None, got {v!r}")
        if self.fill_px is not None and not (np.isfinite(self.fill_px) and self.fill_px > 0):
            raise ValueError(f"fill_px must be a positive number of pixels or None, got {self.fill_px!r}")
        side = self.flow_max_side
        if side is not None and (not isinstance(side, int) or side < DIS_MIN_SIDE):
            raise ValueError(f"flow_max_side must be an integer >= {DIS_MIN_SIDE} or None, got {side!r}")

    @classmethod
    def quality(cls, name: str, **overrides: Any) -> "FlowMethodConfig":
        """One of ``QUALITY_PRESETS`` (``fast``, ``balanced``, ``best``, ``legacy``), with any field overridden.

        With ``motion="wobble"`` DIS always keeps its own variational refinement (``fast``
        drops it otherwise): the shake fit needs the smoother flows (8 validation vibration
        pairs at 320x240: 35.0 dB without it, 37.3 dB with it; legacy 37.0).
        """
        if name not in QUALITY_PRESETS:
            raise ValueError(f"unknown quality preset {name!r}; choose one of: {', '.join(QUALITY_PRESETS)}")
        motion = {"var_iters": None} if overrides.get("motion", "constant") == "wobble" else {}
        return cls(**{**QUALITY_PRESETS[name], **motion, **overrides})

    @property
    def method_name(self) -> str:
        """The CLI's name of this configuration's method: "flow", or the motion model's ("wobble", "accel")."""
        return "flow" if self.motion == "constant" else self.motion


# Speed/quality presets of the flow estimate (docs/flow-method.md, "Quality presets", has
# their scores and timings). ``balanced`` equals the dataclass defaults; ``legacy`` is the
# method before these knobs existed (DIS fast, stride 3, its own refinement, no densification,
# full-resolution flow), kept so that old results can be reproduced and compared.
QUALITY_PRESETS: dict[str, dict[str, Any]] = {
    "fast": dict(preset="fast", patch_stride=3, finest_scale=None, var_iters=0, fill_px=2.0, flow_max_side=512),
    "balanced": dict(preset="fast", patch_stride=3, finest_scale=None, var_iters=None, fill_px=2.0, flow_max_side=1024),
    "best": dict(preset="fast", patch_stride=3, finest_scale=1, var_iters=None, fill_px=2.0, flow_max_side=1024),
    "legacy": dict(preset="fast", patch_stride=3, finest_scale=None, var_iters=None, fill_px=None, flow_max_side=None),
}


def quality_name(cfg: FlowMethodConfig) -> str:
    """The ``QUALITY_PRESETS`` name whose flow estimate ``cfg`` uses, or ``custom``."""
    knobs = ("preset", "patch_stride", "finest_scale", "var_iters", "fill_px", "flow_max_side")
    for name in QUALITY_PRESETS:
        ref = FlowMethodConfig.quality(name, motion=cfg.motion)
        if all(getattr(ref, k) == getattr(cfg, k) for k in knobs):
            return name
    return "custom"


@dataclass
class Timings:
    """Milliseconds spent per stage of the last call (flow both ways, motion-model fit, warp
    including the flow densification, fuse)."""

    flow_ms: float = 0.0
    motion_ms: float = 0.0
    warp_ms: float = 0.0
    fuse_ms: float = 0.0


def make_dis(
    preset: str, patch_stride: int | None = None, finest_scale: int | None = None, var_iters: int | None = None
) -> cv2.DISOpticalFlow:
    """A DIS optical-flow estimator at one of ``PRESETS``, optionally with another patch stride,
    finest pyramid level or number of variational-refinement iterations (None: the preset's)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown DIS preset {preset!r}; choose one of: {', '.join(PRESETS)}")
    dis = cv2.DISOpticalFlow_create(PRESETS[preset])
    if patch_stride is not None:
        # DIS requires stride <= patch size; clamp so that any preset accepts any stride.
        dis.setPatchStride(min(patch_stride, dis.getPatchSize()))
    if finest_scale is not None:
        dis.setFinestScale(finest_scale)
    if var_iters is not None:
        dis.setVariationalRefinementIterations(var_iters)
    return dis


def dis_for(cfg: FlowMethodConfig) -> cv2.DISOpticalFlow:
    """The DIS estimator ``cfg`` asks for (preset, stride, finest level, refinement iterations)."""
    return make_dis(cfg.preset, cfg.patch_stride, cfg.finest_scale, cfg.var_iters)


def _gray_pair(prev: np.ndarray, cur: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two HxWx3 uint8 RGB frames -> HxW uint8 single-channel images for DIS (same mapping for both).

    DIS sees one channel. Plain luma is blind to isoluminant colour edges (e.g. orange/blue
    stripes), so the frames are projected on their principal colour axis instead (about luma
    for natural images) and stretched to the full 8-bit range.
    """
    sample = np.concatenate([prev[::8, ::8].reshape(-1, 3), cur[::8, ::8].reshape(-1, 3)]).astype(np.float32)
    cov = np.cov(sample, rowvar=False)
    axis = np.linalg.eigh(cov)[1][:, -1]
    axis = axis if axis.sum() >= 0 else -axis  # keep bright as bright
    proj = sample @ axis
    lo, hi = float(proj.min()), float(proj.max())
    scale = 255.0 / max(hi - lo, 1e-6)
    m = (axis * scale).reshape(1, 3).astype(np.float32)
    # cv2.transform: out = m . rgb + offset, saturated to uint8.
    mat = np.concatenate([m, np.array([[-lo * scale]], np.float32)], axis=1)
    return cv2.transform(prev, mat), cv2.transform(cur, mat)


def _dis_flow(dis: cv2.DISOpticalFlow, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """HxWx2 float32 flow (x, y) from HxW uint8 image a to b.

    OpenCV's DIS (ultrafast and fast presets, 4.x/5.x) crashes the process on frames less
    than 32 rows high and wider than about 80 columns, so such frames are padded (border
    replicated) to 32 x 32 first and the flow is cropped back.
    """
    h, w = a.shape
    ph, pw = max(0, DIS_MIN_SIDE - h), max(0, DIS_MIN_SIDE - w)
    if ph == 0 and pw == 0:
        return dis.calc(a, b, None)
    a, b = (cv2.copyMakeBorder(x, 0, ph, 0, pw, cv2.BORDER_REPLICATE) for x in (a, b))
    return np.ascontiguousarray(dis.calc(a, b, None)[:h, :w])


@functools.lru_cache(maxsize=8)
def _grid(h: int, w: int) -> np.ndarray:
    """HxWx2 float32 pixel coordinates (x, y), read-only (cached: a video has one frame size,
    and rebuilding the full-resolution grid cost ~1-2 ms per call at 640x480)."""
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    grid = np.stack([xs, ys], axis=-1)
    grid.setflags(write=False)
    return grid


def _sample(field_: np.ndarray, coords: np.ndarray) -> np.ndarray:
    """Bilinearly sample an HxWxC float32 array at HxWx2 float32 absolute coordinates (x, y).

    Out-of-frame coordinates take the nearest border value.
    """
    return cv2.remap(field_, coords, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _norm(v: np.ndarray) -> np.ndarray:
    """HxW float32 length of the first two channels of an HxWxC array."""
    return cv2.magnitude(np.ascontiguousarray(v[..., 0]), np.ascontiguousarray(v[..., 1]))


def invert_displacement(disp: np.ndarray, grid: np.ndarray, iters: int = INVERT_ITERS) -> tuple[np.ndarray, np.ndarray]:
    """Backward map of a forward displacement by fixed-point iteration.

    Solves m(x) + D(m(x)) = x for the source position m(x) of every target pixel x by
    iterating m <- x - D(m), which converges where D changes by less than one pixel per
    pixel (true of RS displacements away from depth edges: their row-to-row change is about
    the image speed / H, so one or two iterations suffice).

    Args:
        disp: HxWx2 float32 forward displacement D (x, y) in pixels.
        grid: HxWx2 float32 pixel coordinates from :func:`_grid`.
        iters: fixed-point iterations after the first guess m = x - D(x).

    Returns:
        m: HxWx2 float32 source coordinates, and the HxW float32 residual |m + D(m) - x|
        in pixels (large at folds and holes, where no single source pixel lands on x).
    """
    m = grid - disp
    for _ in range(iters):
        m = grid - _sample(disp, m)
    return m, _norm(m + _sample(disp, m) - grid)


def fb_error(f_ab: np.ndarray, f_ba: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Forward-backward error |F_ab(p) + F_ba(p + F_ab(p))| [H, W] float32 in pixels."""
    back = _sample(f_ba, grid + f_ab)
    return _norm(f_ab + back)


def _fb_error_exact(f_ab: np.ndarray, f_ba: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """:func:`fb_error` with the length taken in numpy, bit-reproducible from call to call.

    ``cv2.magnitude`` can round the last bit differently from one call to the next on the
    same values (its SIMD path depends on where numpy placed the buffers; seen once torch is
    imported). The hard thresholds of the fusion do not notice, but the densification's
    confidence is a smooth function of the error, and the last bit would reach the flows.
    """
    d = f_ab + _sample(f_ba, grid + f_ab)
    dx, dy = d[..., 0], d[..., 1]
    return np.sqrt(dx * dx + dy * dy)


def _inside(coords: np.ndarray, h: int, w: int) -> np.ndarray:
    """HxW bool: coordinates that fall within the frame."""
    x, y = coords[..., 0], coords[..., 1]
    return (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)


def _resize_flow(flow: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize an HxWx2 displacement field (pixels) to ``size`` = (w, h), rescaling its values.

    cv2.resize aligns pixel centres, under which a displacement scales by the size ratio
    of its own axis (odd sizes give slightly different x and y ratios).
    """
    h, w = flow.shape[:2]
    out = cv2.resize(flow, size, interpolation=cv2.INTER_LINEAR)
    return out * np.array([size[0] / w, size[1] / h], np.float32)


def _backward_maps(
    f01: np.ndarray,
    f10: np.ndarray,
    gamma: float,
    tau: float,
    consistency_px: float,
    frame_h: int,
    extra: Sequence[np.ndarray] | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """Backward displacements, fusion weights and holes, on the grid of the flows.

    Args:
        f01, f10: hxwx2 float32 optical flows frame 0 -> 1 and 1 -> 0 in pixels of this grid.
        gamma, tau: readout fraction and target time (frame periods).
        consistency_px: forward-backward threshold in pixels of the grid DIS ran on.
        frame_h: height of the grid DIS ran on (to convert the threshold).
        extra: per frame an hxwx2 float32 displacement (pixels of this grid) added to the
            constant-velocity one before inversion, or None.

    Returns:
        back: per frame, hxwx2 float32 backward displacement E (the target pixel x takes
        its colour from x + E(x) in that frame); weight: per frame, hxw float32 fusion
        weight (0 where that frame does not see x or its flow is inconsistent there); and
        hxw uint8 holes, 1 where x lies outside both frames' views.
    """
    h, w = f01.shape[:2]
    grid = _grid(h, w)
    thresh = consistency_px * h / frame_h
    back, weight, loose, inside_any = [], [], [], []
    for k, (f_ab, f_ba) in enumerate(((f01, f10), (f10, f01))):
        disp = displacement_to_target(f_ab, k, gamma, tau)
        if extra is not None:
            disp = disp + extra[k]
        m, resid = invert_displacement(disp, grid)
        inside = _inside(m, h, w)
        ok = (_sample(fb_error(f_ab, f_ba, grid), m) < thresh) & (resid < 0.5 * h / frame_h) & inside
        # A frame row captured close to tau needs little extrapolation: trust it more.
        t_src = k + gamma * np.clip(m[..., 1], 0, h - 1) / h
        wt = 1.0 / (np.abs(tau - t_src) + TIME_EPS)
        back.append(m - grid)
        weight.append(wt * ok)
        loose.append(wt * inside + 1e-6)
        inside_any.append(inside)
    # Where neither frame passes the checks, blend the in-frame samples anyway: a slightly
    # wrong colour is less visible than a hole.
    none = (weight[0] + weight[1]) <= 0
    weight = [np.where(none, lw, wt).astype(np.float32) for wt, lw in zip(weight, loose)]
    holes = ~(inside_any[0] | inside_any[1])
    return back, weight, holes.astype(np.uint8)


def motion_extra(
    cfg: FlowMethodConfig,
    f01: np.ndarray,
    f10: np.ndarray,
    grey: tuple[np.ndarray, np.ndarray],
    gamma: float,
    tau: float,
) -> list[np.ndarray] | None:
    """The motion model's correction of the constant-velocity displacements, or None.

    None for ``constant``, and for ``wobble`` when the fit finds no vibration (the fitted
    smooth rotation alone measured 0.2 dB below constant velocity on 11 smooth training-texture
    pairs, docs/flow-method.md). Otherwise per frame an HxWx2 float32 displacement
    (full-resolution pixels), fitted on the full-resolution flows and evaluated on a coarser
    grid (the correction is smooth).
    """
    if cfg.motion != "wobble":
        return None  # constant velocity; accel needs a third frame (its window gives ``extra``)
    h, w = f01.shape[:2]
    grid = _grid(h, w)
    fit = fit_wobble(f01, f10, grey, gamma, cfg.focal_px, fb=(fb_error(f01, f10, grid), fb_error(f10, f01, grid)))
    if fit.freq == 0.0:
        return None
    # The correction is a smooth function of the pixel position (a rotation field that
    # oscillates along y at a few cycles per frame): a grid of MODEL_GRID points on the longer
    # side (isotropic, so one focal length still describes it) is ample at any frame size.
    scale = min(1.0 / WORK_SCALE, MODEL_GRID / max(w, h))
    grid_size = (max(1, round(w * scale)), max(1, round(h * scale)))
    model = wobble_extra(fit, _resize_flow(f01, grid_size), _resize_flow(f10, grid_size), gamma, tau, w)
    return [_resize_flow(e, (w, h)) for e in model]


def warp_frames(
    prev: np.ndarray,
    cur: np.ndarray,
    f01: np.ndarray,
    f10: np.ndarray,
    gamma: float,
    tau: float,
    consistency_px: float,
    extra: Sequence[np.ndarray] | None = None,
    fill_per_row: float | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray, list[np.ndarray], list[np.ndarray] | None]:
    """Warp both frames to tau (step 3 of the module docstring).

    Args:
        prev, cur: HxWx3 uint8 RGB RS frames; f01, f10: hxwx2 float32 DIS flows between them,
            on the frames' grid or a coarser one (pixels of their own grid).
        gamma, tau: readout fraction and target time (frame periods).
        consistency_px: forward-backward threshold in pixels of the flows' grid.
        extra: per frame an hxwx2 float32 forward displacement added to the constant-velocity
            model's (the motion model's correction), on any grid of the frame's aspect, in
            pixels of that grid (the full-resolution frame's, or the work grid's), or None.
        fill_per_row: the densification's error scale (``fill_px``) divided by the height of
            the grid DIS ran on (so that it converts to any grid), or None: no densification.

    Returns:
        per frame the HxWx4 uint8 RGBA warped frame, the hxw float32 fusion weights and the
        hxw uint8 holes on the work grid (see :func:`_backward_maps`), per frame the HxWx2
        float32 absolute source coordinates (x, y) of the backward warp, and per flow the
        work-grid change the densification made (None without it).
    """
    h, w = cur.shape[:2]
    # The work grid is WORK_SCALE times coarser than the grid DIS ran on (the frame, or its
    # copy downscaled to flow_max_side): the flow carries no finer detail than that grid.
    fh, fw = f01.shape[:2]
    work = (max(1, round(fw / WORK_SCALE)), max(1, round(fh / WORK_SCALE)))
    extra_work = None if extra is None else [_resize_flow(e, work) for e in extra]
    g01, g10 = _resize_flow(f01, work), _resize_flow(f10, work)
    fill_delta = None
    if fill_per_row is not None:
        # Densify on the work grid (the geometry's own resolution; 4x cheaper than full size).
        grid_w = _grid(work[1], work[0])
        fb01, fb10 = _fb_error_exact(g01, g10, grid_w), _fb_error_exact(g10, g01, grid_w)
        n01, n10 = fill_pair(g01, g10, fb01, fb10, fill_per_row * work[1])
        fill_delta = [n01 - g01, n10 - g10]
        g01, g10 = n01, n10
    back, weight, holes = _backward_maps(g01, g10, gamma, tau, consistency_px, fh, extra_work)
    grid = _grid(h, w)
    warped, coords = [], []
    for frame, b in zip((prev, cur), back):
        # uint8 RGBA: cv2.remap's 4-channel path is the fastest; rounding the interpolated
        # colours to 8 bits costs far less than the method's own error.
        rgba = cv2.cvtColor(frame, cv2.COLOR_RGB2RGBA)
        coords.append(_upsample_coords(b, grid))
        warped.append(_sample(rgba, coords[-1]))
    return warped, weight, holes, coords, fill_delta


def _upsample_coords(back: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """HxWx2 float32 absolute source coordinates ``grid + upsampled back`` from an hxwx2
    backward displacement on a coarser grid (values in pixels of that grid).

    Same values as ``grid + _resize_flow(back, (W, H))``; when both axes scale alike (any
    frame whose work grid keeps its aspect ratio) one ``cv2.scaleAdd`` pass replaces numpy's
    multiply and add (half the time of the full-resolution map at 640x480). With a
    power-of-two ratio (640x480 -> 320x240) the product is exact, so the two paths agree
    bit for bit.
    """
    h, w = grid.shape[:2]
    bh, bw = back.shape[:2]
    if w * bh != h * bw:
        return grid + _resize_flow(back, (w, h))
    up = cv2.resize(back, (w, h), interpolation=cv2.INTER_LINEAR)
    return cv2.scaleAdd(up, w / bw, grid)


def fuse_frames(
    warped: list[np.ndarray], weight: list[np.ndarray], holes: np.ndarray
) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """Blend the two HxWx4 uint8 warped frames and inpaint the holes (step 4).

    Returns the HxWx3 uint8 RGB image, the two HxW float32 full-resolution weights and the
    HxW uint8 full-resolution holes.
    """
    h, w = warped[0].shape[:2]
    w0, w1 = (cv2.resize(wt, (w, h), interpolation=cv2.INTER_LINEAR) for wt in weight)
    blended = cv2.blendLinear(warped[0], warped[1], w0, w1)  # (w0*a + w1*b) / (w0 + w1)
    image = cv2.cvtColor(blended, cv2.COLOR_RGBA2RGB)
    holes = cv2.resize(holes, (w, h), interpolation=cv2.INTER_NEAREST)
    if holes.any():
        # Scene neither frame saw (beyond the frame edges): Navier-Stokes inpainting beats
        # stretching the border pixels (+1.3 dB unmasked PSNR at gamma 1, docs/flow-method.md).
        image = cv2.inpaint(image, holes, INPAINT_RADIUS, cv2.INPAINT_NS)
    return image, [w0, w1], holes


@dataclass
class FlowParts:
    """The flow method's intermediate products for one pair (what ``rsfix.methods.hybrid`` refines).

    Attributes:
        image: HxWx3 float32 RGB [0, 1], exactly the uint8 result times 1/255.
        warped: per frame (prev, cur), HxWx3 float32 RGB [0, 1] backward-warped to the target time.
        weights: per frame, HxW float32 fusion weights (>= 0; the blend is w0 a + w1 b / (w0 + w1)).
        coords: per frame, HxWx2 float32 absolute source coordinates (x, y) in that RS frame of
            each target pixel (pixel centres at integers), i.e. the backward warp map.
        holes: HxW bool, target pixels neither frame sees (inpainted in ``image``).
        flow_prev, flow_cur: HxWx2 float32 undistortion flows (RS pixel p goes to p + flow(p)).
    """

    image: np.ndarray
    warped: list[np.ndarray]
    weights: list[np.ndarray]
    coords: list[np.ndarray]
    holes: np.ndarray
    flow_prev: np.ndarray
    flow_cur: np.ndarray


@dataclass
class FlowResult:
    """One pair corrected by :func:`run_flow_method`.

    Attributes:
        image: HxWx3 uint8 RGB at the target time.
        flow_prev, flow_cur: HxWx2 float32 undistortion flows of prev and cur (pixel p goes
            to p + flow(p) in ``image``), or None unless asked for.
        parts: the intermediates (:class:`FlowParts`), or None unless asked for.
    """

    image: np.ndarray
    flow_prev: np.ndarray | None = None
    flow_cur: np.ndarray | None = None
    parts: FlowParts | None = None


@dataclass
class PairFlows:
    """DIS flows of one pair, on the grid DIS ran on (the frame, or a copy downscaled to
    ``flow_max_side``).

    Attributes:
        grey: the two HxW uint8 full-resolution single-channel frames (:func:`_gray_pair`).
        f01, f10: hxwx2 float32 flows frame 0 -> 1 and 1 -> 0, in pixels of their own grid.
    """

    grey: tuple[np.ndarray, np.ndarray]
    f01: np.ndarray
    f10: np.ndarray

    @functools.cached_property
    def _full(self) -> tuple[np.ndarray, np.ndarray]:
        h, w = self.grey[0].shape
        if self.f01.shape[:2] == (h, w):
            return self.f01, self.f10
        return _resize_flow(self.f01, (w, h)), _resize_flow(self.f10, (w, h))

    def full(self) -> tuple[np.ndarray, np.ndarray]:
        """Both flows at the frames' resolution (HxWx2 float32, full-resolution pixels); upsampled
        once per pair (the wobble fit and the returned flows both need them)."""
        return self._full


def estimate_flows(prev: np.ndarray, cur: np.ndarray, cfg: FlowMethodConfig, dis: cv2.DISOpticalFlow) -> PairFlows:
    """Step 1 without the densification: DIS flows both ways between two HxWx3 uint8 RGB frames.

    Frames whose longest side exceeds ``cfg.flow_max_side`` are downscaled (area filter) for
    DIS: at 1920x1080 a 1024 px flow scored 0.05-0.25 dB below a full-resolution one for
    0.47x the end-to-end time (docs/flow-method.md, "Quality presets").
    """
    g0, g1 = _gray_pair(prev, cur)
    h, w = g0.shape
    side = max(h, w)
    if cfg.flow_max_side is None or side <= cfg.flow_max_side:
        return PairFlows((g0, g1), _dis_flow(dis, g0, g1), _dis_flow(dis, g1, g0))
    r = cfg.flow_max_side / side
    size = (max(1, round(w * r)), max(1, round(h * r)))
    a, b = (cv2.resize(g, size, interpolation=cv2.INTER_AREA) for g in (g0, g1))
    return PairFlows((g0, g1), _dis_flow(dis, a, b), _dis_flow(dis, b, a))


def undistortion_flows(
    flows: PairFlows,
    fill_delta: Sequence[np.ndarray] | None,
    extra: Sequence[np.ndarray] | None,
    gamma: float,
    tau: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The HxWx2 float32 undistortion flows of prev and cur the warp used: the full-resolution
    DIS flows (plus the densification's change, upsampled from the work grid) through the
    constant-velocity model, plus the motion model's ``extra``."""
    f01, f10 = flows.full()
    if fill_delta is not None:
        h, w = f01.shape[:2]
        f01, f10 = (f + _resize_flow(d, (w, h)) for f, d in zip((f01, f10), fill_delta))
    out = [displacement_to_target(f01, 0, gamma, tau), displacement_to_target(f10, 1, gamma, tau)]
    if extra is not None:
        h, w = f01.shape[:2]
        out = [f + (e if e.shape[:2] == (h, w) else _resize_flow(e, (w, h))) for f, e in zip(out, extra)]
    return out[0], out[1]


def run_flow_method(
    prev: np.ndarray,
    cur: np.ndarray,
    cfg: FlowMethodConfig = FlowMethodConfig(),
    dis: cv2.DISOpticalFlow | None = None,
    *,
    want_flow: bool = True,
    keep_parts: bool = False,
    timings: Timings | None = None,
    flows: PairFlows | None = None,
    extra: Sequence[np.ndarray] | None = None,
) -> FlowResult:
    """Correct one RS pair with the flow method: the one pipeline of the module docstring.

    The geometry (displacements, their inversion, consistency and weights) is computed on a
    grid ``WORK_SCALE`` times coarser than the frames, which is 4x cheaper and loses little:
    DIS itself estimates flow on a coarser grid and RS displacements are smooth. Only the
    colour warps and the blend run at full resolution.

    Args:
        prev, cur: HxWx3 uint8 RGB RS frames (earlier, later), top-to-bottom scan.
        cfg: method knobs.
        dis: a reusable estimator from :func:`make_dis` (made from ``cfg`` if None; when
            given, it overrides ``cfg.preset`` and ``cfg.patch_stride``).
        want_flow: also return the full-resolution undistortion flows.
        keep_parts: also return the intermediates (:class:`FlowParts`; implies the flows).
        timings: filled with per-stage milliseconds when given.
        flows: the pair's DIS flows when already computed (:func:`estimate_flows` with this
            ``cfg``; a video shares them between consecutive windows).
        extra: per frame an hxwx2 float32 displacement added to the constant-velocity one
            instead of ``cfg.motion``'s own (how ``accel`` passes what the next frame tells),
            on any grid of the frame's aspect in pixels of that grid; None: ``cfg.motion``'s.

    Raises ValueError (one line) for frames that are not HxWx3 uint8 of one size >= 8x8.
    """
    _check_frames(prev, cur)
    h, w = cur.shape[:2]
    gamma = check_readout(cfg.readout)
    tau = target_time(cfg.target, gamma, cfg.target_frame)
    want_flow = want_flow or keep_parts
    if gamma == 0.0:
        # Global shutter: each frame already is the frame at its own time; nothing moves.
        return _global_shutter(prev, cur, cfg.target_frame, want_flow, keep_parts)
    dis = dis_for(cfg) if dis is None else dis
    t0 = time.perf_counter()
    flows = estimate_flows(prev, cur, cfg, dis) if flows is None else flows
    t_flow = time.perf_counter()
    if extra is None and cfg.motion == "wobble":
        # The motion model was fitted and tuned on the raw full-resolution DIS flows.
        extra = motion_extra(cfg, *flows.full(), flows.grey, gamma, tau)
    t1 = time.perf_counter()
    # fill_px is in pixels of the grid DIS ran on; warp_frames rescales it to its work grid.
    fill_per_row = None if cfg.fill_px is None else cfg.fill_px / flows.f01.shape[0]
    warped, weight, holes, coords, fill_delta = warp_frames(
        prev, cur, flows.f01, flows.f10, gamma, tau, cfg.consistency_px, extra, fill_per_row
    )
    t2 = time.perf_counter()
    image, weights, holes = fuse_frames(warped, weight, holes)
    t3 = time.perf_counter()
    if timings is not None:
        timings.flow_ms, timings.motion_ms = (t_flow - t0) * 1e3, (t1 - t_flow) * 1e3
        timings.warp_ms, timings.fuse_ms = (t2 - t1) * 1e3, (t3 - t2) * 1e3
    if not want_flow:
        return FlowResult(image)
    flow_prev, flow_cur = undistortion_flows(flows, fill_delta, extra, gamma, tau)
    parts = None
    if keep_parts:
        parts = FlowParts(
            image=_to_float(image),
            warped=[_to_float(x[..., :3]) for x in warped],
            weights=weights,
            coords=coords,
            holes=holes.astype(bool),
            flow_prev=flow_prev,
            flow_cur=flow_cur,
        )
    return FlowResult(image, flow_prev, flow_cur, parts)


def _to_float(image: np.ndarray) -> np.ndarray:
    """HxWxC uint8 -> float32 in [0, 1] (times 1/255, the one conversion everything uses)."""
    return image.astype(np.float32) * np.float32(1.0 / 255.0)


def _global_shutter(
    prev: np.ndarray, cur: np.ndarray, target_frame: int, want_flow: bool, keep_parts: bool
) -> FlowResult:
    """Readout 0: the target frame as it is, zero flows, and parts that say so."""
    h, w = cur.shape[:2]
    image = (cur if target_frame == 1 else prev).copy()
    if not want_flow:
        return FlowResult(image)
    zeros = np.zeros((h, w, 2), np.float32)
    parts = None
    if keep_parts:
        grid = _grid(h, w)
        one = np.ones((h, w), np.float32)
        parts = FlowParts(
            _to_float(image),
            [_to_float(f) for f in (prev, cur)],
            [one * (target_frame == 0), one * (target_frame == 1)],
            [grid.copy(), grid.copy()],
            np.zeros((h, w), bool),
            zeros,
            zeros.copy(),
        )
    return FlowResult(image, zeros, zeros.copy(), parts)


def correct_pair_flow(
    prev: np.ndarray,
    cur: np.ndarray,
    cfg: FlowMethodConfig = FlowMethodConfig(),
    dis: cv2.DISOpticalFlow | None = None,
    want_flow: bool = True,
) -> Correction:
    """Correct one RS pair (HxWx3 uint8 RGB, top-to-bottom) -> Correction with a uint8 RGB image.

    The flows (HxWx2 float32 undistortion flows of prev and cur) are None unless ``want_flow``.
    """
    r = run_flow_method(prev, cur, cfg, dis, want_flow=want_flow)
    return Correction(image=r.image, flow_prev=r.flow_prev, flow_cur=r.flow_cur)


def _check_frames(prev: np.ndarray, cur: np.ndarray) -> None:
    """Raise ValueError unless prev and cur are HxWx3 uint8 arrays of one size (H, W >= 2)."""
    for name, f in (("prev", prev), ("cur", cur)):
        if not isinstance(f, np.ndarray) or f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
            raise ValueError(
                (
                    f"{name} must be an HxWx3 uint8 RGB array, got {getattr(f, 'shape', None)} "
                    f"{getattr(f, 'dtype', type(f).__name__)}"
                )
            )
    if prev.shape != cur.shape:
        raise ValueError(f"prev {prev.shape} and cur {cur.shape} differ in size")
    if min(cur.shape[:2]) < MIN_SIZE:
        raise ValueError(
            f"frames of {cur.shape[1]}x{cur.shape[0]} are too small for optical flow (at least {MIN_SIZE}x{MIN_SIZE})"
        )
