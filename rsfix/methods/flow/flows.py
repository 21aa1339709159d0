"""Optical flow of the flow method: OpenCV DIS both ways between two RS frames, and its check.

- :func:`make_dis` / :func:`dis_for`: a DIS estimator at a preset and the config's knobs;
- :func:`estimate_flows`: step 1 of :mod:`rsfix.methods.flow.method` without the
  densification: both frames projected on one colour axis, then F01 and F10 on the frames
  or on a copy downscaled to ``flow_max_side``, returned as a :class:`PairFlows` (what
  :class:`rsfix.methods.flow.corrector.FlowCorrector` caches, so that consecutive windows
  share a pair's flows);
- :func:`refined_dis_flow`: DIS with one residual pass, for row patterns that must not lock to
  whole pixels;
- :func:`fb_error`: the forward-backward error that marks occlusions and mismatches.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from rsfix.methods.flow.geometry import norm, pixel_grid, resize_flow, sample

if TYPE_CHECKING:  # annotations only: the config imports this module's presets
    from rsfix.methods.flow.method import FlowMethodConfig

PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}
DIS_MIN_SIDE = 32  # see dis_flow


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
    pixels = np.concatenate([prev[::8, ::8].reshape(-1, 3), cur[::8, ::8].reshape(-1, 3)]).astype(np.float32)
    cov = np.cov(pixels, rowvar=False)
    axis = np.linalg.eigh(cov)[1][:, -1]
    axis = axis if axis.sum() >= 0 else -axis  # keep bright as bright
    proj = pixels @ axis
    lo, hi = float(proj.min()), float(proj.max())
    scale = 255.0 / max(hi - lo, 1e-6)
    m = (axis * scale).reshape(1, 3).astype(np.float32)
    # cv2.transform: out = m . rgb + offset, saturated to uint8.
    mat = np.concatenate([m, np.array([[-lo * scale]], np.float32)], axis=1)
    return cv2.transform(prev, mat), cv2.transform(cur, mat)


def dis_flow(dis: cv2.DISOpticalFlow, a: np.ndarray, b: np.ndarray) -> np.ndarray:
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


def refined_dis_flow(
    dis: cv2.DISOpticalFlow, a: np.ndarray, b: np.ndarray, residual: cv2.DISOpticalFlow | None = None
) -> np.ndarray:
    """HxWx2 float32 flow (x, y) from HxW uint8 image a to b: DIS, then DIS once more on what it left.

    DIS's sub-pixel estimates lock towards whole pixels: a flow that grows by 1 px down 240
    rows came out 0.85x as steep from 3 px and 1.12x from 3.5 px (the medium preset at 320
    columns; sd 0.13 of the slope over offsets and textures), and such row patterns are what
    a shake's model reads. b is warped back onto a by the first flow (bicubic), DIS measures
    the small residual, where the locking shrinks only what is left, and the two are composed:
    the same slopes within 0.93-1.03 (sd 0.03). ``residual``: the estimator of that second pass
    (None: ``dis``); the "fast" preset gave sd 0.04 at a third of the medium's extra time
    (+4 ms instead of +12 ms a flow at 320x240, AMD EPYC).
    """
    f = dis_flow(dis, a, b)
    grid = pixel_grid(*a.shape)
    back = cv2.remap(b, grid + f, None, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
    r = dis_flow(dis if residual is None else residual, a, back)
    # b(p + f(q)) at q = p + r(p) matches a(p): the composed flow is r(p) + f(p + r(p)).
    return sample(f, grid + r) + r


def fb_error(f_ab: np.ndarray, f_ba: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Forward-backward error |F_ab(p) + F_ba(p + F_ab(p))| [H, W] float32 in pixels."""
    back = sample(f_ba, grid + f_ab)
    return norm(f_ab + back)


def fb_error_exact(f_ab: np.ndarray, f_ba: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """:func:`fb_error` with the length taken in numpy, bit-reproducible from call to call.

    ``cv2.magnitude`` can round the last bit differently from one call to the next on the
    same values (its SIMD path depends on where numpy placed the buffers; seen once torch is
    imported). The hard thresholds of the fusion do not notice, but the densification's
    confidence is a smooth function of the error, and the last bit would reach the flows.
    """
    d = f_ab + sample(f_ba, grid + f_ab)
    dx, dy = d[..., 0], d[..., 1]
    return np.sqrt(dx * dx + dy * dy)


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
        return resize_flow(self.f01, (w, h)), resize_flow(self.f10, (w, h))

    def full(self) -> tuple[np.ndarray, np.ndarray]:
        """Both flows at the frames' resolution (HxWx2 float32, full-resolution pixels); upsampled
        once per pair (the wobble fit and the returned flows both need them)."""
        return self._full

    @functools.cached_property
    def _full_fb(self) -> tuple[np.ndarray, np.ndarray]:
        f01, f10 = self.full()
        grid = pixel_grid(*f01.shape[:2])
        return fb_error(f01, f10, grid), fb_error(f10, f01, grid)

    def full_fb(self) -> tuple[np.ndarray, np.ndarray]:
        """The forward-backward errors (HxW float32, full-resolution pixels) of :meth:`full`'s
        f01 and f10, computed once per pair: ``video`` tests a vibration on the next pair's
        flows before that pair is fitted itself."""
        return self._full_fb

    @functools.cached_property
    def _resized(self) -> dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        return {}

    def resized(self, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Both flows resized to ``size`` = (w, h) (hxwx2 float32, pixels of that grid) and their
        forward-backward errors there (hxw float32: f01's, f10's), computed once per size: a
        video's three-frame windows use each pair up to three times."""
        hit = self._resized.get(size)
        if hit is None:
            f01, f10 = resize_flow(self.f01, size), resize_flow(self.f10, size)
            grid = pixel_grid(size[1], size[0])
            hit = self._resized[size] = (f01, f10, fb_error(f01, f10, grid), fb_error(f10, f01, grid))
        return hit


def estimate_flows(prev: np.ndarray, cur: np.ndarray, cfg: FlowMethodConfig, dis: cv2.DISOpticalFlow) -> PairFlows:
    """DIS flows both ways between two HxWx3 uint8 RGB frames (step 1 of :mod:`rsfix.methods.flow.method`
    without the densification).

    Frames whose longest side exceeds ``cfg.flow_max_side`` are downscaled (area filter) for
    DIS: at 1920x1080 a 1024 px flow scored 0.05-0.25 dB below a full-resolution one for
    0.47x the end-to-end time (docs/flow-method.md, "Quality presets").
    """
    g0, g1 = _gray_pair(prev, cur)
    h, w = g0.shape
    side = max(h, w)
    if cfg.flow_max_side is None or side <= cfg.flow_max_side:
        return PairFlows((g0, g1), dis_flow(dis, g0, g1), dis_flow(dis, g1, g0))
    r = cfg.flow_max_side / side
    size = (max(1, round(w * r)), max(1, round(h * r)))
    a, b = (cv2.resize(g, size, interpolation=cv2.INTER_AREA) for g in (g0, g1))
    return PairFlows((g0, g1), dis_flow(dis, a, b), dis_flow(dis, b, a))
