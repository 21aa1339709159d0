"""Classical two-frame rolling-shutter correction: DIS optical flow + constant-velocity warping.

No learned weights. For a pair of top-to-bottom RS frames (prev = frame 0, cur = frame 1):

1. dense optical flow both ways with OpenCV DIS (F01: frame 0 -> 1, F10: frame 1 -> 0;
   :mod:`rsfix.methods.flow.flows`), on a copy downscaled to ``flow_max_side`` for large
   frames; with ``fill_px`` the vectors that fail the forward-backward check are replaced by
   the normalised convolution of the confident ones around them (:mod:`rsfix.methods.flow.fill`);
2. every pixel moves at constant image velocity between its two capture times, which gives
   the forward displacement D_k of each frame to the target time tau (see ``timing``); with
   ``motion="wobble"`` a camera-rotation trajectory fitted to the pair corrects D_k where
   the camera shook within the readout (see ``wobble``);
3. each frame is backward-warped to tau with ``cv2.remap`` through the inverse of D_k, found
   by fixed-point iteration (D_k is smooth, so a few iterations converge;
   :mod:`rsfix.methods.flow.warp`, as is step 4);
4. the two warped frames are fused with weights 1 / (|tau - capture time| + eps), dropping
   pixels whose flows fail a forward-backward check (occlusions, bad matches) or fall outside
   the frame; where both frames fail the check the unchecked blend is kept, and scene that
   lies outside both frames' views is inpainted (cv2.inpaint, Navier-Stokes).

This module holds the method's configuration and its one pipeline, :func:`run_flow_method`;
the pixel-grid helpers are in :mod:`rsfix.methods.flow.geometry`. docs/flow-method.md has the
measurements behind each choice.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Sequence

import cv2
import numpy as np

from rsfix.methods.base import Correction
from rsfix.methods.flow.flows import DIS_MIN_SIDE, PRESETS, PairFlows, dis_for, estimate_flows
from rsfix.methods.flow.geometry import pixel_grid, resize_flow
from rsfix.methods.flow.timing import check_readout, displacement_to_target, target_time
from rsfix.methods.flow.warp import WORK_SCALE, fuse_frames, warp_frames
from rsfix.methods.flow.wobble import WobbleFit, continues, fit_wobble, wobble_extra

MIN_SIZE = 8  # smaller frames carry too little texture for any flow
MOTION_MODELS = ("constant", "wobble", "accel", "jello", "video")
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
            corrector declares a look-ahead of one frame), or ``jello``: one rotation
            trajectory with several vibration frequencies across a window of pairs
            (:mod:`rsfix.methods.flow.jello`; through :class:`FlowCorrector` only, which
            holds the window; a lone pair is corrected as ``wobble``), or ``video``:
            ``jello``'s window trajectory where it vibrates at several frequencies,
            ``wobble``'s pair fit where it vibrates at one, else ``accel`` (through
            :class:`FlowCorrector`; a lone pair is corrected as ``wobble``; the default).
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
        # jello and video fall back to wobble (two-frame inputs, a video's first frames): the same flows.
        motion = {"var_iters": None} if overrides.get("motion", "constant") in ("wobble", "jello", "video") else {}
        return cls(**{**QUALITY_PRESETS[name], **motion, **overrides})

    @property
    def method_name(self) -> str:
        """The CLI's name of this configuration's method: "flow", or the motion model's ("wobble",
        "accel", "jello", "video")."""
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


def motion_extra(cfg: FlowMethodConfig, flows: PairFlows, gamma: float, tau: float) -> list[np.ndarray] | None:
    """The motion model's correction of the constant-velocity displacements of the pair
    ``flows``, or None.

    None for ``constant``, and for ``wobble`` when the fit finds no vibration (the fitted
    smooth rotation alone measured 0.2 dB below constant velocity on 11 smooth training-texture
    pairs, docs/flow-method.md). Otherwise per frame an HxWx2 float32 displacement
    (full-resolution pixels), fitted on the full-resolution flows (:func:`pair_vibration`) and
    evaluated on a coarser grid (:func:`vibration_correction`).
    """
    if cfg.motion not in ("wobble", "jello", "video"):
        return None  # constant velocity; accel needs a third frame (its window gives ``extra``)
    # jello or video without its window (a lone pair): the pair's own fit, as wobble.
    fit = pair_vibration(flows, gamma, cfg.focal_px)
    return vibration_correction(fit, *flows.full(), gamma, tau) if fit.freq else None


def pair_vibration(flows: PairFlows, gamma: float, focal_px: float | None) -> WobbleFit:
    """``wobble``'s fit of one pair (:func:`rsfix.methods.flow.wobble.fit_wobble`) on its
    full-resolution flows and grey frames, points whose flow fails the forward-backward check
    left out."""
    return fit_wobble(*flows.full(), flows.grey, gamma, focal_px, fb=flows.full_fb())


def vibration_goes_on(fit: WobbleFit, after: PairFlows, gamma: float) -> bool:
    """Whether ``fit`` (of the pair (prev, cur)) goes on into the next pair (cur, next), whose
    flows are ``after`` (:func:`rsfix.methods.flow.wobble.continues`)."""
    return continues(fit, *after.full(), gamma, fb=after.full_fb())


def vibration_correction(
    fit: WobbleFit, f01: np.ndarray, f10: np.ndarray, gamma: float, tau: float
) -> list[np.ndarray]:
    """Per frame of the pair the HxWx2 float32 correction (full-resolution pixels) that the
    vibration ``fit`` makes of the constant-velocity displacements to ``tau``; evaluated on the
    coarser :func:`model_grid` (the correction is smooth) and upsampled."""
    h, w = f01.shape[:2]
    grid_size = model_grid(w, h)
    model = wobble_extra(fit, resize_flow(f01, grid_size), resize_flow(f10, grid_size), gamma, tau, w)
    return [resize_flow(e, (w, h)) for e in model]


def model_grid(w: int, h: int, longest: int = MODEL_GRID) -> tuple[int, int]:
    """(width, height) of the grid a rotation model's correction of a w x h frame is evaluated on.

    The correction is a smooth function of the pixel position (a rotation field that
    oscillates along y at a few cycles per frame): a grid of ``longest`` points on the longer
    side (isotropic, so one focal length still describes it) is ample at any frame size.
    ``longest``: that side (default MODEL_GRID).
    """
    scale = min(1.0 / WORK_SCALE, longest / max(w, h))
    return max(1, round(w * scale)), max(1, round(h * scale))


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
        f01, f10 = (f + resize_flow(d, (w, h)) for f, d in zip((f01, f10), fill_delta))
    out = [displacement_to_target(f01, 0, gamma, tau), displacement_to_target(f10, 1, gamma, tau)]
    if extra is not None:
        h, w = f01.shape[:2]
        out = [f + (e if e.shape[:2] == (h, w) else resize_flow(e, (w, h))) for f, e in zip(out, extra)]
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
    grid ``WORK_SCALE`` (:mod:`rsfix.methods.flow.warp`) times coarser than the frames, which
    is 4x cheaper and loses little: DIS itself estimates flow on a coarser grid and RS
    displacements are smooth. Only the colour warps and the blend run at full resolution.

    Args:
        prev, cur: HxWx3 uint8 RGB RS frames (earlier, later), top-to-bottom scan.
        cfg: method knobs.
        dis: a reusable estimator from :func:`rsfix.methods.flow.flows.make_dis` (made from ``cfg`` if None; when
            given, it overrides ``cfg.preset`` and ``cfg.patch_stride``).
        want_flow: also return the full-resolution undistortion flows.
        keep_parts: also return the intermediates (:class:`FlowParts`; implies the flows).
        timings: filled with per-stage milliseconds when given.
        flows: the pair's DIS flows when already computed (:func:`rsfix.methods.flow.flows.estimate_flows` with this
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
    if extra is None and cfg.motion in ("wobble", "jello", "video"):
        # The motion model was fitted and tuned on the raw full-resolution DIS flows.
        extra = motion_extra(cfg, flows, gamma, tau)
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
        grid = pixel_grid(h, w)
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
