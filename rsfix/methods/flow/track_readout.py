"""The readout from smooth camera motion, second way: point tracks through a window of frames.

:mod:`rsfix.methods.flow.smooth_readout` reads gamma from second differences of flow (fwd +
back of one frame). This module follows points along the flows instead and fits their first
differences, which carry about ten times the signal (the readout's row pattern itself, gamma
times the acceleration, rather than its change from frame to frame), at the price of having to
model parallax. :mod:`rsfix.methods.flow.readout` asks it where the second differences cannot
tell although they show an acceleration (ungated, it read a global-shutter zoom as 0.35).
Timing as in :mod:`rsfix.methods.flow.timing`: row y of frame k (H rows) is read at
``t = k + gamma * y / H`` frame periods.

The model
---------
A grid of points on texture is followed from frame to frame along the DIS flows
(forward-backward checked; a new grid every ``SEED_EVERY`` frames, each track at most
``TRACK_LEN`` steps). Step k of track j moves from pixel p (row time t) to p' (row time t') by

    d = R(m) [Theta(t') - Theta(t)]  +  c_j  +  a_j (m - centre) / LOOM_SCALE  [ + b_j P(t', t) ]

* ``Theta(t)``: one camera rotation trajectory (pitch, yaw, roll) per window, the cubic
  B-spline of the second-difference fit (a knot every half frame period, a light
  third-difference penalty); R the small-rotation Jacobian at the step's midpoint m.
* ``c_j``: a constant 2-D offset per track: the translation parallax of a camera moving at a
  steady velocity is the same on every step of a track, whatever the point's unknown depth
  (and so is an object moving at a steady speed).
* ``a_j``: a looming term per track (forward motion: parallax grows with the distance from the
  centre, in proportion to the point's inverse depth).
* ``b_j P``: a translation that changes within the window (walking bob and sway, a car's
  bounce), whose parallax differs per point: a sideways and vertical camera path P (a spline,
  knot every ``PATH_KNOT`` periods) times a free inverse depth b_j per track. The path is
  found once per window, at ``SCALE_GAMMA``, and then held fixed: inverse depths from the
  tracks' mean flows (:func:`_track_depths`: the direction of travel that leaves one rotation
  explaining what parallax cannot touch), the path fitted with them, the depths refitted as
  free coefficients, and the path once more.

For fixed gamma the fit is linear: the per-track terms are eliminated in closed form per track
and the spline is solved for; the readout is profiled over a grid, once without the path and
once with it. The value is the best readout without the path; the interval is the hull of both
models' intervals, and the model with the path must not exclude the value, else "cannot tell".
Why both: on simulated walks the model without the path was confidently wrong (0.50, interval
0.35-0.55, for a readout of 0.83) where the bob's parallax misled it. The model with the path
is no estimator on its own: a free depth per track times a free path can take up part of the
readout's own row pattern (depths that follow the rows), and a path held fixed pulls its
profile toward the readout it was fitted at (measured on exact tracks: 0.5-0.6 for 0.7), so
its best readout is not compared, only its interval.
Refitting the path per candidate, or the depths from the mean flows alone, did not repair it
(docs/flow-method.md).

* A constant velocity leaves d the same on every step of a track: absorbed by c_j, so the
  profile is flat. Windows whose rotation hardly changes along the tracks (``MIN_SIGNAL``:
  steady pans, drone vibration too fast for the spline) are not fitted.
* Two frames have no track of two steps: the real pairs never get here.

Weights: Cauchy IRLS at ``SCALE_GAMMA`` (independent motion and bad tracks are outliers), then
the same weights and noise scale for every candidate. Candidates whose cost is significantly
above the best are excluded by the paired t-test over blocks of frames; the estimate is the
best candidate, with the run not excluded around it as its interval, reported as in
:func:`rsfix.methods.flow.smooth_readout.decide`.

Accuracy and cost: docs/flow-method.md "From point tracks".
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import sparse

from rsfix.methods.flow.smooth_readout import (
    CAUCHY,
    KNOT,
    MIN_FRAMES,
    ROUGHNESS,
    SCALE_GAMMA,
    WINDOW_FRAMES,
    SmoothEstimate,
    _bspline,
    _jacobian,
    _penalty,
    decide,
    profile_interval,
)

TRACK_STEP = 12  # work pixels between seeded points (27x20 at 320x240; 8 answered no more clips, 1.5x the time)
SEED_EVERY = 8  # frames between seed grids
TRACK_LEN = 24  # steps a track is followed at most (longer: no more answers, more time)
MIN_STEPS = 4  # steps a track needs to enter the fit
RIDGE = 1e-6  # fixes the spline's constant (no step sees it) and its weakest directions
IRLS_ITERS = 3
COARSE = np.round(np.arange(0.0, 1.0 + 1e-9, 0.1), 4)  # candidate readouts, refined around the best by REFINE
REFINE = (0.05, 0.025)
MAX_WINDOWS = 2  # windows fitted at most (those with the most signal)
MIN_SIGNAL = 3.0  # rotation signal along the tracks over the noise scale below which nothing is told
LOOM_SCALE = 10.0  # the looming column's unit (work pixels), for conditioning only
PATH_KNOT = 1.0  # frame periods between the translation path's knots
PATH_ROUNDS = 1  # refits of the depths and the path (alternating least squares)
PATH_ROUGHNESS = 1e-3  # its second-difference penalty, relative to the rotation's


@dataclass
class Tracks:
    """Steps of point tracks through runs of consecutive work frames, one row per step.

    Attributes:
        track: [M] int, the track of the step (tracks never cross runs).
        frame: [M] int, the step's first frame k (index in the given frames, runs included).
        xy: [M, 2] float64 point (x, y) in frame k, work pixels.
        flow: [M, 2] float64 its DIS flow to frame k + 1, work pixels.
        height, width: size of the work frames; focal: focal length in work pixels.
    """

    track: np.ndarray
    frame: np.ndarray
    xy: np.ndarray
    flow: np.ndarray
    height: int
    width: int
    focal: float


class TrackBuilder:
    """Follows a grid of points along the flows of consecutive pairs, pair by pair (flat memory:
    only the points and their steps are kept, never the flows).

    ``add(k, fwd, back, textured)`` takes the pair k -> k + 1 (hxwx2 float32 work pixels: the flow
    from frame k and the one back from frame k + 1) and frame k's texture mask ([h, w] bool:
    points are seeded on texture only); ``cut()`` ends every track (a new run of frames)."""

    def __init__(self, height: int, width: int, focal: float, fb_px: float) -> None:
        self.height, self.width, self.focal, self.fb_px = height, width, focal, fb_px
        ys = np.arange(TRACK_STEP // 2, height, TRACK_STEP, dtype=np.float32)
        xs = np.arange(TRACK_STEP // 2, width, TRACK_STEP, dtype=np.float32)
        yy, xx = np.meshgrid(ys, xs, indexing="ij")
        self._grid = np.stack([xx.ravel(), yy.ravel()], 1)
        self._pos = np.zeros((0, 2), np.float32)  # live points in the current frame
        self._ids = np.zeros(0, np.int64)
        self._age = np.zeros(0, np.int64)
        self._next_id = 0
        self._run_start: int | None = None
        self._steps: list[tuple[np.ndarray, ...]] = []

    def cut(self) -> None:
        self._pos, self._ids, self._age = self._pos[:0], self._ids[:0], self._age[:0]
        self._run_start = None

    def add(self, k: int, fwd: np.ndarray, back: np.ndarray, textured: np.ndarray) -> None:
        if self._run_start is None:
            self._run_start = k
        if (k - self._run_start) % SEED_EVERY == 0:
            g = self._grid
            on = textured[g[:, 1].astype(int), g[:, 0].astype(int)]
            n = int(on.sum())
            self._pos = np.concatenate([self._pos, g[on]])
            self._ids = np.concatenate([self._ids, self._next_id + np.arange(n)])
            self._age = np.concatenate([self._age, np.zeros(n, np.int64)])
            self._next_id += n
        if not len(self._pos):
            return
        p = self._pos
        f = cv2.remap(fwd, p[:, :1], p[:, 1:], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1, 2)
        q = p + f
        b = cv2.remap(back, q[:, :1], q[:, 1:], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1, 2)
        h, w = self.height, self.width
        ok = np.hypot(f[:, 0] + b[:, 0], f[:, 1] + b[:, 1]) < self.fb_px
        ok &= (q[:, 0] >= 0) & (q[:, 0] <= w - 1) & (q[:, 1] >= 0) & (q[:, 1] <= h - 1)
        steps = (self._ids[ok], np.full(int(ok.sum()), k), p[ok].astype(np.float64), f[ok].astype(np.float64))
        self._steps.append(steps)
        keep = ok & (self._age + 1 < TRACK_LEN)
        self._pos, self._ids, self._age = q[keep], self._ids[keep], self._age[keep] + 1

    def tracks(self) -> Tracks:
        """The steps so far, tracks with fewer than MIN_STEPS steps left out."""
        if not self._steps:
            z2 = np.zeros((0, 2))
            return Tracks(np.zeros(0, np.int64), np.zeros(0, np.int64), z2, z2, self.height, self.width, self.focal)
        ids, frame, xy, flow = (np.concatenate(a) for a in zip(*self._steps))
        _, inv, cnt = np.unique(ids, return_inverse=True, return_counts=True)
        keep = cnt[inv] >= MIN_STEPS
        return Tracks(ids[keep], frame[keep], xy[keep], flow[keep], self.height, self.width, self.focal)


class _Window:
    """One window of frames: the rows of its least-squares problem and what every candidate
    readout shares (the per-track terms' design, the robust weights once measured).

    Rows are the horizontal components of all steps, then the vertical ones."""

    def __init__(self, tr: Tracks, sel: np.ndarray, step: float) -> None:
        _, self.track = np.unique(tr.track[sel], return_inverse=True)
        self.xy, self.flow, self.frame = tr.xy[sel], tr.flow[sel], tr.frame[sel]
        self.height, self.width, self.focal, self.step = tr.height, tr.width, tr.focal, step
        self.n_tracks = int(self.track.max()) + 1 if len(self.track) else 0
        self.mid = self.xy + self.flow / 2.0
        self.jac = _jacobian(self.mid, tr.height, tr.width, tr.focal)
        self.target = self.flow.T.reshape(-1)
        centre = np.array([(tr.width - 1) / 2.0, (tr.height - 1) / 2.0])
        m = len(self.track)
        loom = ((self.mid - centre) / LOOM_SCALE).T.reshape(-1)
        self.columns = [np.repeat([1.0, 0.0], m), np.repeat([0.0, 1.0], m), loom]  # per-track terms, [2M] each
        self.weight = np.ones(2 * m)
        self.scale = 1.0
        self.path: np.ndarray | None = None  # [2M] parallax of the translation path per unit depth

    def _times(self, gamma: float) -> tuple[np.ndarray, np.ndarray, float, float]:
        k = self.frame * self.step
        t1 = k + gamma * (self.xy[:, 1] + 0.5) / self.height
        t2 = k + self.step + gamma * (self.xy[:, 1] + self.flow[:, 1] + 0.5) / self.height
        return t1, t2, float(self.frame.min() - 1) * self.step, float(self.frame.max() + 2) * self.step

    def design(self, gamma: float) -> sparse.csr_matrix:
        """[2M, 3K]: each step's rotation increment R(m) [Theta(t') - Theta(t)] per spline coefficient."""
        t1, t2, lo, hi = self._times(gamma)
        d = _bspline(t2, lo, hi, KNOT) - _bspline(t1, lo, hi, KNOT)
        blocks = [[sparse.diags(self.jac[:, c, a]) @ d for a in range(3)] for c in range(2)]
        return sparse.bmat(blocks, format="csr")

    def path_design(self, gamma: float, rho: np.ndarray) -> sparse.csr_matrix:
        """[2M, 2K']: each step's parallax rho_j f [P(t') - P(t)] of a sideways and vertical
        camera path P (a spline, knots every PATH_KNOT periods), per path coefficient."""
        t1, t2, lo, hi = self._times(gamma)
        d = _bspline(t2, lo, hi, PATH_KNOT) - _bspline(t1, lo, hi, PATH_KNOT)
        d = sparse.diags(rho[self.track] * self.focal) @ d
        z = sparse.csr_matrix(d.shape)
        return sparse.bmat([[d, z], [z, d]], format="csr")

    def _terms(self, with_path: bool) -> sparse.csr_matrix:
        cols = self.columns + ([self.path] if with_path and self.path is not None else [])
        q, m2 = len(cols), len(self.target)
        rows = np.tile(np.arange(m2), q)
        tj = np.tile(self.track, 2)
        idx = np.concatenate([tj * q + i for i in range(q)])
        return sparse.csr_matrix((np.concatenate(cols), (rows, idx)), shape=(m2, self.n_tracks * q))

    def solve(
        self, gamma: float, rho: np.ndarray | None = None, with_path: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Weighted least squares at ``gamma`` with the current weights. ``rho``: per-track
        inverse depths for a translation path fitted beside the rotation; ``with_path``: the
        window's fixed path (:meth:`fit_path`) as one more per-track term (its depth free).
        Returns (residuals [2M], the rotation's part of the fit [2M] that the per-track terms
        cannot absorb, the global coefficients, the per-track terms [tracks, terms])."""
        x = self.design(gamma)
        nrot = x.shape[1]
        pen = _penalty(nrot, 3, 3)
        if rho is not None:
            xp = self.path_design(gamma, rho)
            pp = PATH_ROUGHNESS * _penalty(xp.shape[1], 2, 2)
            pen = np.block([[pen, np.zeros((pen.shape[0], pp.shape[1]))], [np.zeros((pp.shape[0], pen.shape[1])), pp]])
            x = sparse.hstack([x, xp], format="csr")
        z, wt, y = self._terms(with_path), self.weight, self.target
        q = z.shape[1] // max(1, self.n_tracks)
        wz = sparse.diags(wt) @ z
        ztz = (z.T @ wz).tocoo()
        blk = np.zeros((self.n_tracks, q, q))
        np.add.at(blk, (ztz.row // q, ztz.row % q, ztz.col % q), ztz.data)
        # A track that barely moves makes its looming term nearly its offset: a relative ridge.
        tr_blk = np.trace(blk, axis1=1, axis2=2)[:, None, None] / q
        inv = np.linalg.inv(blk + (1e-8 * tr_blk + 1e-12) * np.eye(q))
        # The per-track terms eliminated (Schur complement): with L_j L_j^T = inv_j per track,
        # u = L^T [Z^T W X] is a small dense matrix and u^T u a BLAS product (with sparse products
        # instead, the whole solve took 2.4x as long).
        chol = np.linalg.cholesky(inv)
        zx = (wz.T @ x).toarray().reshape(self.n_tracks, q, -1)
        zy = (wz.T @ y).reshape(self.n_tracks, q)
        u = np.einsum("tqr,tqp->trp", chol, zx).reshape(self.n_tracks * q, -1)
        uy = np.einsum("tqr,tq->tr", chol, zy).reshape(-1)
        a = (x.T @ (sparse.diags(wt) @ x)).toarray() - u.T @ u
        b = x.T @ (wt * y) - u.T @ uy
        zinv = _block_diag(inv)
        a += ROUGHNESS * np.trace(a) / np.trace(pen) * pen + RIDGE * np.trace(a) / a.shape[0] * np.eye(a.shape[0])
        beta = np.linalg.solve(a, b)
        fit = x @ beta
        terms = zinv @ (wz.T @ (y - fit))
        resid = y - fit - z @ terms
        rot = x[:, :nrot] @ beta[:nrot]
        return resid, rot - z @ (zinv @ (wz.T @ rot)), beta, terms.reshape(self.n_tracks, q)

    def reweight(self, gamma: float, with_path: bool = False) -> float:
        """Cauchy IRLS at ``gamma``: sets the weights and the noise scale; returns the signal,
        the rotation's robust spread along the tracks over the noise scale."""
        self.weight = np.ones_like(self.target)
        for _ in range(IRLS_ITERS):
            r, rot, _, _ = self.solve(gamma, with_path=with_path)
            self.scale = 1.4826 * float(np.median(np.abs(r))) + 1e-9
            self.weight = 1.0 / (1.0 + (r / (CAUCHY * self.scale)) ** 2)
        return 1.4826 * float(np.median(np.abs(rot))) / self.scale

    def fit_path(self, gamma: float) -> None:
        """The translation path of the window (walking bob, a car's bounce): per-track depths from
        the tracks' mean flows (:func:`_track_depths`), the path fitted beside the rotation with
        them, the depths refitted as free per-track terms, and the path once more. Sets ``path``."""
        rho = _track_depths(self)
        unit = np.ones(self.n_tracks)
        for it in range(PATH_ROUNDS + 1):
            _, _, beta, _ = self.solve(gamma, rho=rho)
            xp = self.path_design(gamma, unit)
            col = xp @ beta[-xp.shape[1] :]
            self.path = col / (np.abs(col).mean() + 1e-12)
            if it < PATH_ROUNDS:  # the depths again, as free per-track coefficients of that path
                rho = self.solve(gamma, with_path=True)[3][:, -1]
                rho = rho / (np.median(np.abs(rho)) + 1e-12)

    def costs(self, gammas: np.ndarray, with_path: bool = False) -> np.ndarray:
        """Robust cost [G, F] of each candidate per frame of the window (weights and scale fixed)."""
        frames, index = np.unique(self.frame, return_inverse=True)
        out = []
        for g in gammas:
            r = self.solve(float(g), with_path=with_path)[0]
            out.append(np.bincount(np.tile(index, 2), np.log1p((r / (CAUCHY * self.scale)) ** 2), len(frames)))
        return np.stack(out)


def _block_diag(blocks: np.ndarray) -> sparse.csr_matrix:
    """Sparse block-diagonal matrix of blocks [n, q, q]."""
    n, q, _ = blocks.shape
    ii, jj = np.meshgrid(np.arange(q), np.arange(q), indexing="ij")
    base = np.arange(n)[:, None, None] * q
    return sparse.csr_matrix((blocks.ravel(), ((base + ii).ravel(), (base + jj).ravel())), shape=(n * q, n * q))


def _track_depths(win: _Window) -> np.ndarray:
    """[tracks] relative inverse depth per track (sign and scale arbitrary), from the tracks' mean
    flows c_j = R(x_j) omega + rho_j T(x_j) v: for each translation direction v on a hemisphere
    grid, the part of c_j across T(x_j) v (free of parallax) fits one rotation omega; the best
    direction's along-parallax part, over |T v|, is rho_j."""
    nt, tj = win.n_tracks, win.track
    cnt = np.bincount(tj, None, nt) + 1e-12
    xy = np.stack([np.bincount(tj, win.mid[:, i], nt) for i in range(2)], 1) / cnt[:, None]
    c = np.stack([np.bincount(tj, win.flow[:, i], nt) for i in range(2)], 1) / cnt[:, None]
    jac = _jacobian(xy, win.height, win.width, win.focal)
    xh = (xy[:, 0] - (win.width - 1) / 2.0) / win.focal
    yh = (xy[:, 1] - (win.height - 1) / 2.0) / win.focal
    theta = np.linspace(0.0, np.pi / 2, 19)[1:]
    phi = np.linspace(-np.pi, np.pi, 73)[:-1]
    dirs = [np.array([0.0, 0.0, 1.0])]
    dirs += [np.array([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)]) for a in theta for b in phi]
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    scale = None
    for v in dirs:
        u = np.stack([-v[0] + xh * v[2], -v[1] + yh * v[2]], 1)
        n = u / (np.linalg.norm(u, axis=1, keepdims=True) + 1e-12)
        perp = np.stack([-n[:, 1], n[:, 0]], 1)
        a = np.einsum("ti,tij->tj", perp, jac)
        b = np.einsum("ti,ti->t", perp, c)
        wt = np.ones(nt)
        for _ in range(3):
            om = np.linalg.lstsq(a * wt[:, None], b * wt, rcond=None)[0]
            r = b - a @ om
            s = 1.4826 * float(np.median(np.abs(r))) + 1e-9
            wt = 1.0 / (1.0 + (r / (CAUCHY * s)) ** 2)
        scale = s if scale is None else scale
        cost = float(np.sum(np.log1p((r / (CAUCHY * scale)) ** 2)))
        if best is None or cost < best[0]:
            best = (cost, v, om)
    assert best is not None
    _, v, om = best
    u = np.stack([-v[0] + xh * v[2], -v[1] + yh * v[2]], 1)
    res = c - np.einsum("tij,j->ti", jac, om)
    rho = np.einsum("ti,ti->t", u, res) / (np.einsum("ti,ti->t", u, u) + 1e-12)
    return rho / (np.median(np.abs(rho)) + 1e-12)


def _windows(tr: Tracks, step: float) -> list[_Window]:
    """Windows of about WINDOW_FRAMES frames; a track crossing a window's edge is split there
    (each part keeps its own per-track terms); windows with fewer than MIN_FRAMES frames and
    track parts with fewer than MIN_STEPS steps are left out."""
    if not len(tr.frame):
        return []
    frames = np.unique(tr.frame)
    out = []
    # Runs of consecutive frames: tracks never cross a gap, so windows need not either.
    gaps = np.flatnonzero(np.diff(frames) > 1)
    for run in np.split(frames, gaps + 1):
        if len(run) < MIN_FRAMES:
            continue
        parts = max(1, round(len(run) / WINDOW_FRAMES))
        edges = np.linspace(0, len(run), parts + 1).round().astype(int)
        for a, b in zip(edges[:-1], edges[1:]):
            sel = (tr.frame >= run[a]) & (tr.frame <= run[b - 1])
            _, inv, cnt = np.unique(tr.track[sel], return_inverse=True, return_counts=True)
            idx = np.flatnonzero(sel)[cnt[inv] >= MIN_STEPS]
            sel = np.zeros_like(sel)
            sel[idx] = True
            if len(np.unique(tr.frame[sel])) >= MIN_FRAMES:
                out.append(_Window(tr, sel, step))
    return out


def estimate_tracks(tr: Tracks, frame_step: int = 1) -> SmoothEstimate:
    """The readout from smooth motion (module docstring), or None with the interval (0, 1)."""
    step = float(frame_step)
    # Only windows whose rotation changes clearly more than the flow noise are fitted: a steady
    # opening must not dilute a turning middle, and noise alone says nothing reliable.
    # The readout is one number per clip: the MAX_WINDOWS windows with the most signal carry it (cost).
    scored = [(w.reweight(SCALE_GAMMA), i, w) for i, w in enumerate(_windows(tr, step))]
    kept = sorted((sc for sc in scored if sc[0] >= MIN_SIGNAL), key=lambda sc: -sc[0])[:MAX_WINDOWS]
    wins = [w for _, _, w in sorted(kept, key=lambda sc: sc[1])]
    if not wins:
        return SmoothEstimate(None, (0.0, 1.0), 0, np.zeros((0, 2)))
    grid, base = COARSE, np.concatenate([w.costs(COARSE) for w in wins], 1)
    for half in REFINE:  # halve the step around the best candidate
        best = float(grid[int(np.argmin(base.sum(1)))])
        more = np.array([g for g in (best - half, best + half) if 0.0 <= g <= 1.0 and not np.isclose(grid, g).any()])
        if len(more):
            grid = np.concatenate([grid, more])
            base = np.concatenate([base, np.concatenate([w.costs(more) for w in wins], 1)])
    # The same with a translation path (walking bob, a car's bounce), whose parallax differs
    # per point and which the base model would misread: the interval holds both models' answers.
    for w in wins:
        w.fit_path(SCALE_GAMMA)
        w.reweight(SCALE_GAMMA, with_path=True)
    moving = np.concatenate([w.costs(grid, with_path=True) for w in wins], 1)
    order = np.argsort(grid)
    grid, base, moving = grid[order], base[order], moving[order]
    best_i, lo, hi, t = profile_interval(base)
    if best_i < 0:
        return SmoothEstimate(None, (0.0, 1.0), base.shape[1], np.zeros((0, 2)))
    _, lo2, hi2, t2 = profile_interval(moving)
    est = decide(grid, best_i, min(lo, lo2), max(hi, hi2), np.minimum(t, t2), base.shape[1])
    if not lo2 <= best_i <= hi2:
        # The model with the path rejects the value: parallax that changes within the window is
        # in play, and the value is not to be trusted (docs/flow-method.md).
        return SmoothEstimate(None, (0.0, 1.0), est.frames, est.profile)
    return est


__all__ = ["TrackBuilder", "Tracks", "estimate_tracks"]
