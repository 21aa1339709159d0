"""The flow method's ``jello`` motion model: one camera-rotation trajectory across a window of frames.

``wobble`` (:mod:`rsfix.methods.flow.wobble`) fits one vibration frequency to one pair. Drone
footage shakes at several frequencies per axis (40-110 Hz: 1.3-3.7 cycles per 30 fps frame
period), which no single pair pins down. This model fits the camera's rotation as one
continuous trajectory over a window of consecutive pairs (up to ``PAIRS_BEFORE`` before the
corrected frame and ``LOOKAHEAD`` after it), per axis (pitch, yaw, roll; rad)

    S(t) = cubic B-spline (a knot every ``KNOT`` frame periods) + sum_i a_i cos(w_i t) + b_i sin(w_i t),

with time t in frame periods (row y of frame k is read at ``k + gamma y / H``), and corrects
each frame's rows by the sinusoids' part of it. It is the motion model of the readout
estimator's shake fit (:mod:`rsfix.methods.flow.readout`, step 3), with the readout known:
the same observations (per row band of each pair, the small camera rotation that best explains
its forward DIS flow, :func:`rsfix.methods.flow.readout.band_rotations`, at ``WORK_WIDTH``
columns; here of each frame's luma, as a stream has no clip to take a principal colour axis
from) and the same increment columns and greedy step (:func:`rsfix.methods.flow.readout.sine_columns`,
:func:`rsfix.methods.flow.readout.frequency_gains`).

Fitting (:func:`fit_trajectory`): the spline first, then greedily up to ``N_SINES`` frequencies
per axis from the readout estimator's grid (0.04-4 cycles per frame period), each the one that
removes the most residual energy, refined to ``REFINE_STEP`` within a grid step either side. A
frequency is taken only while that energy stands at least ``PEAK_RATIO`` times above the median
over all candidate frequencies: a true vibration makes a sharp peak (measured 270-1600x on drone
clips and the bundled sample), parallax and flow errors that a sinusoid happens to fit a flat
spectrum (8-60x on car and walking clips, where taking them cost up to 5 dB). Frequencies whose
frame-to-frame gain ``2 |sin(pi f)|`` is below ``MIN_GAIN`` are not candidates: near whole
cycles per frame period a vibration moves every frame alike, frame-to-frame flow cannot see it,
and a free sinusoid there fits noise instead. Tremor at 0.2-0.4 cycles per frame stays a
candidate: left out, its aliases 1 +- f were taken in its place (walking clips lost 0.7 dB).
A window that vibrates at several fast frequencies is refitted with candidates down to
``SEVERAL_MIN_GAIN`` (:func:`fit_window`): there a component 0.1 cycles from a whole one is a
motor, not noise.

Correcting (:func:`vibration_extra`): for the pair (k - 1, k), the change the sinusoids make to
each pixel's displacement to the target time, as ``wobble`` computes it
(:func:`rsfix.methods.flow.wobble.rotation_extra`: the model's exact displacement minus what
the constant-velocity formula makes of the model's own flow), with the whole trajectory minus
with its spline alone. The smooth part stays with the flow method's per-pixel constant
velocity, which keeps parallax; the sinusoids move whole rows, whatever their depth.

Measured (``benchmarks/video_motion.py --seed 4000``, fresh realistic clips, 32 frames of
640x480, readout told; docs/flow-method.md has the table): drones +0.55 dB over ``flow``
(residual 1.98 -> 1.29 px), walks and pans +0.03-0.04, cars -0.26 (one clip -0.69: a pitch
pair at 0.18 and 0.86 cycles per frame, aliases of each other, taken as vibration); the
bundled sample 30.8 dB against ``wobble``'s 32.6, so it is not the default. ``video`` (the
default) uses this model's correction where the window vibrates at several frequencies
(:func:`vibration_kind`) and ``wobble``'s where at one. With the off-grid refinement (session
14): drones +1.11 dB over ``flow`` on 8 clips (+0.99 without it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import cv2
import numpy as np
import torch
from scipy.interpolate import BSpline

from rsfix.methods.flow.flows import dis_flow, make_dis, refined_dis_flow
from rsfix.methods.flow.geometry import resize_flow
from rsfix.methods.flow.method import model_grid
from rsfix.methods.flow.readout import (
    DIS_PRESET,
    FREQ_STEP,
    FREQS,
    MIN_BAND_WEIGHT,
    SAME_FREQ,
    band_rotations,
    frequency_gains,
    orth,
    sine_columns,
    texture_mask,
    weighted_candidates,
)
from rsfix.methods.flow.wobble import rotation_extra

WORK_WIDTH = 320  # columns the band observations are computed on (as the readout estimator)
RESIDUAL_PRESET = "fast"  # DIS preset of the residual pass of the band flows (refined_dis_flow; see pair_bands)
N_SINES = 4  # sinusoids per axis at most
MIN_GAIN = 0.8  # candidate frequencies need a frame-to-frame gain 2 |sin(pi f)| of at least this
SEVERAL_MIN_GAIN = 0.6  # the same, refitting a window that vibrates at several fast frequencies (fit_window)
PEAK_RATIO = 100.0  # a sinusoid's energy over the median candidate's below which none is taken
REFINE_SPAN = FREQ_STEP  # a chosen grid frequency is refined within one grid step either side
REFINE_STEP = 0.0025  # cycles per frame period between the refined candidates
KNOT = 4.0  # frame periods between the smooth part's spline knots
PAIRS_BEFORE = 24  # pairs before the corrected one in its window (12: 0.3-1 dB less on drone clips)
LOOKAHEAD = 16  # frames after the corrected one in its window (a 41-pair window: 1.4 s at 30 fps)
MIN_PAIRS = 10  # windows with fewer pairs (two-frame inputs, short clips) are not fitted (6: noisy on 8 frames)
IRLS_ITERS = 3
CAUCHY_MAD = 2.0  # Cauchy scale of the final refit, in robust standard deviations of the residuals
MODEL_GRID = 64  # longest side of the grid the correction is evaluated on (13 rows per cycle at 3.7 per frame)
EXTRA_COLUMNS = 16  # columns of that grid evaluated, interpolated between (vibration_extra)
TABLE_SIZE = 2048  # samples of the trajectory over a pair (~170 per cycle at 4 cycles per frame)
TABLE_MARGIN = 0.5  # frame periods tabulated beyond the pair's rows, for matches that leave them
FAST_FREQ = 1.0  # video takes a window's vibration only with a component at least this fast (cycles per frame period)


@dataclass
class PairBands:
    """The band observations of one frame pair (k, k + 1), as the readout estimator makes them.

    Attributes:
        delta: [B, 3] float64 rotation increment (pitch, yaw, roll), rad, of each row band.
        y_own: [B] band centre row in frame k, fraction of the height.
        y_other: [B] the row it lands on in frame k + 1, fraction of the height.
        weight: [B] inlier share in [0, 1] (0: band unusable).
    """

    delta: np.ndarray
    y_own: np.ndarray
    y_other: np.ndarray
    weight: np.ndarray


def work_grey(frame: np.ndarray, width: int = WORK_WIDTH) -> np.ndarray:
    """HxWx3 uint8 RGB -> its luma, downscaled (area filter) to at most ``width`` columns: [h, w] uint8."""
    grey = cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2GRAY)
    h, w = grey.shape
    s = min(1.0, width / w)
    size = (max(32, round(w * s)), max(32, round(h * s)))
    return cv2.resize(grey, size, interpolation=cv2.INTER_AREA) if size != (w, h) else grey


def pair_bands(
    a: np.ndarray, b: np.ndarray, dis: cv2.DISOpticalFlow, focal: float, residual: cv2.DISOpticalFlow | None = None
) -> PairBands:
    """Band observations of two consecutive [h, w] uint8 work frames (``focal`` in work pixels).

    The forward flow has a residual pass (:func:`rsfix.methods.flow.flows.refined_dis_flow`,
    ``residual`` its estimator, None: ``dis``): DIS alone locks a vibration's row pattern
    towards whole pixels. Measured with the "fast" residual, `video` told the readout
    (docs/flow-method.md, session 21): +0.08 dB on 16 drone clips and +0.14 on 8 fresh ones
    (no clip below -0.02), residual -6 %, smooth clips unchanged; +4 ms a pair at 320x240
    ("medium": +12 ms, +0.11 / +0.16 dB). The readout estimator keeps plain DIS: there its
    answers moved both ways (24 -> 21 of 52 clips within 0.05).
    """
    # The backward flow only checks the forward one (to 1 px): it needs no residual pass.
    fwd, back = refined_dis_flow(dis, a, b, residual), dis_flow(dis, b, a)
    h = a.shape[0]
    delta, yc, vbar, wt = band_rotations(fwd, back, focal, texture_mask(a))
    # A row's capture time refers to its centre: work row y covers [y, y + 1) of h rows.
    return PairBands(delta, (yc + 0.5) / h, (yc + vbar + 0.5) / h, np.where(wt >= MIN_BAND_WEIGHT, wt, 0.0))


class BandChain:
    """The band observations of a video's consecutive pairs, kept for the windows to come.

    :meth:`window` takes the frames of one window (prev, cur, the frames after it) and returns
    the pairs from up to ``PAIRS_BEFORE`` before (prev, cur) to the last frame seen. A pair
    is computed once: frames are recognised by ``fingerprint`` (a sample of their pixels), and
    a window that does not continue the chain (a new video, independent pairs) starts a new one.
    ``focal_px``: the frames' focal length in pixels (None: their width).
    """

    def __init__(self, fingerprint: Callable[[np.ndarray], bytes], focal_px: float | None = None) -> None:
        self._fingerprint, self._focal_px = fingerprint, focal_px
        self._dis, self._residual = make_dis(DIS_PRESET), make_dis(RESIDUAL_PRESET)
        self._prints: list[bytes] = []  # frame i of the chain
        self._pairs: list[PairBands] = []  # pair i: frames i, i + 1
        self._end: np.ndarray | None = None  # work frame of the chain's last frame

    def window(self, frames: Sequence[np.ndarray]) -> tuple[list[PairBands], int]:
        """(pairs, i): the window's consecutive pairs and the index of (frames[0], frames[1]) in them."""
        prints = [self._fingerprint(f) for f in frames]
        starts = [i for i, p in enumerate(self._prints) if p == prints[0]]
        if not starts:
            self._prints, self._pairs, self._end = [prints[0]], [], work_grey(frames[0], WORK_WIDTH)
        i = starts[-1] if starts else 0
        for j in range(1, len(frames)):
            pos = i + j
            if pos < len(self._prints) and self._prints[pos] == prints[j]:
                continue
            if pos < len(self._prints) or self._end is None:  # the chain went elsewhere: cut it here
                del self._prints[pos:], self._pairs[pos - 1 :]
                self._end = work_grey(frames[j - 1], WORK_WIDTH)
            grey = work_grey(frames[j], WORK_WIDTH)
            w_full = frames[j].shape[1]
            focal = (self._focal_px or w_full) * grey.shape[1] / w_full
            self._pairs.append(pair_bands(self._end, grey, self._dis, focal, self._residual))
            self._prints.append(prints[j])
            self._end = grey
        drop = max(0, i - PAIRS_BEFORE)
        del self._prints[:drop], self._pairs[:drop]
        i -= drop
        # Pairs after the window's last frame, from earlier windows (a video's last frames, which
        # come without look-ahead), belong to the same video: they stay in.
        return list(self._pairs), i


