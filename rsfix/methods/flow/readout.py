"""Estimate a video's rolling-shutter readout time from its own footage (``--readout auto``).

Timing (as in :mod:`rsfix.methods.flow.timing`): row y of frame k (H rows, top to bottom) is
read at ``t = k + gamma * y / H`` frame periods; gamma in [0, 1] is the readout time. This
module estimates gamma from a short run of consecutive frames, or says it cannot.

What the footage says about gamma
---------------------------------
Write the camera's image-space trajectory per rotation axis as S(t). The flow of a row band
at height u = y / H between frames k and k + 1 is, to first order, the increment

    D_k(u) = S(k + 1 + gamma u') - S(k + gamma u),        u' = u + dy / H (the matched row),

so the bands of one pair sample the trajectory at times spread over gamma of a frame period.
How D changes along the rows is tied to how it changes from pair to pair: for a smooth motion
D_k(u) ~ S'(k + 1/2 + gamma u), whose row derivative is gamma times its pair derivative.
Consequences that shape the design (checked on the simulator, docs in benchmarks/readout.py):

* A constant velocity (steady pan) gives the same D for every row and pair whatever gamma:
  nothing to measure. A single pair cannot separate gamma from the shake's frequency either
  (D(u) of one pair is fitted by any gamma with a rescaled frequency), so at least a few pairs
  are needed; the estimate comes from acceleration and shake that change from pair to pair.
* A sinusoidal shake of f cycles per frame and readout gamma gives exactly the same video as
  f + m cycles and readout gamma f / (f + m) (m an integer; the frames sample the shake once
  per period, the rows pin f * gamma). A single-frequency shake is therefore ambiguous in
  principle; several axes shaking at different frequencies, or acceleration, lift it. The
  estimator resolves what stays ambiguous by preferring the lowest-frequency explanation
  (the largest gamma) and frequencies up to ``MAX_FREQ`` cycles per frame.
* A flexible trajectory model fits measurement noise more easily at some gammas than at
  others (a spline explains smooth row patterns of noise best at gamma = 1, high-frequency
  sinusoids explain frame-to-frame noise best at small gamma), which biases any fit-quality
  criterion on noise-only footage. The model is therefore kept small and of the same size
  for every gamma (a cubic polynomial and ``N_SINES`` sinusoids per axis), frequencies too
  close to whole cycles per frame (invisible in frame-to-frame flow, where they act as free
  row-pattern terms) are excluded, and the decision uses a paired test across blocks of
  pairs rather than absolute costs.

Algorithm (``estimate_readout``, ``estimate_from_observations``)
-----------------------------------------------------------------
1. Frames are projected on their principal colour axis and downscaled to at most
   ``WORK_WIDTH`` columns (a whole-file pass, :mod:`rsfix.pipeline.readout_pass`, decodes
   stretched luma at that size instead). DIS optical flow (``medium`` preset) both ways per
   consecutive pair; the backward flow only serves a forward-backward check, and flat areas
   (:func:`texture_mask`: sky, blank walls, where DIS interpolates) are dropped.
2. Per pair, the forward flow of each of ``~20`` row bands is fitted robustly (Cauchy IRLS,
   pixels failing the check or leaving the frame dropped) with a small camera rotation
   (pitch, yaw, roll; pinhole, focal = frame width unless told): one 3-vector increment per
   band, its row time and its matched row. Foreground objects and independent motion are
   outliers of this fit; what is left of parallax behaves as measurement noise.
3. The pairs are cut into windows of ``WINDOW_PAIRS`` (:func:`windows`; a pair whose flow
   failed, a scene cut, ends a run). Windows that shake less than ``SHAKE_PX`` (or a fifth of
   the shakiest window) are left out: a steady opening neither hides a shaky middle nor
   dilutes it. For every candidate gamma on a grid, per window and axis, the increments are
   fitted with S(t) = cubic polynomial + greedy choice of ``N_SINES`` sinusoids (frequency
   scanned over ``FREQS``, up to ``MAX_FREQ`` = 4 cycles per frame, 120 Hz at 30 fps), then
   refined by IRLS. The cost of a pair is its robust (Cauchy) residual in noise units.
4. A candidate is *excluded* when its cost exceeds the best one's significantly: paired
   t-test over blocks of ``BLOCK`` consecutive pairs, t > ``T_CRIT``. The runs of candidates
   that are not excluded and hold a local minimum are the answers: one narrow run is the
   value and its interval; one run wider than ``MAX_WIDTH`` means "cannot tell" (value None,
   with a one-line reason) unless the profile rules some readout out by ``STRONG_T``: then a
   strong shake's best fit is the value, approximate, with the wide run as its interval
   (multi-frequency vibration of a few tenths of a work pixel, e.g. a drone's), unless that
   best fit lies below ``LOW_ALIASES`` (below). Several runs are aliases (``alternatives``
   lists them, the interval spans them). They are exact only where the axes that shake share
   one frequency (:func:`one_frequency`): value None, and a correction takes the largest
   (``pick``). Where the axes shake at different frequencies the
   aliases are not exact: one that fits better than all others by ``ALIAS_T`` is the value
   (approximate), else the correction takes the largest of the near-ties. Runs that all lie
   below ``LOW_ALIASES`` are no answer ("cannot tell", interval 0.01-1.00): near 0 a frequency
   and the next whole cycle give nearly the same columns. Nor is a single clearly best alias, a
   strong shake's best fit, or one wide run, below it. The grid starts at 0.01: at exactly 0
   the model makes no row pattern at all.

5. When the shake fit cannot tell (no shake, an interval wider than ``SHAKE_SETTLES``, or
   aliases), smooth motion gets its turn: :mod:`rsfix.methods.flow.smooth_readout` fits a
   rotation trajectory to the second differences of the same flows (fwd + back per point of
   each frame with both neighbours), where parallax cancels. Its answer, if informative, is
   the value, flagged ``approximate`` (its interval is wider): without aliases only if it lies
   inside what the shake fit left open; with aliases it picks the one alias inside its interval
   and within ``ALIAS_AGREES`` of its value (the value is that alias, the interval smooth
   motion's own: on smooth motion the aliases can be tremor's, not the readout's).
   Where the second differences cannot tell although they show an acceleration (a window
   passed their signal gate), points tracked along the same flows
   (:mod:`rsfix.methods.flow.track_readout`) are fitted instead: their first differences carry
   the row slope itself (gamma times the acceleration), with parallax taken up per track.
   Their answer is approximate too. With aliases that no smooth value picks, a tracks' value
   more than ``ALIAS_AGREES`` from every alias, with an interval bounded on both sides, is the
   answer (the aliases were tremor's).
   Where neither can tell and the view expands (a forward drive, ``DRIVE_EXPANSION_PX``), the
   answer stays "cannot tell", but the second differences' best fit is the ``pick`` a
   correction uses instead of the fallback: a guess, nearer the truth than the fallback on
   average on the simulator's cars (:func:`_drive_guess`).

Cost: 32 frames of 640x480 take about 1 s for steps 1-2 on one core (AMD EPYC, 2 cores);
steps 3-4 about 1.2 s per window of shake (30 pairs); step 5 about 1 s per 30 frames, and the
point tracks, where they run, 2-7 s per window of 32 frames (at most 2 windows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import cv2
import numpy as np

from rsfix.methods.flow.flows import dis_flow, make_dis
from rsfix.methods.flow.smooth_readout import (
    DRIVE_EXPANSION_PX,
    SecondDifferences,
    SmoothEstimate,
    _jacobian,
    best_fit,
    consistent,
    estimate_smooth,
    expansion_px,
    frame_cells,
    t_stats,
)
from rsfix.methods.flow.track_readout import TrackBuilder, Tracks, estimate_tracks

WORK_WIDTH = 320  # columns the flows are computed on (frames are downscaled to it)
DIS_PRESET = "medium"  # measured: half the band error of "fast" (row patterns 3 % vs 7 % too weak)
GRID_STEP = 4  # pixels between sampled flow points on the work grid
BAND_ROWS = 3  # grid rows per band (12 work pixels: 20 bands at 240 rows)
CAUCHY_PX = 1.0  # Cauchy scale of the per-band rotation fit, work pixels
FB_PX = 1.0  # forward-backward error above which a flow point is dropped, work pixels
MIN_TEXTURE = 5e-5  # cornerMinEigenVal (5x5 block, 3x3 Sobel, 8-bit frames) below which a point counts as flat
MIN_BAND_WEIGHT = 0.05  # bands with fewer textured inliers (share of their points) are dropped

MAX_FREQ = 4.0  # highest shake frequency modelled, cycles per frame period (120 Hz at 30 fps)
MIN_FREQ = 0.04
FREQ_STEP = 0.02
MIN_GAIN = 0.3  # frequencies whose frame-to-frame gain 2 |sin(pi f)| is lower are excluded
FREQS = np.arange(MIN_FREQ, MAX_FREQ + 1e-9, FREQ_STEP)  # frequency grid, cycles per frame period
N_SINES = 3  # sinusoids per axis and window
WINDOW_PAIRS = 30  # pairs per separately fitted window
MAX_FIT_WINDOWS = 2  # windows fitted at most (the shakiest)
MIN_PAIR_SHARE = 0.3  # a pair with fewer usable bands (a cut, a flow failure) splits the windows
IRLS_ITERS = 2
CAUCHY_NOISE = 2.0  # Cauchy scale of the trajectory residuals, in noise standard deviations

REFINE_STEP = 0.01
# Coarse grid of candidate readouts; minima are refined to REFINE_STEP. It starts at REFINE_STEP, not 0: at
# exactly 0 every row of a frame shares one time, the model makes no row pattern at all, and its robust cost
# is not comparable with the rest (measured: a realistic walk at 0.705 whose yaw the model misfits costs 332
# at 0 against 456-464 at every readout from 0.001 to 1, a confident "0.00"). A global-shutter camera reads 0.01.
GAMMAS = np.round(np.concatenate([[REFINE_STEP], np.arange(0.05, 1.0 + 1e-9, 0.05)]), 4)
BLOCK = 3  # consecutive pairs per block of the paired test
T_CRIT = 3.0
MAX_WIDTH = 0.12  # widest interval still reported as a value
MIN_PAIRS = 6
ALIAS_AGREES = 0.1  # an alias this close to the smooth-motion value is the one it picks
SHAKE_SETTLES = 0.3  # a shake fit this sure (interval width) is not second-guessed by the smooth-motion fit
SHAKE_PX = 0.1  # detrended frame-to-frame motion (work pixels, RMS) below which the motion counts as smooth
# A profile that excludes some readout this strongly (t against the best) holds a shake whose best fit stands
# out even where the run of readouts not excluded is wider than MAX_WIDTH: multi-frequency vibration of a few
# tenths of a work pixel (drones: the best fit within 0.055 on all 10 such clips looked at, docs/flow-method.md).
STRONG_T = 6.0
# Aliases are exact only for one frequency shared by the axes that shake (those whose leading sinusoid takes
# at least SHAKE_SHARE of their residual energy, frequencies within SAME_FREQ). Where the axes shake at several
# frequencies, an alias that fits better than every other by at least ALIAS_T is the value; of near-ties, the
# correction takes the slowest shake, as for one frequency (docs/flow-method.md, "Faint shakes and aliases").
ALIAS_T = 1.5
SHAKE_SHARE = 0.2
LOW_ALIASES = 0.15  # aliases all below this readout are not an answer (see _from_shake)
SAME_FREQ = 0.05  # cycles per frame period (also jello's: the greedy step can split one frequency in two)


@dataclass(frozen=True)
class ReadoutEstimate:
    """The outcome of :func:`estimate_readout`.

    Attributes:
        value: the readout gamma in [0, 1] (fraction of the frame period), or None when the
            footage cannot tell it.
        interval: (lo, hi), the readouts that fit about as well as ``value`` (the run of
            candidates the paired test does not exclude around it); (0, 1) when nothing is known.
        reason: one human-readable line (why None, or what the value rests on).
        alternatives: the readouts a shake fits with different frequencies (its aliases; exact
            for one frequency shared by the axes that shake), where there are several.
        n_pairs: frame pairs used.
        profile: [G, 2] float64 (candidate gamma, t statistic against the best) for diagnostics.
        approximate: the value comes from smooth motion (:mod:`rsfix.methods.flow.smooth_readout`
            or :mod:`rsfix.methods.flow.track_readout`), or from a shake whose best fit stands out of
            a wide run of readouts (``STRONG_T``) or of its aliases (``ALIAS_T``); its interval is
            wider than a clear shake gives.
        pick: where ``value`` is None, what a correction uses instead of the fallback, if anything:
            of ``alternatives``, the largest (the slowest shake), or where the axes shake at several
            frequencies the largest of those that fit within ``ALIAS_T`` of the best; without
            alternatives, a forward drive's best fit (a guess, :func:`_drive_guess`).
    """

    value: float | None
    interval: tuple[float, float]
    reason: str
    alternatives: tuple[float, ...] = ()
    n_pairs: int = 0
    profile: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    approximate: bool = False
    pick: float | None = None


@dataclass
class BandObservations:
    """Per-band rotation increments of consecutive frame pairs (forward direction).

    Attributes:
        delta: [P, B, 3] float64 rotation increment (pitch, yaw, roll), rad, from frame k to
            k + 1, fitted to band b of pair k.
        y_own: [P, B] band centre row in frame k, as a fraction of the height.
        y_other: [P, B] the row the band lands on in frame k + 1 (fraction of the height).
        weight: [P, B] inlier share of the band's points in [0, 1] (0: band unusable).
        height: rows of the work frames.
        focal: focal length used by the band fits, work pixels.
        second: per-cell second differences of the same flows, for smooth motion
            (:mod:`rsfix.methods.flow.smooth_readout`); None when not computed.
        tracks: point tracks along the same flows, for smooth motion
            (:mod:`rsfix.methods.flow.track_readout`); None when not computed.
    """

    delta: np.ndarray
    y_own: np.ndarray
    y_other: np.ndarray
    weight: np.ndarray
    height: int
    focal: float
    second: SecondDifferences | None = None
    tracks: Tracks | None = None


def _work_frames(frames: Sequence[np.ndarray], width: int) -> list[np.ndarray]:
    """HxWx3 uint8 RGB frames -> single-channel uint8 work frames of at most ``width`` columns.

    One principal-colour projection for all frames (as ``flows._gray_pair`` does per pair:
    plain luma misses isoluminant edges), stretched to 8 bits, then INTER_AREA downscaling.
    """
    picks = frames[:: max(1, len(frames) // 8)]
    sample = np.concatenate([f[::16, ::16].reshape(-1, 3) for f in picks]).astype(np.float32)
    axis = np.linalg.eigh(np.cov(sample, rowvar=False))[1][:, -1]
    axis = axis if axis.sum() >= 0 else -axis
    proj = sample @ axis
    lo, hi = float(np.percentile(proj, 0.5)), float(np.percentile(proj, 99.5))
    scale = 255.0 / max(hi - lo, 1e-6)
    mat = np.concatenate([(axis * scale).reshape(1, 3), np.array([[-lo * scale]])], axis=1).astype(np.float32)
    h, w = frames[0].shape[:2]
    s = min(1.0, width / w)
    size = (max(32, round(w * s)), max(32, round(h * s)))
    out = []
    for f in frames:
        g = cv2.transform(np.ascontiguousarray(f), mat)
        out.append(cv2.resize(g, size, interpolation=cv2.INTER_AREA) if size != (w, h) else g)
    return out


def texture_mask(grey: np.ndarray) -> np.ndarray:
    """[h, w] bool: where a uint8 work frame has texture that optical flow can lock on to.

    The smallest eigenvalue of the local structure tensor (cv2.cornerMinEigenVal, 5x5) above
    MIN_TEXTURE: DIS fills flat areas (sky, blank walls) by smooth interpolation that passes
    the forward-backward check and is wrong, so those points are dropped outright.
    """
    return cv2.cornerMinEigenVal(grey, 5, 3) > MIN_TEXTURE


def band_rotations(
    flow: np.ndarray, back: np.ndarray, focal: float, textured: np.ndarray | None = None
) -> tuple[np.ndarray, ...]:
    """Robust small-rotation fit of each row band of one forward flow field.

    A camera rotating by a small vector (dx, dy, dz) (pitch, yaw, roll; rad) moves the pixel at
    normalised coordinates (x, y) = ((px - cx) / f, (py - cy) / f) by

        u / f = dx x y - dy (1 + x^2) + dz y,     v / f = dx (1 + y^2) - dy x y - dz x,

    linear in the rotation, so each band is a 3-parameter weighted least-squares problem,
    solved for all bands at once with Cauchy IRLS weights (foreground and moving objects get
    small weights). Points that fail the forward-backward check or leave the frame are dropped.

    Args:
        flow, back: hxwx2 float32 forward flow (frame k -> k + 1) and backward flow, work pixels.
        focal: focal length in work pixels.

    Returns:
        delta [B, 3] float64 (rad), band centre row [B] (work pixels), inlier-weighted mean
        vertical flow [B] (pixels) and inlier share [B] in [0, 1].
    """
    h, w = flow.shape[:2]
    ys = np.arange(GRID_STEP // 2, h, GRID_STEP)
    xs = np.arange(GRID_STEP // 2, w, GRID_STEP)
    nb = len(ys) // BAND_ROWS
    ys = ys[: nb * BAND_ROWS]
    yy, xx = np.meshgrid(ys.astype(np.float32), xs.astype(np.float32), indexing="ij")
    f = flow[ys][:, xs]
    ok = consistent(f, back, xx, yy, FB_PX)
    if textured is not None:
        ok &= textured[ys][:, xs]
    shape = (nb, BAND_ROWS * len(xs))
    j = _jacobian(np.stack([xx.ravel(), yy.ravel()], 1), h, w, focal)  # [points, 2, 3]
    jac = np.concatenate([j[:, 0].reshape(*shape, 3), j[:, 1].reshape(*shape, 3)], 1).astype(np.float64)  # [B, 2N, 3]
    obs = np.concatenate([f[..., 0].reshape(shape), f[..., 1].reshape(shape)], 1).astype(np.float64)
    valid = np.concatenate([ok.reshape(shape)] * 2, 1).astype(np.float64)
    obs = np.where(valid > 0, obs, 0.0)
    wt = valid
    jac_t = jac.transpose(0, 2, 1)  # [B, 3, 2N]
    for _ in range(5):
        # The weighted normal equations as batched matrix products (einsum took about twice as long).
        jw = jac_t * wt[:, None, :]
        a = jw @ jac + 1e-6 * np.eye(3)
        delta = np.linalg.solve(a, jw @ obs[..., None])[..., 0]
        r = obs - (jac @ delta[..., None])[..., 0]
        wt = valid / (1.0 + (r / CAUCHY_PX) ** 2)
    n = shape[1]
    inl = np.sqrt(wt[:, :n] * wt[:, n:])
    vbar = (inl * obs[:, n:]).sum(1) / np.maximum(inl.sum(1), 1e-9)
    return delta, yy.reshape(shape).mean(1), vbar, inl.sum(1) / n


def band_observations(
    frames: Sequence[np.ndarray], focal_px: float | None = None, work_width: int = WORK_WIDTH
) -> BandObservations:
    """Steps 1-2 of the module docstring for consecutive HxWx3 uint8 RGB frames (at least 2).

    ``focal_px`` is the focal length in pixels of the given frames (None: their width).
    """
    grey = _work_frames(frames, work_width)
    focal = float(grey[0].shape[1] if focal_px is None else focal_px * grey[0].shape[1] / frames[0].shape[1])
    return grey_observations([grey], focal)


def grey_observations(segments: Sequence[Sequence[np.ndarray]], focal: float) -> BandObservations:
    """Band observations of runs of consecutive single-channel uint8 work frames (all one size).

    ``segments``: each a run of consecutive frames (e.g. windows sampled across a long clip);
    between two runs a pair of zero weight is inserted, so :func:`windows` never fits across
    them. ``focal``: focal length in work pixels.
    """
    h, w = segments[0][0].shape
    dis = make_dis(DIS_PRESET)
    deltas, y_own, y_other, weight = [], [], [], []
    cells: list[tuple[int, int, tuple[np.ndarray, ...]]] = []  # (run, centre frame, frame_cells)
    tracks = TrackBuilder(h, w, focal, FB_PX)
    offset = 0  # track frames count across runs, with a gap of one between runs
    for n, grey in enumerate(segments):
        tracks.cut()
        if n and deltas:
            deltas.append(np.zeros_like(deltas[-1]))
            y_own.append(y_own[-1])
            y_other.append(y_other[-1])
            weight.append(np.zeros_like(weight[-1]))
        prev: tuple[np.ndarray, np.ndarray] | None = None
        for k in range(len(grey) - 1):
            fwd = dis_flow(dis, grey[k], grey[k + 1])
            back = dis_flow(dis, grey[k + 1], grey[k])
            textured = texture_mask(grey[k])
            if prev is not None:  # frame k has both neighbours: its second differences
                cells.append((n, k, frame_cells(fwd, back, prev[1], prev[0], textured, GRID_STEP, FB_PX)))
            prev = (fwd, back)
            tracks.add(offset + k, fwd, back, textured)
            d, yc, vbar, wt = band_rotations(fwd, back, focal, textured)
            # A row's capture time refers to its centre: work row y covers [y, y + 1) of H rows.
            deltas.append(d)
            y_own.append((yc + 0.5) / h)
            y_other.append((yc + vbar + 0.5) / h)
            weight.append(np.where(wt >= MIN_BAND_WEIGHT, wt, 0.0))
        offset += len(grey) + 1
    if not deltas:
        raise ValueError("need at least one run of 2 frames")
    second = SecondDifferences.empty(h, w, focal)
    if cells:
        parts = [c for _, _, c in cells]
        sizes = [len(c[4]) for c in parts]
        second = SecondDifferences(
            np.repeat([k for _, k, _ in cells], sizes),
            np.repeat([n for n, _, _ in cells], sizes),
            *(np.concatenate([c[i] for c in parts]) for i in range(5)),
            h,
            w,
            focal,
        )
    return BandObservations(
        np.stack(deltas), np.stack(y_own), np.stack(y_other), np.stack(weight), h, focal, second, tracks.tracks()
    )


# ----------------------------------------------------------------------------- trajectory fit


def windows(obs: BandObservations, size: int = WINDOW_PAIRS) -> list[slice]:
    """Pair ranges [slice] fitted separately: runs of usable pairs (a scene cut or a flow
    failure ends a run), each cut into windows of about ``size`` pairs; runs shorter than
    MIN_PAIRS are left out."""
    usable = (obs.weight > 0).mean(1) >= MIN_PAIR_SHARE
    out: list[slice] = []
    k, p = 0, len(usable)
    while k < p:
        if not usable[k]:
            k += 1
            continue
        end = k
        while end < p and usable[end]:
            end += 1
        n = end - k
        if n >= MIN_PAIRS:
            parts = max(1, round(n / size))
            edges = np.linspace(k, end, parts + 1).round().astype(int)
            out.extend(slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]))
        k = end
    return out


def _design(obs: BandObservations, gamma: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Columns of the trajectory model of one window of pairs for one gamma.

    Increment of band b of pair k: S(t2) - S(t1) with t1 = k step + gamma y_own,
    t2 = (k + 1) step + gamma y_other (frame periods; ``step`` = periods between given frames).

    Returns the polynomial columns [M, 3] (S = t, t^2, t^3 on the window scaled to about
    [-1/2, 1/2]) and the complex sinusoid columns [F, M] of every frequency of FREQS whose
    gain over one frame step, 2 |sin(pi f step)|, reaches MIN_GAIN (the real and imaginary
    parts are the increments of cos(w t) and sin(w t); M = P * B, pair-major).
    """
    p = obs.delta.shape[0]
    k = np.arange(p, dtype=np.float64)[:, None]
    t1 = (k * step + gamma * obs.y_own).ravel()
    t2 = ((k + 1) * step + gamma * obs.y_other).ravel()
    span = p * step + 1.0
    centre = 0.5 * p * step
    a1, a2 = (t1 - centre) / span, (t2 - centre) / span
    poly = np.stack([a2 - a1, a2**2 - a1**2, a2**3 - a1**3], 1)
    sines = sine_columns(t1, t2, FREQS)[2 * np.abs(np.sin(np.pi * FREQS * step)) >= MIN_GAIN]
    return poly, sines


