"""The readout from smooth camera motion: second differences of flow, where parallax cancels.

Timing as in :mod:`rsfix.methods.flow.timing`: row y of frame k (H rows) is read at
``t = k + gamma * y / H`` frame periods. :mod:`rsfix.methods.flow.readout` reads gamma from
shake; this module reads it from motion that changes smoothly (a pan that slows and turns,
handheld sway and tremor), which has no shake to fit.

Why second differences
----------------------
A scene point seen at pixel p of frame k moves by d+ to frame k + 1 and by d- to frame k - 1
(two DIS flows from frame k). Its image motion is the camera rotation's, R(p) dTheta (no
depth), plus translation parallax rho T(p) tau, which scales with the point's inverse depth
rho: unknown per point, and large where a road or near objects run along the rows. Over the
two frame periods the translation velocity barely changes (a camera's mass smooths it, while
its rotation turns quickly), so parallax enters d+ and d- with opposite signs and cancels in
their sum:

    s = d+ + d-  ~  R(p+) [Theta(t+) - Theta(t)] + R(p-) [Theta(t-) - Theta(t)],
    t = k + gamma u,  t+- = k +- 1 + gamma u+-,  u = row / H,  u+- the matched rows,

one rotation trajectory Theta(t) for the whole run of frames, R the small-rotation Jacobian at
the flow's midpoint (pinhole, focal = frame width unless told). s is the rotational
acceleration at each row's own time: its change down the rows within a frame is gamma times
its change from frame to frame, which is what pins gamma, whatever the scene's depth.

* A constant velocity or a constant acceleration leaves s the same on every row: "cannot tell"
  (the profile is flat), as it must be.
* Two frames have no second difference: the real pairs always say "cannot tell".
* Theta is a cubic B-spline with a knot every ``KNOT`` = half frame period, so that hand
  tremor (6-15 Hz, up to 0.5 cycles per frame at 30 fps) fits; a light penalty on its third
  differences (``ROUGHNESS``) keeps it from following flow noise. Measured on the simulator
  (docs/flow-method.md): knots every frame cannot follow tremor, and the misfit biased the
  readout 0.05-0.15 low; the same fit on exact flows of a tremoring pan is exact to 0.01.
* Second differences barely see a constant angular velocity (it only enters through the row
  times and the midpoints of the Jacobians), so a fit of them alone left that slow part of
  Theta free, and it soaked up looming parallax: confident, wrong readouts of 1.0 on walking
  and car clips. The first differences fwd - back, which do measure the velocity (parallax
  and all), are therefore added to the fit with a small weight (``ANCHOR`` times the ratio of
  the two noise variances, Cauchy-robust): they pin what the second differences cannot see
  and barely touch the rest. Only the second differences enter the cost that decides gamma.
  (Measured: ``ANCHOR`` from 0.1 to 1 gives the same estimates; 0.01 lets the drift loose.)
* A forward drive does not cancel: a road point's image speeds up as the camera nears it. At
  a steady speed that is about the same at the same place of every frame, and it moves with
  the horizon when the car pitches, so the fit has, per block of ``LOOM_BLOCK_PX`` and
  component, a constant and a multiple of the camera's pitch (:func:`_looming`). Measured on
  the simulator's car clips: without them every car said "cannot tell", even from exact flows,
  and the same clips without the forward drive answered.

Per cell of 10x10 grid points (40x40 work pixels), s is the median of the per-point sums (so
each point's own parallax cancels before the median), over points whose two flows pass the
forward-backward check on textured ground. The fit is Cauchy IRLS with one noise scale (from
the fit at ``SCALE_GAMMA``) for every candidate; candidates whose cost is significantly above
the best are excluded by a paired t-test over blocks of frames (as in
:mod:`rsfix.methods.flow.readout`). The estimate is the best candidate, with the run of
candidates not excluded around it as its interval. It is reported when the interval is at most
``MAX_WIDTH`` wide, or when it is wider but bounded on both sides (the footage rejects both 0
and 1.0, the fallback, so its best fit is the better number to correct with); otherwise
"cannot tell". It is also "cannot tell" when the second differences hardly stand above their
noise (``MIN_SIGNAL``): a global-shutter zoom (ffmpeg's mandelbrot) otherwise got 0.45.

Accuracy (simulator, docs/flow-method.md "Estimating the readout"): it answers on a minority
of smooth-motion clips (walking, turning pans; since the looming terms some car clips), and
then mostly within 0.05; intervals of 0.1-0.6. So its value is reported as approximate, with
its interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import sparse
from scipy.interpolate import BSpline

CELL = 10  # grid points per cell side (40 work px; 5 answered 1 clip more of 12 held out, at 2.5x the time)
MIN_CELL_SHARE = 0.2  # cells with a smaller share of consistent, textured points are dropped
KNOT = 0.5  # frame periods between the rotation spline's knots
ROUGHNESS = 1e-3  # penalty on the spline's third differences, relative to the data term
ANCHOR = 0.3  # weight of the first differences in the fit (times their noise ratio), see the docstring
RIDGE = 1e-9  # numerical floor only
CAUCHY = 2.0  # Cauchy scale, noise standard deviations
IRLS_ITERS = 2
SCALE_GAMMA = 0.6  # readout at which the noise scale is measured (one scale for every candidate)
COARSE = np.round(np.arange(0.0, 1.0 + 1e-9, 0.05), 4)  # candidate readouts, refined by REFINE
REFINE = 0.025
BLOCK = 3  # frames per block of the paired test
T_CRIT = 3.0
MAX_WIDTH = 0.4  # widest interval still reported (as an approximate value)
MIN_FRAMES = 8  # second differences a run needs to be fitted
WINDOW_FRAMES = 32  # centre frames per separately fitted window
MIN_SIGNAL = 3.0  # median |second difference| over the fit's noise scale below which nothing is told
LOOM_BLOCK_PX = 40  # work pixels per side of the blocks with their own looming terms (frame_cells' cells at 4 px)
# View expansion (expansion_px, work px per frame at 320 columns) from which the camera counts as driving forward.
# Measured on the simulator: cars 5.2-21.8 on 37 of 38 clips (one 2.4); walks 0.2-2.1, pans -2.0-3.3, steady
# pans -3.0-1.2.
DRIVE_EXPANSION_PX = 4.0


@dataclass
class SecondDifferences:
    """Per-cell second differences of flow (module docstring), one row per (frame, cell).

    Attributes:
        frame: [M] int, the centre frame k (index in the given frames, runs included).
        run: [M] int, which run of consecutive frames the row belongs to.
        xy: [M, 2] float64 cell centre (x, y) in frame k, work pixels.
        fwd, back: [M, 2] float64 median flow from frame k to k + 1 and to k - 1, work pixels.
        second: [M, 2] float64 median over the cell's points of fwd + back, work pixels.
        weight: [M] share of the cell's points that are usable, in (0, 1].
        height, width: size of the work frames; focal: focal length in work pixels.
    """

    frame: np.ndarray
    run: np.ndarray
    xy: np.ndarray
    fwd: np.ndarray
    back: np.ndarray
    second: np.ndarray
    weight: np.ndarray
    height: int
    width: int
    focal: float

    @staticmethod
    def empty(height: int, width: int, focal: float) -> SecondDifferences:
        z2 = np.zeros((0, 2))
        return SecondDifferences(np.zeros(0, int), np.zeros(0, int), z2, z2, z2, z2, np.zeros(0), height, width, focal)


def consistent(flow: np.ndarray, back: np.ndarray, xx: np.ndarray, yy: np.ndarray, max_px: float) -> np.ndarray:
    """bool at grid points (xx, yy): ``flow`` sampled there (given as [n, m, 2]) lands inside the
    frame and ``back`` (hxwx2, the reverse flow) brings it back within ``max_px``."""
    h, w = back.shape[:2]
    lx, ly = xx + flow[..., 0], yy + flow[..., 1]
    fb = cv2.remap(back, lx, ly, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(1e4, 1e4))
    ok = np.hypot(flow[..., 0] + fb[..., 0], flow[..., 1] + fb[..., 1]) < max_px
    return ok & (lx >= 0) & (lx <= w - 1) & (ly >= 0) & (ly <= h - 1)


def frame_cells(
    to_next: np.ndarray,
    next_back: np.ndarray,
    to_prev: np.ndarray,
    prev_back: np.ndarray,
    textured: np.ndarray,
    grid_step: int,
    max_px: float,
) -> tuple[np.ndarray, ...]:
    """Cell records of one centre frame from its flows to both neighbours (hxwx2 float32 work pixels).

    ``to_next``: frame k -> k + 1, ``next_back``: k + 1 -> k (checks it); ``to_prev``: k -> k - 1,
    ``prev_back``: k - 1 -> k. ``textured``: [h, w] bool. Returns xy [C, 2], fwd [C, 2], back
    [C, 2], second [C, 2], weight [C] of the cells with at least MIN_CELL_SHARE usable points.
    """
    h, w = to_next.shape[:2]
    ys = np.arange(grid_step // 2, h, grid_step)
    xs = np.arange(grid_step // 2, w, grid_step)
    ny, nx = len(ys) // CELL, len(xs) // CELL
    ys, xs = ys[: ny * CELL], xs[: nx * CELL]
    yy, xx = np.meshgrid(ys.astype(np.float32), xs.astype(np.float32), indexing="ij")
    fp, fm = to_next[ys][:, xs], to_prev[ys][:, xs]
    ok = consistent(fp, next_back, xx, yy, max_px) & consistent(fm, prev_back, xx, yy, max_px) & textured[ys][:, xs]

    def cells(a: np.ndarray) -> np.ndarray:  # [ny*CELL, nx*CELL, ...] -> [ny*nx, CELL*CELL, ...]
        a = a.reshape(ny, CELL, nx, CELL, *a.shape[2:]).swapaxes(1, 2)
        return a.reshape(ny * nx, CELL * CELL, *a.shape[4:])

    okc = cells(ok)
    n = okc.sum(1)
    keep = n >= max(1.0, MIN_CELL_SHARE * CELL * CELL)
    if not keep.any():
        z = np.zeros((0, 2))
        return z, z, z, z, np.zeros(0)
    ok_k = okc[keep]
    pos = np.stack([xx, yy], -1)
    xy = (cells(pos)[keep] * ok_k[..., None]).sum(1) / n[keep][:, None]
    fwd = _masked_median(cells(fp)[keep], ok_k)
    back = _masked_median(cells(fm)[keep], ok_k)
    second = _masked_median(cells(fp)[keep] + cells(fm)[keep], ok_k)
    return xy, fwd, back, second, n[keep] / (CELL * CELL)


def _masked_median(values: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """[C, 2] median over axis 1 of values [C, P, 2] where ok [C, P] (at least one per row).

    Sorting with the masked entries pushed to the end (np.nanmedian is ~10x slower here)."""
    v = np.where(ok[..., None], values, np.inf)
    v.sort(axis=1)
    n = ok.sum(1)
    lo, hi = (n - 1) // 2, n // 2
    rows = np.arange(len(v))[:, None]
    axes = np.arange(v.shape[2])[None, :]
    return 0.5 * (v[rows, lo[:, None], axes] + v[rows, hi[:, None], axes])


def _bspline(t: np.ndarray, lo: float, hi: float, knot: float = KNOT) -> sparse.csr_matrix:
    """Sparse cubic B-spline design [len(t), K] on [lo, hi], knots about every ``knot`` periods."""
    n = max(1, int(math.ceil((hi - lo) / knot - 1e-9)))
    step = (hi - lo) / n
    knots = lo + step * np.arange(-3, n + 4)
    return BSpline.design_matrix(np.clip(t, lo, hi), knots, 3, extrapolate=True).tocsr()


def _jacobian(xy: np.ndarray, height: int, width: int, focal: float) -> np.ndarray:
    """[M, 2, 3] pixel motion per small rotation (pitch, yaw, roll; rad) at pixels xy [M, 2]."""
    x = (xy[:, 0] - (width - 1) / 2.0) / focal
    y = (xy[:, 1] - (height - 1) / 2.0) / focal
    ju = np.stack([x * y, -(1 + x * x), y], -1)
    jv = np.stack([1 + y * y, -x * y, -x], -1)
    return np.stack([ju, jv], 1) * focal


@dataclass
class _Run:
    """One run of consecutive frames: what its fit needs for every candidate readout.

    Rows of the least-squares problem are the horizontal components of all cells, then the
    vertical ones (``target`` and ``weight`` [2M] in that order)."""

    frame: np.ndarray  # [M] centre frame of each cell
    rows: tuple[np.ndarray, np.ndarray, np.ndarray]  # u, u+, u- as fractions of the height
    jac_next: np.ndarray  # [M, 2, 3] at the midpoint of the flow to the next frame
    jac_prev: np.ndarray  # [M, 2, 3] at the midpoint of the flow to the previous frame
    target: np.ndarray
    weight: np.ndarray

    first: np.ndarray  # [2M] fwd - back, the first differences that anchor the slow part of Theta
    looming: sparse.csr_matrix  # [2M, L] the looming terms' columns of the second differences (_looming)

    def design(self, gamma: float, step: float) -> tuple[sparse.csr_matrix, sparse.csr_matrix]:
        """[2M, 3K + L] sparse each: the second difference of each cell per spline coefficient
        (module docstring) and per looming term, and its first difference fwd - back (for the
        anchor; zero on the looming terms)."""
        u, up, um = self.rows
        k = self.frame * step
        t, tp, tm = k + gamma * u, k + step + gamma * up, k - step + gamma * um
        lo, hi = float(self.frame.min() - 1) * step, float(self.frame.max() + 2) * step
        b0 = _bspline(t, lo, hi)
        dp, dm = _bspline(tp, lo, hi) - b0, _bspline(tm, lo, hi) - b0
        nxt = [[sparse.diags(self.jac_next[:, c, a]) @ dp for a in range(3)] for c in range(2)]
        prv = [[sparse.diags(self.jac_prev[:, c, a]) @ dm for a in range(3)] for c in range(2)]
        second = sparse.bmat([[n + p for n, p in zip(rn, rp)] for rn, rp in zip(nxt, prv)], format="csr")
        first = sparse.bmat([[n - p for n, p in zip(rn, rp)] for rn, rp in zip(nxt, prv)], format="csr")
        # The looming terms enter the second differences only (the first differences anchor Theta).
        blank = sparse.csr_matrix((first.shape[0], self.looming.shape[1]))
        return sparse.hstack([second, self.looming], format="csr"), sparse.hstack([first, blank], format="csr")


def _runs(sd: SecondDifferences) -> list[_Run]:
    """The windows fitted separately: each run of consecutive frames cut into windows of about
    WINDOW_FRAMES centre frames (runs with fewer than MIN_FRAMES are left out)."""
    out = []
    for r in np.unique(sd.run):
        in_run = sd.run == r
        frames = np.unique(sd.frame[in_run])
        if len(frames) < MIN_FRAMES:
            continue
        parts = max(1, round(len(frames) / WINDOW_FRAMES))
        edges = np.linspace(0, len(frames), parts + 1).round().astype(int)
        for a, b in zip(edges[:-1], edges[1:]):
            out.append(_run(sd, in_run & (sd.frame >= frames[a]) & (sd.frame <= frames[b - 1])))
    return out


def _run(sd: SecondDifferences, sel: np.ndarray) -> _Run:
    xy, fwd, back = sd.xy[sel], sd.fwd[sel], sd.back[sel]
    u = (xy[:, 1] + 0.5) / sd.height
    return _Run(
        sd.frame[sel],
        (u, u + fwd[:, 1] / sd.height, u + back[:, 1] / sd.height),
        _jacobian(xy + fwd / 2.0, sd.height, sd.width, sd.focal),
        _jacobian(xy + back / 2.0, sd.height, sd.width, sd.focal),
        sd.second[sel].T.reshape(-1),
        np.tile(sd.weight[sel], 2),
        (fwd - back).T.reshape(-1),
        _looming(sd.frame[sel], xy, fwd),
    )


def _looming(frame: np.ndarray, xy: np.ndarray, fwd: np.ndarray) -> sparse.csr_matrix:
    """[2M, 4B] nuisance columns of the second differences of one run (rows: the horizontal
    components, then the vertical ones): per block of LOOM_BLOCK_PX and component, a constant
    and a multiple of the camera's pitch.

    A forward drive does not cancel in the sum of the two flows: a road point's image speeds up
    as the camera nears it, by about the same amount at the same place of every frame while the
    speed holds (the road keeps its place in the view), and the horizon, and that amount with it,
    moves with the car's pitch. The pitch comes from the flows themselves: the running sum of
    the frames' median vertical flow to the next frame, less its linear trend, scaled to [-1, 1].
    Measured (docs/flow-method.md, "From smooth motion"): without these terms the simulator's car
    clips said "cannot tell" even from its exact flows.
    """
    block = np.floor(xy / LOOM_BLOCK_PX).astype(np.int64)
    _, index = np.unique(block[:, 1] * (int(block[:, 0].max()) + 1) + block[:, 0], return_inverse=True)
    frames, at = np.unique(frame, return_inverse=True)
    rate = np.array([np.median(fwd[at == i, 1]) for i in range(len(frames))])
    pitch = np.cumsum(rate)
    if len(frames) > 1:
        pitch = pitch - np.polyval(np.polyfit(frames.astype(np.float64), pitch, 1), frames)
    pitch = pitch / (np.abs(pitch).max() + 1e-9)
    m, b = len(frame), int(index.max()) + 1
    ind = sparse.csr_matrix((np.ones(m), (np.arange(m), index)), shape=(m, b))
    per_component = sparse.hstack([ind, sparse.diags(pitch[at]) @ ind], format="csr")
    return sparse.block_diag([per_component, per_component], format="csr")


def _penalty(ncols: int, axes: int = 3, order: int = 3) -> np.ndarray:
    """[ncols, ncols]: ``order``-th differences of each axis's spline coefficients (``axes`` equal blocks)."""
    d = np.diff(np.eye(ncols // axes), order, 0)
    return np.kron(np.eye(axes), d.T @ d)


def _irls(
    run: _Run, design: tuple[sparse.csr_matrix, sparse.csr_matrix], scale: float | None
) -> tuple[np.ndarray, float]:
    """Cauchy IRLS of the second differences on the spline, with the first differences as a
    weak anchor (ANCHOR) and the roughness penalty. Returns the second differences' residuals
    and their noise scale (``scale``, or measured when None)."""
    x2, x1 = design
    x = sparse.vstack([x2, x1], format="csr")
    y = np.concatenate([run.target, run.first])
    n2 = len(run.target)
    w0 = np.concatenate([run.weight, run.weight])
    wt = w0.copy()
    s2 = 1.0 if scale is None else scale
    s1 = 1.0
    spline = x.shape[1] - run.looming.shape[1]
    pen = np.zeros((x.shape[1], x.shape[1]))
    pen[:spline, :spline] = _penalty(spline)  # the looming terms are not smoothed
    r = y
    for it in range(IRLS_ITERS):
        ws = wt * np.concatenate([np.ones(n2), np.full(len(run.first), ANCHOR * (s2 / s1) ** 2)])
        xw = sparse.diags(ws) @ x
        a = (x.T @ xw).toarray()
        # The roughness is relative to the spline's own data term, whatever the looming terms hold.
        data = np.trace(a[:spline, :spline])
        a += ROUGHNESS * data / np.trace(pen) * pen + RIDGE * np.trace(a) / a.shape[0] * np.eye(a.shape[0])
        beta = np.linalg.solve(a, xw.T @ y)
        r = y - x @ beta
        if scale is None:
            s2 = 1.4826 * float(np.median(np.abs(r[:n2][run.weight > 0]))) + 1e-9
        s1 = 1.4826 * float(np.median(np.abs(r[n2:][run.weight > 0]))) + 1e-9
        wt = w0 / (1.0 + (r / (CAUCHY * np.concatenate([np.full(n2, s2), np.full(len(run.first), s1)]))) ** 2)
    return r[:n2], s2


def _noise(run: _Run, step: float) -> float:
    """The run's noise scale: robust spread of the second differences' residual at SCALE_GAMMA."""
    return _irls(run, run.design(SCALE_GAMMA, step), None)[1]


def _run_costs(run: _Run, step: float, gammas: np.ndarray, scale: float) -> np.ndarray:
    """Robust cost [G, F] of each candidate per centre frame of one run (one noise scale)."""
    frames, index = np.unique(run.frame, return_inverse=True)
    out = []
    for g in gammas:
        r, _ = _irls(run, run.design(float(g), step), scale)
        c = run.weight * np.log1p((r / (CAUCHY * scale)) ** 2)
        out.append(np.bincount(np.tile(index, 2), c, len(frames)))
    return np.stack(out)


def t_stats(costs: np.ndarray, best: int) -> np.ndarray:
    """Paired t statistic [G] of every candidate's cost against ``best`` (costs [G, F]), over
    blocks of BLOCK consecutive frames (neighbouring frames share flows)."""
    g, p = costs.shape
    nblk = max(2, p // BLOCK) if p >= 2 * BLOCK else p
    size = p // nblk
    blocks = costs[:, : nblk * size].reshape(g, nblk, size).sum(2)
    diff = blocks - blocks[best]
    se = diff.std(1, ddof=1) / math.sqrt(nblk)
    return diff.mean(1) / np.maximum(se, 1e-9 * (np.abs(diff).mean() + 1e-12))


@dataclass(frozen=True)
class SmoothEstimate:
    """value: best readout or None ("cannot tell"); interval (lo, hi); frames: frames fitted;
    profile [G, 2] (gamma, t statistic)."""

    value: float | None
    interval: tuple[float, float]
    frames: int
    profile: np.ndarray


def estimate_smooth(sd: SecondDifferences, frame_step: int = 1) -> SmoothEstimate:
    """The readout from smooth motion (module docstring), or None with the interval (0, 1)."""
    step = float(frame_step)
    # Only windows whose acceleration stands clearly above the flow noise are fitted: a steady
    # opening must not dilute a turning middle, and noise alone says nothing reliable
    # (measured: a global-shutter zoom, ffmpeg's mandelbrot, then gave a confident 0.45).
    runs, scales = [], []
    for run in _runs(sd):
        scale = _noise(run, step)
        if float(np.median(np.abs(run.target))) >= MIN_SIGNAL * scale:
            runs.append(run)
            scales.append(scale)
    if not runs:
        return SmoothEstimate(None, (0.0, 1.0), 0, np.zeros((0, 2)))
    costs = np.concatenate([_run_costs(run, step, COARSE, sc) for run, sc in zip(runs, scales)], 1)
    grid = COARSE
    best = float(grid[int(np.argmin(costs.sum(1)))])
    more = np.array([g for g in (best - REFINE, best + REFINE) if 0.0 <= g <= 1.0])
    if len(more):
        grid = np.concatenate([grid, more])
        extra = [_run_costs(run, step, more, sc) for run, sc in zip(runs, scales)]
        costs = np.concatenate([costs, np.concatenate(extra, 1)])
        order = np.argsort(grid)
        grid, costs = grid[order], costs[order]
    best_i, lo, hi, t = profile_interval(costs)
    if best_i < 0:
        return SmoothEstimate(None, (0.0, 1.0), costs.shape[1], np.zeros((0, 2)))
    return decide(grid, best_i, lo, hi, t, costs.shape[1])


def expansion_px(sd: SecondDifferences) -> float:
    """How fast the view expands, work pixels per frame: per centre frame, an affine fit to its
    cells' image velocity (fwd - back) / 2, whose divergence times half the width is the outward
    speed at the left and right edges; the median over frames with at least 6 cells (0 if none).

    A forward drive expands the view (a road point moves away from the centre as the camera
    nears it); a rotation moves every point alike, to first order, and does not.
    """
    centre = np.array([(sd.width - 1) / 2.0, (sd.height - 1) / 2.0])
    rates = []
    for k in np.unique(sd.frame):
        at = sd.frame == k
        if at.sum() < 6:
            continue
        design = np.concatenate([np.ones((int(at.sum()), 1)), sd.xy[at] - centre], 1)
        coef = np.linalg.lstsq(design, (sd.fwd[at] - sd.back[at]) / 2.0, rcond=None)[0]  # [3, 2]
        rates.append((coef[1, 0] + coef[2, 1]) * sd.width / 2.0)
    return float(np.median(rates)) if rates else 0.0


def best_fit(est: SmoothEstimate) -> tuple[float, tuple[float, float]] | None:
    """The best candidate of an estimate's profile and the hull of those the paired test does
    not exclude (t < T_CRIT), whether or not the estimate told a value; None without a profile."""
    if len(est.profile) == 0:
        return None
    grid, t = est.profile[:, 0], est.profile[:, 1]
    kept = grid[t < T_CRIT]
    return round(float(grid[int(np.argmin(t))]), 4), (float(kept.min()), float(kept.max()))


def profile_interval(costs: np.ndarray) -> tuple[int, int, int, np.ndarray]:
    """(best, lo, hi, t) of candidate costs [G, F] (one row per readout, ascending): the best
    candidate, the first and last candidates that the paired test does not exclude (all of them,
    not only the run around the best: a second basin that fits as well widens the interval;
    measured: a pan at 0.625 read "0.95 (0.75-1.00)" with t 1.7 at 0, beyond a ridge of t 3-3.4),
    and the t statistics [G]. best is -1 when there are too few frames for the test."""
    if costs.shape[1] < 2 * BLOCK:
        return -1, 0, len(costs) - 1, np.zeros(len(costs))
    best = int(np.argmin(costs.sum(1)))
    t = t_stats(costs, best)
    ok = np.flatnonzero(t < T_CRIT)
    return best, int(ok[0]), int(ok[-1]), t


def decide(grid: np.ndarray, best: int, lo: int, hi: int, t: np.ndarray, frames: int) -> SmoothEstimate:
    """The estimate from a profile over readouts ``grid`` [G]: the best candidate's value when
    its interval grid[lo]..grid[hi] is informative, else None with (0, 1)."""
    interval = (float(grid[lo]), float(grid[hi]))
    profile = np.stack([grid, t], 1)
    # A narrow interval is a value; so is a wide one that the footage bounds on both sides (it
    # rejects both 0 and 1.0, the fallback), whose best fit beats falling back to 1.0.
    narrow = interval[1] - interval[0] <= MAX_WIDTH and not (lo == 0 and hi == len(grid) - 1)
    bounded = lo > 0 and hi < len(grid) - 1
    if not (narrow or bounded):
        return SmoothEstimate(None, (0.0, 1.0), frames, profile)
    return SmoothEstimate(round(float(grid[best]), 4), interval, frames, profile)


__all__ = [
    "SecondDifferences",
    "SmoothEstimate",
    "best_fit",
    "decide",
    "estimate_smooth",
    "expansion_px",
    "frame_cells",
    "profile_interval",
]