@dataclass
class Trajectory:
    """A fitted rotation trajectory S(t) over a window (module docstring); time 0 is the window's
    first frame.

    Attributes:
        knots: the spline's knot vector; ``spline`` [3, n] its coefficients per axis (the
            first basis function, which only adds a constant, left out).
        freqs: per axis the chosen frequencies [K_a] (cycles per frame period).
        sines: per axis [K_a, 2] the cosine and sine coefficients (rad).
    """

    knots: np.ndarray
    spline: np.ndarray
    freqs: list[np.ndarray]
    sines: list[np.ndarray]

    @classmethod
    def empty(cls, knots: np.ndarray) -> Trajectory:
        """A trajectory on ``knots`` with no motion yet (zero spline, no sinusoid)."""
        return cls(knots, np.zeros((3, len(knots) - 5)), [np.zeros(0)] * 3, [np.zeros((0, 2))] * 3)

    @property
    def vibrates(self) -> bool:
        return any(len(f) for f in self.freqs)

    def _basis(self, t: np.ndarray) -> np.ndarray:
        lo, hi = self.knots[3], self.knots[-4]
        return BSpline.design_matrix(np.clip(t, lo, hi - 1e-9), self.knots, 3).toarray()[:, 1:]

    def rotation(self, t: np.ndarray, vibration: bool = True) -> np.ndarray:
        """S(t) [N, 3] (rad) at times t [N]; without ``vibration`` the spline alone."""
        t = np.asarray(t, dtype=np.float64).ravel()
        # The spline evaluated directly (the left-out first basis function's coefficient is 0):
        # the design matrix of _basis costs ten times as much for a table of 2,048 times.
        lo, hi = self.knots[3], self.knots[-4]
        coef = np.vstack([np.zeros((1, 3)), self.spline.T])
        out = BSpline(self.knots, coef, 3, extrapolate=False)(np.clip(t, lo, hi - 1e-9))
        if vibration:
            for a in range(3):
                for f, (c, s) in zip(self.freqs[a], self.sines[a]):
                    out[:, a] += c * np.cos(2 * np.pi * f * t) + s * np.sin(2 * np.pi * f * t)
        return out