def sine_columns(t1: np.ndarray, t2: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """Complex increment columns [F, M] of exp(i 2 pi f t) for the frequencies ``freqs`` [F]
    (cycles per frame period) between the times t1, t2 [M]: real and imaginary parts are the
    increments of cos and sin."""
    df = np.diff(freqs)
    if len(freqs) > 2 and np.allclose(df, df[0]):
        # A uniform grid: exp(i w_f t) by powers of one step (a cumulative product, ~4x faster than exp).
        out = []
        for t in (t1, t2):
            e = np.empty((len(freqs), len(t)), np.complex128)
            e[0] = np.exp(2j * np.pi * freqs[0] * t)
            e[1:] = np.exp(2j * np.pi * df[0] * t)[None, :]
            out.append(np.cumprod(e, axis=0))
        return out[1] - out[0]
    return np.exp(2j * np.pi * freqs[:, None] * t2[None, :]) - np.exp(2j * np.pi * freqs[:, None] * t1[None, :])


def orth(x: np.ndarray) -> np.ndarray:
    """An orthonormal basis [M, r] of the columns of x [M, C] (rank-revealing, unlike plain QR)."""
    u, sv, _ = np.linalg.svd(x, full_matrices=False)
    return u[:, sv > sv[0] * 1e-9] if sv.size and sv[0] > 0 else u[:, :0]


def _fit_axis(d: np.ndarray, w: np.ndarray, base: np.ndarray, cand: np.ndarray, cand_gram: np.ndarray) -> np.ndarray:
    """Greedy sinusoid selection and IRLS for one axis; returns the residuals [M].

    d [M] increments in noise units, w [M] weights (0 = unused), base [M, C] the spline and
    nuisance columns, cand [M, 2F] the weighted candidate columns (cosine and sine increment
    of each frequency, times sqrt(w)) and cand_gram [F, 3] their per-frequency Gram blocks
    (:func:`weighted_candidates`).
    Each greedy step adds the frequency whose two columns, orthogonalised against the columns
    chosen so far (q, orthonormal), remove the most residual energy: with r orthogonal to q,
    the gain is b^T G^-1 b with b = C_f^T r and G = C_f^T C_f - (q^T C_f)^T (q^T C_f).
    The chosen model is then refitted with Cauchy weights (outlier bands).
    """
    sw = np.sqrt(w)
    y = d * sw
    chosen = [base * sw[:, None]]
    nf = cand.shape[1] // 2
    q = orth(chosen[0])
    for _ in range(N_SINES if nf else 0):
        j = int(np.argmax(frequency_gains(y, q, cand, cand_gram)))
        chosen.append(cand[:, 2 * j : 2 * j + 2])
        q = orth(np.concatenate(chosen, 1))
    x = np.concatenate(chosen, 1) / np.where(sw > 0, sw, 1.0)[:, None]  # back to unweighted columns
    wt = w.copy()
    for _ in range(IRLS_ITERS + 1):
        s = np.sqrt(wt)
        beta = np.linalg.lstsq(x * s[:, None], d * s, rcond=None)[0]
        res = d - x @ beta
        wt = w / (1.0 + (res / CAUCHY_NOISE) ** 2)
    return res


def leading_frequencies(obs: BandObservations, sl: slice, gamma: float, step: float, scale: np.ndarray) -> np.ndarray:
    """[3, 2]: per axis, the frequency (cycles per frame period) of the one sinusoid that takes most
    of the window ``sl``'s increments beside the cubic at readout ``gamma``, and the share of that
    residual energy it takes (the first greedy step of :func:`_fit_axis`; ``scale`` [3] noise units)."""
    win = _window(obs, sl)
    base, sines = _design(win, gamma, step)
    freqs = FREQS[2 * np.abs(np.sin(np.pi * FREQS * step)) >= MIN_GAIN]
    w = win.weight.reshape(-1)
    sw = np.sqrt(w)
    cand, cand_gram = weighted_candidates(sines, sw)
    q = orth(base * sw[:, None])
    out = np.zeros((3, 2))
    for c in range(3):
        y = win.delta.reshape(-1, 3)[:, c] / scale[c] * sw
        r = y - q @ (q.T @ y)
        gains = frequency_gains(y, q, cand, cand_gram)
        j = int(np.argmax(gains))
        out[c] = freqs[j], gains[j] / max(float(r @ r), 1e-12)
    return out


def one_frequency(obs: BandObservations, parts: list[slice], gamma: float, step: float, scale: np.ndarray) -> bool:
    """Whether the axes that shake (leading share >= SHAKE_SHARE) share one leading frequency
    (within SAME_FREQ) in every window of ``parts`` at readout ``gamma``: a shake whose aliases
    are exact (module docstring)."""
    for sl in parts:
        lead = leading_frequencies(obs, sl, gamma, step, scale)
        f = lead[lead[:, 1] >= SHAKE_SHARE, 0]
        if len(f) and f.max() - f.min() > SAME_FREQ:
            return False
    return True


def weighted_candidates(sines: np.ndarray, sw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The candidate columns of :func:`_fit_axis`: complex increment columns ``sines`` [F, M]
    times the square-root weights ``sw`` [M] as [M, 2F] (cosine, sine of each frequency,
    interleaved), and their per-frequency Gram blocks [F, 3] (the cosine-cosine, cosine-sine
    and sine-sine products: each block is symmetric 2x2)."""
    re, im = sines.real * sw, sines.imag * sw
    cand = np.empty((len(sw), 2 * len(sines)))
    cand[:, 0::2] = re.T
    cand[:, 1::2] = im.T
    # Row-wise products, not an einsum over [M, F, 2, 2]: this ran at a fifth of the time.
    return cand, np.stack([(re * re).sum(1), (re * im).sum(1), (im * im).sum(1)], 1)


def frequency_gains(y: np.ndarray, q: np.ndarray, cand: np.ndarray, cand_gram: np.ndarray) -> np.ndarray:
    """The residual energy [F] each candidate frequency would remove from the weighted data y [M]
    beside the orthonormal columns q [M, r] already chosen (see :func:`_fit_axis`): b^T G^-1 b
    per frequency, with the 2x2 G inverted in closed form."""
    r = y - q @ (q.T @ y)
    proj = q.T @ cand  # [r, 2F]
    p0, p1 = proj[:, 0::2], proj[:, 1::2]
    g00 = cand_gram[:, 0] - (p0 * p0).sum(0) + 1e-9
    g01 = cand_gram[:, 1] - (p0 * p1).sum(0)
    g11 = cand_gram[:, 2] - (p1 * p1).sum(0) + 1e-9
    b = r @ cand
    b0, b1 = b[0::2], b[1::2]
    return (g11 * b0 * b0 - 2.0 * g01 * b0 * b1 + g00 * b1 * b1) / (g00 * g11 - g01 * g01)


def _pair_costs(
    obs: BandObservations, data: np.ndarray, w: np.ndarray, gamma: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Robust cost [P] of each pair of one window and residuals [M, 3] for one gamma (data [M, 3] in noise units).

    The cost of a band is the Cauchy loss log(1 + (r / CAUCHY_NOISE)^2) summed over the axes,
    weighted by the band's inlier share; a pair's cost sums its bands.
    """
    base, sines = _design(obs, gamma, step)
    cand, cand_gram = weighted_candidates(sines, np.sqrt(w))
    res = np.stack([_fit_axis(data[:, c], w, base, cand, cand_gram) for c in range(3)], 1)
    cost = (w[:, None] * np.log1p((res / CAUCHY_NOISE) ** 2)).sum(1)
    return cost.reshape(obs.delta.shape[:2]).sum(1), res


def _window(obs: BandObservations, sl: slice) -> BandObservations:
    return BandObservations(obs.delta[sl], obs.y_own[sl], obs.y_other[sl], obs.weight[sl], obs.height, obs.focal)


def _noise_scale(obs: BandObservations) -> np.ndarray:
    """Per-axis noise [3] of the band increments: robust spread of their band-to-band second difference."""
    return 1.4826 * np.median(np.abs(np.diff(obs.delta, 2, axis=1)), axis=(0, 1)) / math.sqrt(6) + 1e-12


def readout_profile(
    obs: BandObservations, frame_step: float = 1.0, gammas: np.ndarray = GAMMAS, parts: list[slice] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per-pair costs [G, P'] of the candidate readouts ``gammas`` [G] over the pairs of the
    windows ``parts`` (default :func:`windows`; P' pairs in all) and the noise scales [3] (step 3).

    Noise units: each axis is scaled by the robust spread (1.4826 MAD) of its residuals at the
    best candidate of a first pass, itself scaled by the band-to-band noise of the increments.
    """
    parts = windows(obs) if parts is None else parts
    scale = _noise_scale(obs)
    # The calibration pass only needs the neighbourhood of the best fit: every other candidate.
    first = [_window_costs(obs, parts, frame_step, float(g), scale, residuals=True) for g in gammas[::2]]
    best = int(np.argmin([c.sum() for c, _ in first]))
    res, w = first[best][1], np.concatenate([obs.weight[sl].ravel() for sl in parts])
    scale = scale * (1.4826 * np.median(np.abs(res[w > 0]), 0) + 1e-12)
    return _costs_with_scale(obs, frame_step, gammas, scale, parts), scale


def _window_costs(
    obs: BandObservations, parts: list[slice], step: float, gamma: float, scale: np.ndarray, residuals: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Per-pair costs [P'] of one gamma over the windows, and (``residuals``) the residuals [M', 3]."""
    costs, res = [], []
    for sl in parts:
        win = _window(obs, sl)
        c, r = _pair_costs(win, win.delta.reshape(-1, 3) / scale, win.weight.reshape(-1), gamma, step)
        costs.append(c)
        if residuals:
            res.append(r)
    return np.concatenate(costs), (np.concatenate(res) if residuals else np.zeros((0, 3)))


def _costs_with_scale(
    obs: BandObservations, step: float, gammas: np.ndarray, scale: np.ndarray, parts: list[slice]
) -> np.ndarray:
    """Per-pair costs [G, P'] of candidates ``gammas`` with given per-axis noise scales [3]."""
    return np.stack([_window_costs(obs, parts, step, float(g), scale)[0] for g in gammas])


def shake_px(obs: BandObservations) -> float:
    """How much the camera shakes: RMS (robust) of the frame-to-frame image motion about a smooth trend, work pixels.

    The per-pair increment (median over the bands, per axis) of a steady pan is constant and
    that of a uniform acceleration is linear in the pair index; both are removed with a
    quadratic trend. What is left is shake (or noise, ~0.03 px for DIS on textured frames).
    """
    p = obs.delta.shape[0]
    inc = np.stack(
        [
            np.median(obs.delta[k][obs.weight[k] > 0], 0) if (obs.weight[k] > 0).any() else np.full(3, np.nan)
            for k in range(p)
        ]
    )
    keep = np.isfinite(inc).all(1)
    if keep.sum() < 5:
        return 0.0
    k = np.linspace(-1, 1, p)[keep]
    trend = np.polynomial.polynomial.polyvander(k, 2)
    resid = inc[keep] - trend @ np.linalg.lstsq(trend, inc[keep], rcond=None)[0]
    return float(obs.focal * np.linalg.norm(1.4826 * np.median(np.abs(resid), 0)))


def estimate_readout(
    frames: Sequence[np.ndarray],
    *,
    focal_px: float | None = None,
    frame_step: int = 1,
    max_frames: int | None = None,
    work_width: int = WORK_WIDTH,
) -> ReadoutEstimate:
    """Estimate the rolling-shutter readout of a clip from its frames (module docstring).

    Args:
        frames: consecutive HxWx3 uint8 RGB frames (top-to-bottom scan), any size; at least 2
            (a single pair can never tell, see the module docstring), best 1-10 s with motion
            that changes (a pan that starts, slows or turns, handheld sway, shake).
        focal_px: focal length in pixels of these frames (None: the frame width, ~53 degrees
            across); it only scales the rotation model of each band.
        frame_step: frame periods between consecutive given frames (2 if every other frame of
            the video is passed). The readout is returned in periods of the video itself.
        max_frames: use only the first ``max_frames`` (None: all).
        work_width: columns the flows are computed on.

    Returns:
        A :class:`ReadoutEstimate`: ``value`` in [0, 1] or None with a one-line ``reason``.
    """
    frames = list(frames[:max_frames] if max_frames else frames)
    _check(frames, frame_step)
    if len(frames) - 1 < MIN_PAIRS:
        return ReadoutEstimate(
            None,
            (0.0, 1.0),
            f"cannot tell from {len(frames)} frames: the readout shows in how the motion changes "
            f"from pair to pair, which needs at least {MIN_PAIRS + 1} frames",
            n_pairs=len(frames) - 1,
        )
    return estimate_from_observations(band_observations(frames, focal_px, work_width), frame_step)


def estimate_from_observations(obs: BandObservations, frame_step: int = 1) -> ReadoutEstimate:
    """Steps 3-5 of the module docstring on band observations (:func:`band_observations`)."""
    est = _from_shake(obs, frame_step)
    if est is None:  # no window shakes: smooth motion is all there is
        return _from_smooth_motion(obs, frame_step, obs.delta.shape[0])[0]
    if est.n_pairs == 0 or (est.value is not None and not est.alternatives):
        return est
    if not est.alternatives and est.interval[1] - est.interval[0] <= SHAKE_SETTLES:
        # The shake nearly tells (strong vibration, which the smooth model does not describe).
        return est
    # The shake fit cannot tell (no shake, too little, or aliases): the smooth-motion estimate
    # where it is informative. With aliases it picks the one its interval holds (below).
    # Without aliases it must agree with what the shake fit left open.
    smooth, tracked = _from_smooth_motion(obs, frame_step, est.n_pairs)
    if smooth.value is None:
        if smooth.pick is not None and not est.alternatives and est.interval[0] <= smooth.pick <= est.interval[1]:
            return replace(est, reason=smooth.reason, pick=smooth.pick)  # a forward drive's guess
        return est
    if est.alternatives:
        # The alias that smooth motion also fits (in its interval, near its value), if exactly
        # one: its value (a shake's precision), with smooth motion's interval (on turning pans
        # the aliases can be tremor's, so the interval stays the honest, wide one). A
        # vibration's second differences can mislead the smooth fit, so they only ever choose
        # among the aliases (measured: 1.0 (0.90-1.00) on a drone clip at 0.85 whose aliases
        # were 0.54 and 0.81; docs/flow-method.md); only point tracks may override them (below).
        lo, hi = smooth.interval
        near = abs(np.asarray(est.alternatives) - smooth.value) <= ALIAS_AGREES
        inside = [a for a, n in zip(est.alternatives, near) if n and lo - 1e-9 <= a <= hi + 1e-9]
        if len(inside) != 1:
            # Point tracks that agree with no alias and bound their interval on both sides: the
            # aliases are tremor's (a pan at 0.72 with aliases 0.04 / 0.24 read 0.725). Tracks
            # never run on vibration too fast for their spline (their signal gate), the case
            # where second differences were wrong here (docs/flow-method.md).
            far = bool(np.all(abs(np.asarray(est.alternatives) - smooth.value) > ALIAS_AGREES))
            return smooth if tracked and far and lo > 0 and hi < 1 else est
        aliases = ", ".join(f"{a:.2f}" for a in est.alternatives)
        reason = (
            f"readout about {inside[0]:.2f}, approximate: of the readouts a one-frequency shake fits ({aliases}), "
            f"the one smooth motion also fits (from {lo:.2f} to {hi:.2f})"
        )
        return replace(smooth, value=inside[0], reason=reason)
    lo, hi = est.interval
    return smooth if lo - 1e-9 <= smooth.value <= hi + 1e-9 else est


def _from_shake(obs: BandObservations, frame_step: int) -> ReadoutEstimate | None:
    """Steps 3-4: the shake fit; ``n_pairs`` 0 when too few pairs are usable at all, None when
    no window shakes enough to fit."""
    parts = windows(obs)
    used = sum(sl.stop - sl.start for sl in parts)
    if used < MIN_PAIRS:
        return ReadoutEstimate(
            None,
            (0.0, 1.0),
            "cannot tell: too few reliable flow measurements (little texture, motion too fast, or cuts)",
            n_pairs=0,
        )
    # Only windows with shake carry the readout here; steady ones would only dilute the test.
    # A window shaking less than a fifth as much as the shakiest one adds more noise than signal.
    shake = [shake_px(_window(obs, sl)) for sl in parts]
    bar = max(SHAKE_PX, 0.2 * max(shake))
    # The readout is one number per clip: the shakiest MAX_FIT_WINDOWS windows carry it (cost).
    kept = sorted((sh, sl.start, sl) for sl, sh in zip(parts, shake) if sh >= bar)[::-1][:MAX_FIT_WINDOWS]
    parts = sorted((sl for _, _, sl in kept), key=lambda sl: sl.start)
    if not parts:
        # No shake: smooth motion, read by step 5 (the caller).
        return None
    step = float(frame_step)
    gammas = GAMMAS
    used = sum(sl.stop - sl.start for sl in parts)
    costs, scale = readout_profile(obs, step, gammas, parts)
    # Refine around the coarse local minima, with the same noise scales.
    total = costs.sum(1)
    extra = set()
    for i in _local_minima(total):
        for g in np.arange(gammas[i] - 0.04, gammas[i] + 0.04 + 1e-9, REFINE_STEP):
            if gammas[0] - 1e-9 <= g <= 1.0 and not np.any(np.isclose(g, gammas)):
                extra.add(round(float(g), 4))
    grid = gammas
    if extra:
        more = np.array(sorted(extra))
        grid = np.concatenate([gammas, more])
        costs = np.concatenate([costs, _costs_with_scale(obs, step, more, scale, parts)])
        order = np.argsort(grid)
        grid, costs = grid[order], costs[order]
    total = costs.sum(1)
    best = int(np.argmin(total))
    t = t_stats(costs, best)
    ok = t < T_CRIT
    profile = np.stack([grid, t], 1)
    cands = [i for i in _local_minima(total) if ok[i]]
    runs = _runs(ok)
    # Separate runs of readouts that fit: a single-frequency shake's aliases (module docstring).
    fitting = [r for r in runs if any(r[0] <= i <= r[1] for i in cands)] or [(best, best)]
    lo, hi = fitting[0][0], fitting[-1][1]
    interval = (float(grid[lo]), float(grid[hi]))
    if len(fitting) > 1:
        minima = [min(range(a, b + 1), key=lambda i: total[i]) for a, b in fitting]
        values = [float(grid[i]) for i in minima]
        listed = ", ".join(f"{v:.2f}" for v in values)
        if max(values) < LOW_ALIASES:
            # Runs bunched near 0, where a frequency f and f + 1 give nearly the same increment
            # columns and the fit is not to be trusted (measured: walks and a car at 0.56-0.71
            # with "aliases" 0.04 / 0.08 / 0.10 and 0.09 / 0.12; docs/flow-method.md).
            return _near_zero(f" ({listed})", float(grid[0]), used, profile)
        # Exact aliases of one frequency fit equally well: the slowest shake is taken (the bundled
        # sample). Where the axes shake at several frequencies the aliases are not exact, and one
        # that fits clearly better than the rest is the readout.
        exact = one_frequency(obs, parts, float(grid[best]), step, scale)
        # The candidates a correction chooses from: every alias of one frequency, else the near-ties.
        near = values if exact else [v for v, i in zip(values, minima) if t[i] < ALIAS_T]
        if not exact and len(near) == 1 and near[0] >= LOW_ALIASES:
            reason = (
                f"readout about {near[0]:.2f}, approximate: of the readouts a shake fits ({listed}), "
                f"it fits clearly best (fits from {interval[0]:.2f} to {interval[1]:.2f})"
            )
            return ReadoutEstimate(near[0], interval, reason, tuple(values), used, profile, approximate=True)
        why = "a one-frequency shake looks the same at each" if exact else "the shake fits each about as well"
        reason = f"cannot tell which of these readouts it is: {listed} ({why}; a pan that starts or stops would tell)"
        # Near-ties only below LOW_ALIASES are no answer either: the correction takes the slowest shake.
        pick = max(near) if max(near) >= LOW_ALIASES else max(values)
        return ReadoutEstimate(None, interval, reason, tuple(values), used, profile, pick=pick)
    if interval[1] - interval[0] > MAX_WIDTH:
        if interval[1] < LOW_ALIASES:
            # One wide run wholly below LOW_ALIASES is no answer either, as runs bunched there are
            # (above): it must not bound what smooth motion may say, nor pull the correction to
            # its end (measured: a turning pan at 0.453 fitted 0.01-0.14 and was corrected with
            # 0.14, where its second differences read 0.50, 0.15-0.90; docs/flow-method.md).
            return _near_zero("", float(grid[0]), used, profile)
        strong = t.max() >= STRONG_T and float(grid[best]) >= LOW_ALIASES
        if strong and not one_frequency(obs, parts, float(grid[best]), step, scale):
            # A strong shake that rules some readouts out firmly: its best fit is the value, with
            # the wide run as its interval (vibration at a few tenths of a pixel, e.g. a drone's).
            # Not for one frequency: the run may hold its exact aliases, which fit equally well.
            # Nor below LOW_ALIASES, where aliases are no answer either: a fresh walk at 0.69
            # (tremor at several frequencies) was read "about 0.07" from a file and corrected so.
            value = float(grid[best])
            reason = (
                f"readout about {value:.2f}, approximate: the shake fits it best "
                f"(fits from {interval[0]:.2f} to {interval[1]:.2f})"
            )
            return ReadoutEstimate(value, interval, reason, (), used, profile, approximate=True)
        reason = (
            f"cannot tell: readouts from {interval[0]:.2f} to {interval[1]:.2f} explain the motion equally well "
            "(steady motion: a pan that starts, stops or turns, or some shake, would tell)"
        )
        return ReadoutEstimate(None, interval, reason, (), used, profile)
    value = float(grid[best]) if lo <= best <= hi else float(grid[min(range(lo, hi + 1), key=lambda i: total[i])])
    reason = f"readout {value:.2f} (fits from {interval[0]:.2f} to {interval[1]:.2f})"
    return ReadoutEstimate(value, interval, reason, (), used, profile)


def _near_zero(listed: str, lowest: float, used: int, profile: np.ndarray) -> ReadoutEstimate:
    """The "cannot tell" of a shake fit that fits only readouts below LOW_ALIASES (``listed``:
    its aliases, worded, or empty), with an interval that bounds nothing (``lowest`` to 1.0)."""
    reason = (
        f"cannot tell: only readouts below {LOW_ALIASES:.2f} fit the shake{listed}, where it "
        "cannot be told from a faster shake (a pan that starts or stops would tell)"
    )
    return ReadoutEstimate(None, (lowest, 1.0), reason, (), used, profile)


def _from_smooth_motion(obs: BandObservations, frame_step: int, n_pairs: int) -> tuple[ReadoutEstimate, bool]:
    """The estimate from smooth motion, worded for users: second differences
    (:mod:`rsfix.methods.flow.smooth_readout`) first, point tracks
    (:mod:`rsfix.methods.flow.track_readout`) where they cannot tell; and whether the tracks
    gave it. Where neither can tell on a forward drive, the second differences' best fit is the
    ``pick`` a correction uses (:func:`_drive_guess`)."""
    second = estimate_smooth(obs.second, frame_step) if obs.second is not None else None
    smooth, how, tracked = second, "how smooth motion changes", False
    if smooth is not None and smooth.value is None and smooth.frames > 0 and obs.tracks is not None:
        # Second differences were right more often when they answered; tracks answer more often
        # (docs/flow-method.md "From point tracks"). Only where the second differences show an
        # acceleration above their noise (frames > 0: a window passed their signal gate): where
        # they show none, the tracks' signal is something the rotation cannot be (measured:
        # 0.35, 0.20-0.60, on the global-shutter mandelbrot zoom of the cost benchmark).
        smooth, how, tracked = estimate_tracks(obs.tracks, frame_step), "points tracked through smooth motion", True
    if smooth is None or smooth.value is None:
        guess = _drive_guess(obs.second, second)
        if guess is None or second is None:
            return ReadoutEstimate(
                None,
                (0.0, 1.0),
                "cannot tell: the camera moves smoothly and steadily (no shake, and an acceleration that "
                "does not change); film a pan that starts, slows and stops, or handheld motion",
                n_pairs=n_pairs,
                profile=smooth.profile if smooth is not None else np.zeros((0, 2)),
            ), tracked
        value, (lo, hi) = guess
        reason = (
            f"cannot tell: driving forward, the view's looming hides the readout (readouts from {lo:.2f} to "
            f"{hi:.2f} fit); a correction takes the best fit, {value:.2f}, a guess; film a pan that starts, "
            "slows and stops to measure it"
        )
        return ReadoutEstimate(None, (0.0, 1.0), reason, n_pairs=n_pairs, profile=second.profile, pick=value), tracked
    lo, hi = smooth.interval
    reason = (
        f"readout about {smooth.value:.2f}, approximate (fits from {lo:.2f} to {hi:.2f}; read from {how} "
        f"over {smooth.frames} frames, no shake)"
    )
    est = ReadoutEstimate(smooth.value, smooth.interval, reason, (), n_pairs, smooth.profile, approximate=True)
    return est, tracked


def _drive_guess(
    sd: SecondDifferences | None, second: SmoothEstimate | None
) -> tuple[float, tuple[float, float]] | None:
    """A forward drive's best guess where nothing tells its readout: the best fit of the second
    differences (``second``, which said "cannot tell" but passed its signal gate) and the
    readouts they fit, where the view expands by at least ``DRIVE_EXPANSION_PX``; else None.

    A car's looming leaves its smooth-motion profile flat (docs/flow-method.md, "A forward
    drive's best fit"), but its best fit is still nearer the truth than the video fallback on
    average (measured on 38 simulated cars: 17 could not tell; there the best fit was 0.095 off
    on average against 0.149 for 0.8, nearer on 12 of the 17). It is a guess, never a value:
    ``rsfix readout`` says "cannot tell" and ``--save`` stores nothing.
    """
    if sd is None or second is None or second.frames == 0 or expansion_px(sd) < DRIVE_EXPANSION_PX:
        return None
    return best_fit(second)


def _runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of every run of True in ``ok``."""
    out, i, n = [], 0, len(ok)
    while i < n:
        if ok[i]:
            j = i
            while j + 1 < n and ok[j + 1]:
                j += 1
            out.append((i, j))
            i = j + 1
        else:
            i += 1
    return out


def _local_minima(total: np.ndarray) -> list[int]:
    """Indices of the local minima (plateaus included) of a 1-D profile."""
    n = len(total)
    return [i for i in range(n) if (i == 0 or total[i] <= total[i - 1]) and (i == n - 1 or total[i] <= total[i + 1])]


def _check(frames: list[np.ndarray], frame_step: int) -> None:
    """Raise ValueError unless frames are >= 2 HxWx3 uint8 arrays of one size and frame_step >= 1."""
    if len(frames) < 2:
        raise ValueError(f"need at least 2 frames, got {len(frames)}")
    for f in frames:
        if not isinstance(f, np.ndarray) or f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
            raise ValueError(
                (
                    f"frames must be HxWx3 uint8 RGB arrays, got {getattr(f, 'shape', None)} "
                    f"{getattr(f, 'dtype', type(f).__name__)}"
                )
            )
        if f.shape != frames[0].shape:
            raise ValueError(f"frames differ in size: {frames[0].shape} and {f.shape}")
    if min(frames[0].shape[:2]) < 32:
        raise ValueError(f"frames of {frames[0].shape[1]}x{frames[0].shape[0]} are too small (at least 32x32)")
    if not isinstance(frame_step, (int, np.integer)) or frame_step < 1:
        raise ValueError(f"frame_step must be a positive integer, got {frame_step!r}")
