"""The flow method's ``wobble`` motion model: a fitted camera-rotation trajectory with vibration.

The constant-velocity model of :mod:`rsfix.methods.flow.timing` fails when the camera shakes
within a frame period (handheld or drone vibration, the "jello" of rolling-shutter video): two
frames then show a wobble that no constant image velocity describes (docs/hybrid.md,
"Headroom"). This module fits one camera-rotation trajectory to the pair instead,

    r(t) = omega (t - 1) + alpha (t - 1)^2 / 2 + p (sin wt - sin w) + q (cos wt - cos w),

a rotation vector (rad, camera axes x right, y down, z forward) over time t in frame periods
(r(1) = 0: the camera at the first scanline of the current frame), i.e. a smooth rotation with
angular acceleration plus one sinusoidal vibration of w = 2 pi f (f cycles per frame period)
with a phase and amplitude per axis. The camera is a pinhole with its principal point at the
image centre and, unless told, a focal length of one frame width (about 53 degrees across).
Only rotation is modelled: it moves the whole image alike whatever the depth, which is what
vibration does; translation parallax stays with the per-pixel optical flow.

Fitting, for one pair (``fit_wobble``):

1. Geometric fit to the DIS flows of both directions (points that pass the forward-backward
   check, on a grid of about ``FIT_POINTS`` per frame): Gauss-Newton with Huber weights for the
   smooth part (omega, alpha); then, linearised around it, a least-squares fit of the
   vibration (p, q, with a ridge) for every frequency of a grid over ``FREQ_RANGE``; the best
   frequency is refined by a full Gauss-Newton fit. Each pixel's match lies in a row read at
   its own time, so the predicted match is solved for its row time by fixed-point iteration
   (the lag between the two captures is 1 + gamma dy / H frame periods, not 1).
   A vibration that removes less than ``1 - FLOW_REJECT`` of the flow residual's cost is
   rejected here, before the (costlier) photometric steps.
2. DIS smooths the vibration's row-to-row motion away (the fitted amplitude comes out at about
   half the true one), so the vibration terms are refined photometrically: Gauss-Newton on
   the Huber-weighted difference between each frame and the other frame sampled at the
   model's matches (blurred grey images, about ``PHOTO_POINTS`` points per frame).
3. The vibration is kept only if it explains the images clearly better than the smooth
   model: photometric cost below ``ACCEPT_RATIO`` times the smooth model's, and lower by at
   least ``ACCEPT_GAIN`` per point (both costs after refining six parameters each). Otherwise
   ``freq`` is 0 and the flow method keeps its constant-velocity result: the fitted smooth
   rotation alone measured slightly worse than constant velocity (docs/flow-method.md).

The result enters the flow method as a correction of its per-pixel constant-velocity
undistortion flows (``wobble_extra``): for each pixel, the model's exact displacement to the
target time minus what the constant-velocity formula makes of the model's own flow. Where the
model is right and DIS measures it, the two constant-velocity terms cancel and the pixel moves
by the model; parallax measured by DIS is kept.

All of this is small dense algebra (12 parameters, a few thousand points): float32 torch on
the CPU (the 12x12 normal equations in float64), whatever device the caller uses elsewhere.
float32 measured 1.8x faster than float64 with the same results on the tuning pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from rsfix.methods.flow.geometry import sample
from rsfix.methods.flow.timing import displacement_to_target

FREQ_RANGE = (0.3, 4.6)  # cycles per frame period scanned for the vibration
FREQ_STEP = 0.05  # coarse scan; the best is refined to FREQ_STEP / 5
MIN_GAIN = 0.2  # frequencies whose lag-one gain 2 |sin(pi f)| is lower are not fitted (see _observable)
FIT_POINTS = 1500  # flow points per frame in the geometric fit
PHOTO_POINTS = 3000  # image points per frame in the photometric refinement
RIDGE = 1e6  # ridge on the vibration terms p, q (per rad^2; costs are in px^2 / 2)
HUBER_PX = 1.0  # Huber scale of the flow residuals, pixels
HUBER_GREY = 0.03  # Huber scale of the photometric residuals (grey levels in [0, 1])
PHOTO_BLUR = 1.0  # Gaussian sigma (pixels) of the grey images the refinement compares
GN_ITERS = 4
PHOTO_ITERS = 3
MATCH_ITERS = 2  # fixed-point iterations for the matched row's capture time
FB_PX = 1.0  # forward-backward error (pixels) above which a flow point is not fitted
ACCEPT_RATIO = 0.5
FLOW_REJECT = 0.8  # step 1 already rejects a vibration that leaves more than this share of the flow cost
ACCEPT_GAIN = 2e-5  # per fitted point and frame, in Huber cost units
COARSE_STRIDE = 3  # every this-th fitted point enters the coarse frequency scan
MAX_SKIP = 8  # pairs of a video left to constant velocity at most between two fits (VibrationSchedule)

_DT = torch.float32


@dataclass
class WobbleFit:
    """A fitted rotation trajectory (see the module docstring).

    Attributes:
        theta: [12] float32: omega, alpha, p, q (x, y, z each), rad and frame periods.
        freq: vibration frequency f in cycles per frame period; 0 means no vibration term.
        focal: focal length in pixels used by the fit.
        photo_cost: per-point photometric cost of the smooth model and of the vibration
            model (the acceptance test's inputs; nan when the fit was skipped).
        smooth: [12] float32, the smooth model the vibration was tested against (its
            vibration terms 0); None when the photometric test did not run.
    """

    theta: np.ndarray
    freq: float
    focal: float
    photo_cost: tuple[float, float] = (math.nan, math.nan)
    smooth: np.ndarray | None = None


@dataclass
class VibrationSchedule:
    """Which pairs of a video the vibration fit runs on (the fit is ~4x the rest of a pair's cost).

    Every pair while the fit finds vibration. After a pair without, the next 1, then 2, 4 and at
    most ``MAX_SKIP`` pairs are not fitted: they get constant velocity, which is what a fit that
    finds no vibration gives them too. Until the fit has found vibration once, a pair without
    leaves out ``MAX_SKIP`` pairs at once: the short gaps only retry soon after vibration was
    seen (a lull, a fit that missed it), and at a video's start they fitted 7 of 32 pairs
    instead of 4. Footage without vibration is therefore fitted on about one pair in
    ``MAX_SKIP + 1`` (its output is the same), and vibration that starts mid-clip is taken up
    within ``MAX_SKIP`` pairs (0.27 s at 30 fps). Two-frame inputs are always fitted.

    Attributes:
        skip: pairs still to leave out before the next fit.
        backoff: the last gap left out, in pairs (0 after a pair with vibration); the next
            pair without vibration doubles it, up to ``MAX_SKIP``.
        seen: whether a fit has found vibration yet.
    """

    skip: int = 0
    backoff: int = 0
    seen: bool = False

    def take(self) -> bool:
        """Whether the next pair is fitted (and count it)."""
        if self.skip > 0:
            self.skip -= 1
            return False
        return True

    def record(self, found: bool) -> None:
        """The outcome of a fit: vibration found (fit every pair) or not (leave the next gap out)."""
        self.seen = self.seen or found
        if found:
            self.backoff = 0
        else:
            self.backoff = min(MAX_SKIP, max(1, 2 * self.backoff)) if self.seen else MAX_SKIP
        self.skip = self.backoff


class _Camera:
    """Pinhole camera with RS row times; points are [N, 2] float32 (x, y) tensors."""

    def __init__(self, width: int, height: int, gamma: float, focal: float) -> None:
        self.h, self.gamma, self.f = height, gamma, focal
        self.cx, self.cy = (width - 1) / 2.0, (height - 1) / 2.0

    def ray(self, xy: torch.Tensor) -> torch.Tensor:
        one = torch.ones_like(xy[:, 0])
        return torch.stack([(xy[:, 0] - self.cx) / self.f, (xy[:, 1] - self.cy) / self.f, one], -1)

    def project(self, d: torch.Tensor) -> torch.Tensor:
        return torch.stack([self.f * d[:, 0] / d[:, 2] + self.cx, self.f * d[:, 1] / d[:, 2] + self.cy], -1)

    def time(self, y: torch.Tensor, frame: int) -> torch.Tensor:
        return frame + self.gamma * y / self.h


def rotate(r: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v [N, 3] by rotation vectors r [N, 3] (rad), Rodrigues' formula applied
    to the vectors directly (no 3x3 matrices: batched tiny matrix products are slow)."""
    angle = torch.sqrt((r * r).sum(-1, keepdim=True) + 1e-30)
    k = r / angle
    cos, sin = torch.cos(angle), torch.sin(angle)
    return v * cos + torch.cross(k, v, dim=-1) * sin + k * ((k * v).sum(-1, keepdim=True) * (1 - cos))


def rotation_vector(theta: torch.Tensor, t: torch.Tensor, w: float) -> torch.Tensor:
    """The trajectory r(t) [N, 3] at times t [N] for parameters theta [12] and w (rad per frame period)."""
    omega, alpha, p, q = theta.reshape(4, 3)
    dt = (t - 1.0)[:, None]
    sin, cos = (torch.sin(w * t) - math.sin(w))[:, None], (torch.cos(w * t) - math.cos(w))[:, None]
    return omega * dt + 0.5 * alpha * dt**2 + p * sin + q * cos


def _match(
    cam: _Camera,
    theta: torch.Tensor,
    w: float,
    xy: torch.Tensor,
    frame: int,
    y_other: torch.Tensor,
    eps: torch.Tensor | None = None,
) -> torch.Tensor:
    """Where pixels xy [N, 2] of ``frame`` appear in the other frame under the model: [N, 2].

    The other frame's row time depends on the row the point lands in, so it is solved by
    fixed-point iteration from the guess ``y_other`` [N]. ``eps`` [6] or [N, 6] (optional)
    offsets the rotation vector at the own and the other row time (for sensitivities).
    """
    r_own = rotation_vector(theta, cam.time(xy[:, 1], frame), w)
    if eps is not None:
        r_own = r_own + eps[..., :3]
    d = rotate(r_own, cam.ray(xy))
    y = y_other
    for _ in range(MATCH_ITERS):
        r_other = rotation_vector(theta, cam.time(y, 1 - frame), w)
        if eps is not None:
            r_other = r_other + eps[..., 3:]
        xy_other = cam.project(rotate(-r_other, d))
        y = xy_other[:, 1]
    return xy_other


def _angular(f: float) -> float:
    """w = 2 pi f in rad per frame period; any value when there is no vibration term (f = 0)."""
    return 2 * math.pi * f if f else 1.0


def _huber(r: torch.Tensor, scale: float) -> tuple[torch.Tensor, torch.Tensor]:
    """IRLS weights of residuals r [..., M] and their Huber cost [...] (summed over the last axis)."""
    a = r.abs()
    weight = torch.where(a < scale, torch.ones_like(a), scale / a)
    cost = torch.where(a < scale, 0.5 * a**2, scale * (a - 0.5 * scale)).sum(-1)
    return weight, cost


def _grid_points(h: int, w: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of a regular grid of about n points over an h x w image."""
    step = max(1, int(round(math.sqrt(h * w / n))))
    ys, xs = np.mgrid[step // 2 : h : step, step // 2 : w : step]
    return ys.ravel(), xs.ravel()


def _basis(t: torch.Tensor, w: float | torch.Tensor) -> torch.Tensor:
    """d r(t) / d theta per axis: [..., N, 4] (omega, alpha, p, q terms) at times t [N].

    ``w`` is one angular frequency or a tensor [F, 1] of them (then the result is [F, N, 4]).
    """
    w = torch.as_tensor(w, dtype=t.dtype)
    wt = w * t
    # expand_as, not torch.broadcast_shapes: its first call imports torch._refs (~0.5 s a process).
    dt = (t - 1.0).expand_as(wt)
    return torch.stack([dt, 0.5 * dt**2, torch.sin(wt) - torch.sin(w), torch.cos(wt) - torch.cos(w)], -1)


@dataclass
class _Linearised:
    """Matches of one frame's points under theta and their sensitivities.

    landed [N, 2]; s_own, s_other [N, 2, 3]: d landed / d (rotation vector at the own and at
    the other row time); t_own, t_other [N]: those times.
    """

    landed: torch.Tensor
    s_own: torch.Tensor
    s_other: torch.Tensor
    t_own: torch.Tensor
    t_other: torch.Tensor

    def jacobian(self, w: float | torch.Tensor) -> torch.Tensor:
        """d landed / d theta [..., N, 2, 12] for one w or [F, 1] of them (the other row time held
        fixed: it moves by ~speed / H per row)."""
        bo, bt = _basis(self.t_own, w), _basis(self.t_other, w)
        jac = (
            self.s_own[:, :, None, :] * bo[..., :, None, :, None]
            + self.s_other[:, :, None, :] * bt[..., :, None, :, None]
        )
        return jac.reshape(*bo.shape[:-1], 2, 12)


def _linearise(
    cam: _Camera, theta: torch.Tensor, w: float, xy: torch.Tensor, frame: int, y_other: torch.Tensor
) -> _Linearised:
    """Matches and their sensitivities to the rotation at both row times, by forward differences."""
    step = 1e-4  # rad: far below any motion, far above float32 rounding of pixel positions
    n = len(xy)
    # One batched call for the point and its six perturbations (the per-call overhead of the
    # small tensor operations, not the arithmetic, is what costs here).
    eps = (
        (torch.cat([torch.zeros(1, 6, dtype=_DT), torch.eye(6, dtype=_DT) * step]))[:, None, :]
        .expand(7, n, 6)
        .reshape(-1, 6)
    )
    out = _match(cam, theta, w, xy.repeat(7, 1), frame, y_other.repeat(7), eps).reshape(7, n, 2)
    landed = out[0]
    sens = ((out[1:] - landed) / step).permute(1, 2, 0)  # [N, 2, 6]
    return _Linearised(
        landed, sens[..., :3], sens[..., 3:], cam.time(xy[:, 1], frame), cam.time(landed[:, 1], 1 - frame)
    )


def _solve(
    jac: torch.Tensor,
    r: torch.Tensor,
    weight: torch.Tensor,
    theta: torch.Tensor,
    free: torch.Tensor,
    ridge: torch.Tensor,
) -> torch.Tensor:
    """One weighted, ridge-regularised Gauss-Newton step on the ``free`` [12] parameters: the new theta."""
    jac, r, weight, th, free, ridge = (x.double() for x in (jac * free, r, weight, theta, free, ridge))
    a = (
        jac.T @ (jac * weight[:, None])
        + torch.diag(ridge * free + (1 - free))
        + 1e-9 * torch.eye(12, dtype=torch.float64)
    )
    return (th - torch.linalg.solve(a, jac.T @ (weight * r) + ridge * free * th) * free).to(_DT)


def _flow_step(
    cam: _Camera, data: list[tuple[int, torch.Tensor, torch.Tensor]], theta: torch.Tensor, w: float
) -> tuple[torch.Tensor, torch.Tensor, list[_Linearised]]:
    """Residuals [M] (predicted minus measured matches), their Jacobian [M, 12] and the linearisations."""
    lins = [_linearise(cam, theta, w, p, k, m[:, 1]) for k, p, m in data]
    r = torch.cat([(lin.landed - m).reshape(-1) for lin, (_, _, m) in zip(lins, data)])
    jac = torch.cat([lin.jacobian(w).reshape(-1, 12) for lin in lins])
    return r, jac, lins


def _observable(freqs: np.ndarray) -> np.ndarray:
    """The frequencies two frames can see.

    Optical flow between frames one period apart sees a vibration of f cycles per period
    scaled by 2 |sin(pi f)|: near whole f it vanishes from the flow while still bending each
    frame, so a fit there turns noise into large, wrong corrections (measured: a smooth pair
    fitted at f = 0.95 fell from 42.2 to 23.2 dB).
    """
    return freqs[2 * np.abs(np.sin(np.pi * freqs)) >= MIN_GAIN]


def _flow_fit(
    cam: _Camera, data: list[tuple[int, torch.Tensor, torch.Tensor]]
) -> tuple[torch.Tensor, tuple[float, torch.Tensor] | None]:
    """Step 1: the smooth fit and, when any frequency helps, the best vibration fit (freq, theta)."""
    smooth_free = torch.tensor([1.0] * 6 + [0.0] * 6, dtype=_DT)
    ridge = torch.tensor([0.0] * 6 + [RIDGE] * 6, dtype=_DT)
    theta0 = torch.zeros(12, dtype=_DT)
    for _ in range(GN_ITERS):
        r, jac, lins = _flow_step(cam, data, theta0, 1.0)
        theta0 = _solve(jac, r, _huber(r, HUBER_PX)[0], theta0, smooth_free, ridge)
    r0, _, lins = _flow_step(cam, data, theta0, 1.0)
    weight0, cost0 = _huber(r0, HUBER_PX)

    def scan_costs(freqs: np.ndarray, stride: int = 1) -> np.ndarray:
        """Cost of the best linearised vibration fit at each frequency [F], all at once, on
        every ``stride``-th point of each frame.

        The sensitivities do not depend on w, so every frequency is one small weighted
        least-squares problem around the smooth fit.
        """
        w = torch.from_numpy(2 * math.pi * freqs).to(_DT)[:, None]  # [F, 1]
        parts, res, wts, start = [], [], [], 0
        for lin in lins:
            n = len(lin.landed)
            pick = slice(None, None, stride)
            sub = _Linearised(lin.landed[pick], lin.s_own[pick], lin.s_other[pick], lin.t_own[pick], lin.t_other[pick])
            parts.append(sub.jacobian(w).reshape(len(freqs), -1, 12))
            res.append(r0[start : start + 2 * n].reshape(n, 2)[pick].reshape(-1))
            wts.append(weight0[start : start + 2 * n].reshape(n, 2)[pick].reshape(-1))
            start += 2 * n
        jac = torch.cat(parts, 1)  # [F, M, 12]
        r, weight = torch.cat(res), torch.cat(wts).expand(len(freqs), -1)
        reg = torch.diag(ridge.double()) + 1e-9 * torch.eye(12, dtype=torch.float64)
        jac_t = jac.transpose(1, 2)
        for _ in range(2):  # IRLS; products in float32, the 12x12 solves in float64
            a = (jac_t @ (jac * weight[..., None])).double() + reg
            delta = -torch.linalg.solve(a, (jac_t @ (weight * r)[..., None]).double())[..., 0].to(_DT)  # [F, 12]
            weight, cost = _huber(r + (jac @ delta[..., None])[..., 0], HUBER_PX)
        return (cost + 0.5 * RIDGE * (delta[:, 6:] ** 2).sum(1)).numpy()

    coarse = _observable(np.arange(FREQ_RANGE[0], FREQ_RANGE[1] + 1e-9, FREQ_STEP))
    # The coarse scan only picks where to look: a third of the points (~60 % of the fit's time
    # went into this scan); the fine scan around the pick uses them all.
    best = float(coarse[int(np.argmin(scan_costs(coarse, COARSE_STRIDE)))])
    fine = _observable(np.linspace(best - FREQ_STEP, best + FREQ_STEP, 11))
    costs = scan_costs(fine)
    best = float(fine[int(np.argmin(costs))])
    if costs.min() >= float(cost0):
        return theta0, None
    w, theta, free = 2 * math.pi * best, theta0.clone(), torch.ones(12, dtype=_DT)
    for _ in range(GN_ITERS):
        r, jac, _ = _flow_step(cam, data, theta, w)
        theta = _solve(jac, r, _huber(r, HUBER_PX)[0], theta, free, ridge)
    r = torch.cat([(_match(cam, theta, w, p, k, m[:, 1]) - m).reshape(-1) for k, p, m in data])
    cost = float(_huber(r, HUBER_PX)[1]) + 0.5 * RIDGE * float((theta[6:] ** 2).sum())
    if cost > FLOW_REJECT * float(cost0):  # the flows show no clear vibration: skip the photometric test
        return theta0, None
    return theta0, (best, theta)


def _sampler(img: np.ndarray) -> Callable[[torch.Tensor], torch.Tensor]:
    """Bilinear sampler of an HxW image and its gradient: xy [N, 2] -> [3, N] float32 (value, d/dx, d/dy)."""
    h, w = img.shape
    gx = cv2.Sobel(img, cv2.CV_64F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(img, cv2.CV_64F, 0, 1, ksize=3) / 8.0
    stack = torch.from_numpy(np.stack([img, gx, gy])[None].astype(np.float32))

    def sample(xy: torch.Tensor) -> torch.Tensor:
        g = torch.stack([xy[:, 0] / max(w - 1, 1) * 2 - 1, xy[:, 1] / max(h - 1, 1) * 2 - 1], -1)[None, None]
        return F.grid_sample(stack, g, mode="bilinear", padding_mode="border", align_corners=True)[0, :, 0]

    return sample


def _photo_refine(
    cam: _Camera,
    theta: torch.Tensor,
    f: float,
    grey: tuple[np.ndarray, np.ndarray],
    flows: tuple[np.ndarray, np.ndarray],
    free: torch.Tensor,
    iters: int,
) -> tuple[torch.Tensor, float]:
    """Step 2: photometric Gauss-Newton on the ``free`` parameters; returns theta and its per-point cost."""
    imgs = [cv2.GaussianBlur(g.astype(np.float64) / 255.0, (0, 0), PHOTO_BLUR) for g in grey]
    samplers = [_sampler(im) for im in imgs]
    h, w_img = imgs[0].shape
    ys, xs = _grid_points(h, w_img, PHOTO_POINTS)
    pts = torch.from_numpy(np.stack([xs, ys], 1).astype(np.float32))
    w = _angular(f)
    data = [
        (
            k,
            torch.from_numpy(imgs[k][ys, xs].astype(np.float32)),
            pts[:, 1] + torch.from_numpy(flows[k][ys, xs, 1].astype(np.float32)),
        )
        for k in (0, 1)
    ]
    no_ridge = torch.zeros(12, dtype=_DT)
    for it in range(iters + 1):
        jacs, res = [], []
        for k, own, y_guess in data:
            if it < iters:
                lin = _linearise(cam, theta, w, pts, k, y_guess)
                landed = lin.landed
            else:
                landed = _match(cam, theta, w, pts, k, y_guess)
            value, gx, gy = samplers[1 - k](landed)
            inside = ((landed[:, 0] > 1) & (landed[:, 0] < w_img - 2) & (landed[:, 1] > 1) & (landed[:, 1] < h - 2)).to(
                _DT
            )
            res.append((value - own) * inside)
            if it < iters:
                jm = lin.jacobian(w)
                jacs.append((gx[:, None] * jm[:, 0] + gy[:, None] * jm[:, 1]) * inside[:, None])
        r = torch.cat(res)
        weight, cost = _huber(r, HUBER_GREY)
        if it == iters:
            return theta, float(cost) / len(r)
        theta = _solve(torch.cat(jacs), r, weight, theta, free, no_ridge)
    raise AssertionError("unreachable")


def fit_wobble(
    f01: np.ndarray,
    f10: np.ndarray,
    grey: tuple[np.ndarray, np.ndarray],
    gamma: float,
    focal: float | None = None,
    fb: tuple[np.ndarray, np.ndarray] | None = None,
) -> WobbleFit:
    """Fit the rotation trajectory of one RS pair (module docstring, steps 1-3).

    Args:
        f01, f10: HxWx2 float32 optical flows frame 0 -> 1 and 1 -> 0 (x, y), pixels.
        grey: the two HxW uint8 single-channel frames the flows were computed on.
        gamma: readout time as a fraction of the frame period, in (0, 1].
        focal: focal length in pixels (None: the frame width).
        fb: per frame the HxW float32 forward-backward error of its flow (pixels); points
            above ``FB_PX`` are not fitted. None: every point is fitted.

    Returns:
        The fit; ``freq`` is 0 when the vibration term was not accepted.
    """
    h, w_img = f01.shape[:2]
    focal = float(w_img if focal is None else focal)
    cam = _Camera(w_img, h, gamma, focal)
    theta0, vib = _flow_fit(cam, _flow_data(f01, f10, fb))
    if vib is None:
        return WobbleFit(theta0.numpy(), 0.0, focal)
    f, theta_f = vib
    # Both models get the same number of photometrically refined parameters (the smooth one
    # its 6, the vibration one its 6 jitter terms), so that the test compares like with like.
    jitter_free = torch.tensor([0.0] * 6 + [1.0] * 6, dtype=_DT)
    theta_s, cost0 = _photo_refine(cam, theta0, 0.0, grey, (f01, f10), 1 - jitter_free, PHOTO_ITERS)
    theta_j, cost_j = _photo_refine(cam, theta_f, f, grey, (f01, f10), jitter_free, PHOTO_ITERS)
    if cost_j < ACCEPT_RATIO * cost0 and cost0 - cost_j > ACCEPT_GAIN:
        return WobbleFit(theta_j.numpy(), f, focal, (cost0, cost_j), theta_s.numpy())
    return WobbleFit(theta0.numpy(), 0.0, focal, (cost0, cost_j), theta_s.numpy())


def _flow_data(
    f01: np.ndarray, f10: np.ndarray, fb: tuple[np.ndarray, np.ndarray] | None
) -> list[tuple[int, torch.Tensor, torch.Tensor]]:
    """Per frame k of a pair (k, grid points [N, 2], their measured matches in the other frame
    [N, 2]): about ``FIT_POINTS`` points, those whose forward-backward error ``fb`` is below
    ``FB_PX`` (all when ``fb`` is None)."""
    h, w_img = f01.shape[:2]
    ys, xs = _grid_points(h, w_img, FIT_POINTS)
    pts = np.stack([xs, ys], 1).astype(np.float32)
    data = []
    for k, flow in ((0, f01), (1, f10)):
        ok = np.ones(len(ys), bool) if fb is None else fb[k][ys, xs] < FB_PX
        p = torch.from_numpy(pts[ok])
        data.append((k, p, p + torch.from_numpy(flow[ys[ok], xs[ok]].astype(np.float32))))
    return data


def continues(
    fit: WobbleFit,
    f12: np.ndarray,
    f21: np.ndarray,
    gamma: float,
    fb: tuple[np.ndarray, np.ndarray] | None = None,
) -> bool:
    """Whether a vibration fitted on the pair (prev, cur) goes on into the next pair (cur, next).

    The fitted vibration, continued one frame period (the same frequency, amplitude and
    phase), must explain the next pair's flows better than a smooth rotation alone. Both get
    their smooth part (omega, alpha) refitted to those flows, so they have the same free
    parameters and no threshold is needed. A camera that really vibrates at one frequency
    passes; a one-frequency fit to a multi-frequency shake (drone vibration at 2-3
    frequencies per axis, whose beat one sinusoid follows over one pair only) mostly fails.
    Measured per frame (32-frame realistic clips, readout told, ``wobble``'s correction minus
    ``accel``'s): on two drone clips the fits this rejects lost 1.0 and 0.35 dB per frame on
    average; on one-frequency clips and on the bundled sample it keeps most of the fits, and
    their gains (docs/flow-method.md, "The `video` motion model").

    Args:
        fit: :func:`fit_wobble`'s result for (prev, cur) with ``freq`` > 0.
        f12, f21: HxWx2 float32 flows cur -> next and next -> cur, on the grid ``fit`` was
            made on (pixels).
        gamma: the readout ``fit`` was made with.
        fb: per frame the HxW forward-backward error of those flows (points above ``FB_PX``
            are left out); None: every point.
    """
    if fit.freq == 0.0 or fit.smooth is None:
        return False
    h, w_img = f12.shape[:2]
    cam = _Camera(w_img, h, gamma, fit.focal)
    data = _flow_data(f12, f21, fb)
    w = _angular(fit.freq)
    # The trajectory shifted by one frame period, r'(t) = r(t + 1) - r(2), so that the next
    # pair's frames are 0 and 1 again: the vibration's phase advances by w; the smooth part is
    # refitted anyway (its shifted values only start the fit).
    om, al, p, q = torch.from_numpy(fit.theta).to(_DT).reshape(4, 3)
    c, s = math.cos(w), math.sin(w)
    vibrating = torch.cat([om + al, al, p * c - q * s, p * s + q * c])
    om0, al0 = torch.from_numpy(fit.smooth).to(_DT).reshape(4, 3)[:2]
    smooth = torch.cat([om0 + al0, al0, torch.zeros(6, dtype=_DT)])
    smooth_free = torch.tensor([1.0] * 6 + [0.0] * 6, dtype=_DT)
    no_ridge = torch.zeros(12, dtype=_DT)
    costs = []
    for theta, w_fit in ((vibrating, w), (smooth, 1.0)):
        for _ in range(GN_ITERS):
            r, jac, _ = _flow_step(cam, data, theta, w_fit)
            theta = _solve(jac, r, _huber(r, HUBER_PX)[0], theta, smooth_free, no_ridge)
        costs.append(float(_huber(_flow_step(cam, data, theta, w_fit)[0], HUBER_PX)[1]))
    return costs[0] < costs[1]


def wobble_extra(
    fit: WobbleFit, f01: np.ndarray, f10: np.ndarray, gamma: float, tau: float, frame_width: int
) -> list[np.ndarray]:
    """Per frame (0, 1) the hxwx2 float32 correction of the constant-velocity undistortion flow
    (:func:`rotation_extra` of the fitted trajectory). The grid is that of ``f01``/``f10``
    (hxwx2, pixels of that grid), which may be coarser than the ``frame_width`` the fit was
    made at (the focal length is scaled, values are in pixels of the grid)."""
    theta = torch.from_numpy(fit.theta).to(_DT)
    w = _angular(fit.freq)
    return rotation_extra(
        lambda t: rotation_vector(theta, t, w), f01, f10, gamma, tau, fit.focal * f01.shape[1] / frame_width
    )


def rotation_extra(
    rotation: Callable[[torch.Tensor], torch.Tensor],
    f01: np.ndarray,
    f10: np.ndarray,
    gamma: float,
    tau: float,
    focal: float,
    columns: int | None = None,
) -> list[np.ndarray]:
    """Per frame (0, 1) of a pair the hxwx2 float32 correction of the constant-velocity
    undistortion flow that a camera-rotation trajectory makes.

    ``rotation(t)``: the rotation vectors [N, 3] float32 (rad) at times t [N] (frame periods,
    0 = the earlier frame's first row, 1 = the later frame's; r(1) = 0). For each pixel p of
    frame k: the trajectory's displacement of p to the global-shutter image at ``tau``, minus
    :func:`displacement_to_target` of the trajectory's own flow at p (module docstring). The
    grid is that of ``f01``/``f10`` (hxwx2, pixels of that grid; ``focal`` in the same
    pixels); the flows only seed the matched rows' times. ``columns``: evaluate that many
    evenly spaced columns (the first and last included) and interpolate linearly between them
    (a rotation's displacement is at most quadratic along a row, whose points share a time);
    None: every column.
    """
    h, w_img = f01.shape[:2]
    cam = _Camera(w_img, h, gamma, focal)
    full = columns is None or columns >= w_img
    cols = np.arange(w_img, dtype=np.float32) if full else np.linspace(0, w_img - 1, columns, dtype=np.float32)
    n = len(cols)
    xs, ys = np.meshgrid(cols, np.arange(h, dtype=np.float32))
    pts = torch.from_numpy(np.stack([xs.ravel(), ys.ravel()], 1))
    r_tau = rotation(torch.full((1,), float(tau), dtype=_DT))
    out = []
    with torch.no_grad():
        for k, flow in ((0, f01), (1, f10)):
            d = rotate(rotation(cam.time(pts[:, 1], k)), cam.ray(pts))
            target = (cam.project(rotate(-r_tau.expand_as(d), d)) - pts).numpy().reshape(h, n, 2)
            # The other frame's row time depends on the row the point lands in: fixed-point
            # iteration from the measured flow (as _match).
            dy = flow[..., 1] if full else sample(np.ascontiguousarray(flow[..., 1]), _at_columns(cols, h))
            y = pts[:, 1] + torch.from_numpy(np.ascontiguousarray(dy, dtype=np.float32).reshape(-1))
            for _ in range(MATCH_ITERS):
                xy_other = cam.project(rotate(-rotation(cam.time(y, 1 - k)), d))
                y = xy_other[:, 1]
            model_flow = (xy_other - pts).numpy().reshape(h, n, 2).astype(np.float32)
            extra = (target - displacement_to_target(model_flow, k, gamma, tau)).astype(np.float32)
            out.append(extra if full else sample(extra, _at_columns(np.arange(w_img) * (n - 1) / (w_img - 1), h)))
    return out


def _at_columns(x: np.ndarray, h: int) -> np.ndarray:
    """[h, n, 2] float32 coordinates (x, y) of the fractional columns ``x`` [n] on every one of
    ``h`` rows, for :func:`rsfix.methods.flow.geometry.sample` (linear along each row)."""
    return np.stack(np.meshgrid(np.asarray(x, np.float32), np.arange(h, dtype=np.float32)), -1)