def _spline_knots(lo: float, hi: float) -> np.ndarray:
    n = int(np.ceil((hi - lo) / KNOT))
    inner = lo + KNOT * np.arange(n + 1)
    return np.concatenate([[lo] * 3, inner, [inner[-1]] * 3])


def _fit_axis(
    d: np.ndarray,
    w: np.ndarray,
    base: np.ndarray,
    weighted: tuple[np.ndarray, np.ndarray],
    freqs: np.ndarray,
    times: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One axis: greedy sinusoids (module docstring), each refined off the grid, then a Cauchy refit.

    d [M] increments (rad), w [M] weights, base [M, C] spline increment columns, weighted the
    candidate columns of ``freqs`` [F] and their Gram blocks
    (:func:`rsfix.methods.flow.readout.weighted_candidates` of their complex increment columns and
    sqrt(w); the same for every axis), times (t1, t2) [M] each the increments' start and end
    times. Returns (spline coefficients [C], chosen frequencies [K], their coefficients [K, 2]).
    """
    sw = np.sqrt(w)
    y = d * sw
    c, gram = weighted
    cols, chosen = [base], []
    for _ in range(N_SINES):
        q = orth(np.concatenate(cols, 1) * sw[:, None])
        gain = frequency_gains(y, q, c, gram)
        j = int(np.argmax(gain))
        if gain[j] < PEAK_RATIO * np.median(gain):
            break
        # The grid frequency nearest the vibration is up to half a step off, which over a 41-pair
        # window drifts 0.4 cycles from one end to the other: the greedy step then spent a second
        # sinusoid on the neighbouring grid frequency (2.34 and 2.36 for one shake at 2.35). So the
        # best frequency within a grid step either side is taken instead.
        fine = freqs[j] + np.arange(-REFINE_SPAN, REFINE_SPAN + 1e-9, REFINE_STEP)
        fine_cols = sine_columns(*times, fine)
        fc, fgram = weighted_candidates(fine_cols, sw)
        jj = int(np.argmax(frequency_gains(y, q, fc, fgram)))
        chosen.append(float(fine[jj]))
        cols.append(np.stack([fine_cols[jj].real, fine_cols[jj].imag], 1))
    x = np.concatenate(cols, 1)
    wt = w.copy()
    for _ in range(IRLS_ITERS):
        s = np.sqrt(wt)
        beta = np.linalg.lstsq(x * s[:, None], d * s, rcond=None)[0]
        res = d - x @ beta
        scale = 1.4826 * np.median(np.abs(res[w > 0])) + 1e-12 if np.any(w > 0) else 1.0
        wt = w / (1.0 + (res / (CAUCHY_MAD * scale)) ** 2)
    n = base.shape[1]
    return beta[:n], np.array(chosen), beta[n:].reshape(-1, 2)


@dataclass
class _Design:
    """What every fit of one window shares: the increments' times t1, t2 [M], the increments
    delta [M, 3] (rad) and weights w [M], the spline's knots and increment columns base [M, C],
    and the weighted increment columns of every grid frequency with their Gram blocks."""

    t1: np.ndarray
    t2: np.ndarray
    delta: np.ndarray
    w: np.ndarray
    knots: np.ndarray
    base: np.ndarray
    weighted: tuple[np.ndarray, np.ndarray]


def _design(pairs: Sequence[PairBands], gamma: float) -> _Design:
    """The shared part of every fit of the consecutive ``pairs`` at readout ``gamma``."""
    p = len(pairs)
    k = np.arange(p, dtype=np.float64)[:, None]
    t1 = (k + gamma * np.stack([q.y_own for q in pairs])).ravel()
    t2 = (k + 1 + gamma * np.stack([q.y_other for q in pairs])).ravel()
    w = np.concatenate([q.weight for q in pairs])
    knots = _spline_knots(-1.0, p + 2.0)
    empty = Trajectory.empty(knots)
    base = empty._basis(t2) - empty._basis(t1)
    # The whole grid at once (uniform: sine_columns' fast path), weighted once for the three axes.
    weighted = weighted_candidates(sine_columns(t1, t2, FREQS), np.sqrt(w))
    return _Design(t1, t2, np.concatenate([q.delta for q in pairs]), w, knots, base, weighted)


def _fit(design: _Design, min_gain: float) -> Trajectory:
    """The trajectory of one window, with the candidate frequencies whose frame-to-frame gain
    2 |sin(pi f)| is at least ``min_gain`` (module docstring)."""
    keep = 2 * np.abs(np.sin(np.pi * FREQS)) >= min_gain
    cand, gram = design.weighted
    weighted = (cand[:, np.repeat(keep, 2)], gram[keep])  # columns interleave cosine and sine
    traj = Trajectory.empty(design.knots)
    times = (design.t1, design.t2)
    for a in range(3):
        traj.spline[a], traj.freqs[a], traj.sines[a] = _fit_axis(
            design.delta[:, a], design.w, design.base, weighted, FREQS[keep], times
        )
    return traj


def fit_trajectory(pairs: Sequence[PairBands], gamma: float, min_gain: float = MIN_GAIN) -> Trajectory:
    """The rotation trajectory of consecutive pairs (pair j between frames j and j + 1), readout
    ``gamma``, with candidate frequencies whose frame-to-frame gain is at least ``min_gain``."""
    return _fit(_design(pairs, gamma), min_gain)


def fit_window(pairs: Sequence[PairBands], gamma: float) -> tuple[Trajectory, str]:
    """The window's trajectory and what it says about vibration (:func:`vibration_kind`).

    Whether the window vibrates is decided with the candidates of ``MIN_GAIN`` (near whole
    cycles per frame a free sinusoid fits parallax and flow noise: at 0.5 for every window, car
    clips took spurious ones and lost up to 9 dB). Once it vibrates at several fast frequencies
    (a drone's motors), a component 0.1-0.13 cycles from a whole one is far more likely a
    vibration than noise, so the window is refitted with the candidates down to
    ``SEVERAL_MIN_GAIN`` (0.097 cycles from a whole one), and that trajectory corrects it.
    Measured with ``video`` on 20 realistic drone clips (docs/flow-method.md, "Near whole
    cycles, once a window vibrates"): +0.21 dB mean (+0.10 on the 8 not used to choose), up to
    +2.1, at most -0.05; refitting with 0.45 lost 0.2-0.5 dB on two of them, 0.35 up to 4.4.
    """
    design = _design(pairs, gamma)
    traj = _fit(design, MIN_GAIN)
    kind = vibration_kind(traj)
    if kind == "several":
        traj = _fit(design, SEVERAL_MIN_GAIN)
    return traj, kind


def vibration_kind(traj: Trajectory) -> str:
    """What the window's trajectory says about vibration, for ``video``: "several" when it vibrates
    at two or more distinct frequencies (over all its axes), one of them at least ``FAST_FREQ``
    cycles per frame period (the multi-frequency jello no single pair pins down, which ``video``
    corrects with this model); "one" when its only fast frequency is a single one (on any number
    of axes: ``wobble``'s pair fit refines that photometrically, the bundled sample 32.6 dB against
    this model's 30.8); "none" when it has no fast sinusoid (slow ones, hand tremor or engine and
    road at 8-15 Hz, stay with ``accel``, which gained there while this model did not;
    docs/flow-method.md).
    """
    f = np.sort(np.concatenate([np.asarray(a, dtype=np.float64) for a in traj.freqs]))
    if not len(f) or f[-1] < FAST_FREQ:
        return "none"
    return "several" if np.any(np.diff(f) > SAME_FREQ) else "one"


def vibration_extra(
    traj: Trajectory,
    pair: int,
    f01: np.ndarray,
    f10: np.ndarray,
    gamma: float,
    tau: float,
    focal_px: float | None = None,
) -> list[np.ndarray]:
    """Per frame of the pair (``pair``, ``pair`` + 1) of the trajectory's window, the hxwx2
    float32 change the sinusoids make to the constant-velocity undistortion displacements
    (module docstring). ``f01``/``f10``: the pair's HxWx2 float32 flows at the frames'
    resolution (pixels); ``focal_px``: the frames' focal length in pixels (None: their width);
    ``tau``: target time in the pair's frame periods (1 = the later frame's first row). The
    result is on a grid of ``MODEL_GRID`` points on the longer side, in pixels of that grid
    (the flow method takes a correction on any grid of the frame's aspect)."""
    h, w = f01.shape[:2]
    size = model_grid(w, h, MODEL_GRID)
    f01, f10 = resize_flow(f01, size), resize_flow(f10, size)
    focal = (focal_px or w) * size[0] / w

    # The trajectory tabulated over the pair's times (its rows, and the rows their matches land
    # in) and interpolated: evaluating the spline at every grid point was 60 % of the model's time.
    ts = np.linspace(-TABLE_MARGIN, 1.0 + gamma + TABLE_MARGIN, TABLE_SIZE)

    def local(vibration: bool) -> Callable[[torch.Tensor], torch.Tensor]:
        table = traj.rotation(ts + pair, vibration) - traj.rotation(np.array([pair + 1.0]), vibration)

        def r(t: torch.Tensor) -> torch.Tensor:
            tt = t.double().numpy()
            return torch.from_numpy(np.stack([np.interp(tt, ts, table[:, a]) for a in range(3)], -1).astype(np.float32))

        return r

    full = rotation_extra(local(True), f01, f10, gamma, tau, focal, EXTRA_COLUMNS)
    smooth = rotation_extra(local(False), f01, f10, gamma, tau, focal, EXTRA_COLUMNS)
    return [a - b for a, b in zip(full, smooth)]


__all__ = [
    "BandChain",
    "LOOKAHEAD",
    "MIN_PAIRS",
    "PAIRS_BEFORE",
    "PairBands",
    "Trajectory",
    "fit_trajectory",
    "fit_window",
    "pair_bands",
    "vibration_kind",
    "vibration_extra",
    "work_grey",
]
