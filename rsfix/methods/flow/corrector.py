"""The flow methods as :class:`rsfix.methods.base.Corrector`: ``flow``, ``wobble``, ``accel``, ``video``, ``jello``.

``flow`` and ``wobble`` correct each frame from its pair (prev, cur). ``accel`` sees a window
of three frames (prev, cur, next; ``lookahead`` 1) and adds the acceleration they show
(:mod:`rsfix.methods.flow.accel`); where a frame has no successor (a video's last frame, a
two-frame input) it takes the two-frame path, which is the ``flow`` method exactly. The DIS
flows of a pair are computed once: consecutive windows share a pair, as do a video's frames 0
and 1 (both come from the pair (0, 1)) for every flow method, and the corrector keeps the
flows of the last ``FLOW_CACHE`` pairs, keyed by the frame objects it is given (and a sample
of their pixels, so that a buffer refilled in place is not mistaken for the frame it held).

``video`` (the default) first fits ``jello``'s camera-rotation trajectory to the window of
pairs around the frame (up to 24 before, 16 frames of look-ahead;
:func:`rsfix.methods.flow.jello.vibration_kind`), on every frame while it finds a fast vibration
and on about one in nine where it finds none. A shake at several frequencies (a drone's) is
corrected with that trajectory; one fast frequency (a motor, the bundled sample) goes to
``wobble``'s pair fit, which is used on the pairs where its vibration goes on into the next
pair (:func:`rsfix.methods.flow.wobble.continues`; constant velocity where it does not); the
others take ``accel`` where the acceleration also predicts the frame before the window
(:func:`rsfix.methods.flow.accel.holds_before`; else constant velocity). Windows of fewer than
10 pairs (clips under 11 frames) go to the pair fit as before; without a next frame (a two-frame
input) it is ``wobble``.

``jello`` sees a window of up to 24 pairs before the frame and 16 frames after it
(:mod:`rsfix.methods.flow.jello`); the band observations of each pair are computed once
(:class:`rsfix.methods.flow.jello.BandChain`), windows of fewer than 10 pairs take the
two-frame path, which is ``wobble``.

``wobble`` fits its vibration model on the pairs a :class:`rsfix.methods.flow.wobble.VibrationSchedule`
picks along a video: every pair while it finds vibration, about one in nine where it finds
none (the others get constant velocity, which a fit that finds nothing gives them too). A pair
that does not continue the last one (its earlier frame is not the last pair's later frame: a
new video, or the independent pairs of an evaluation) starts the schedule anew and is fitted.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from typing import Sequence

import numpy as np

from rsfix.methods.base import Correction
from rsfix.methods.flow.accel import holds_before, window_extra
from rsfix.methods.flow.flows import PairFlows, dis_for, estimate_flows
from rsfix.methods.flow.jello import (
    LOOKAHEAD,
    MIN_PAIRS,
    PAIRS_BEFORE,
    BandChain,
    Trajectory,
    fit_window,
    vibration_extra,
)
from rsfix.methods.flow.method import (
    FlowMethodConfig,
    _check_frames,
    correct_pair_flow,
    pair_vibration,
    quality_name,
    run_flow_method,
    vibration_correction,
    vibration_goes_on,
)
from rsfix.methods.flow.timing import target_time
from rsfix.methods.flow.wobble import VibrationSchedule, WobbleFit

FLOW_CACHE = 3  # pairs whose flows are kept (a three-frame window holds two; video also tests the one before)
FINGERPRINT = 16  # pixels sampled per side to tell a frame's content from an in-place refill
REUSE_FRAMES = 3  # frames after a window fit that reuse its trajectory (video; 0: refit every frame)


def _fingerprint(frame: np.ndarray) -> bytes:
    h, w = frame.shape[:2]
    return frame[:: max(1, h // FINGERPRINT), :: max(1, w // FINGERPRINT)].tobytes()


class FlowCorrector:
    """The flow method as a :class:`rsfix.methods.base.Corrector` (one DIS estimator reused).

    ``name`` is ``cfg.method_name``: "flow", or the motion model's ("wobble", "accel", "video", "jello").
    It runs on the CPU (OpenCV). ``lookahead`` (frames after the corrected one that
    :meth:`correct_window` takes) is 1 for ``accel``, 16 for ``video`` and ``jello``, else 0.
    """

    frame_dtype = np.uint8
    device = "cpu"

    def __init__(self, cfg: FlowMethodConfig = FlowMethodConfig()) -> None:
        self.cfg = cfg
        self.name = cfg.method_name
        self.lookahead = {"accel": 1, "video": LOOKAHEAD, "jello": LOOKAHEAD}.get(cfg.motion, 0)
        self._dis = dis_for(cfg)
        # (id a, id b) -> (a, b, their fingerprints, flows): the frames are kept with their flows,
        # so their ids cannot be reused by other arrays while cached.
        self._flows: OrderedDict[tuple[int, int], tuple[np.ndarray, np.ndarray, bytes, PairFlows]] = OrderedDict()
        self._schedule = VibrationSchedule()
        # The current frame of the last wobble pair, and its fingerprint: a pair whose earlier frame
        # is that frame continues the video; any other pair (a new video, independent pairs as
        # `rsfix eval` gives them) starts the schedule anew, so it is fitted.
        self._last: tuple[np.ndarray, bytes] | None = None
        self._fit: tuple[PairFlows, WobbleFit] | None = None  # the last pair's flows and their fit
        self._chain = BandChain(_fingerprint, cfg.focal_px)
        # video: which frames the window's trajectory is fitted on (as the pair fit's schedule), the
        # last frame it was asked about with its fingerprint (a window that does not follow it starts
        # anew), and what the last fit said (jello.vibration_kind; "" before the first).
        self._window_schedule = VibrationSchedule()
        self._window_last: tuple[np.ndarray, bytes] | None = None
        self._window_kind = ""
        # The last trajectory that vibrated at several frequencies, the index in it of the pair
        # the next frame will be corrected from, and how many more frames may reuse it.
        self._window_traj: tuple[Trajectory, int, int] | None = None

    def describe(self) -> dict[str, object]:
        out: dict[str, object] = {
            "method": self.name,
            "quality": quality_name(self.cfg),
            "readout": self.cfg.readout,
            "target": self.cfg.target,
            "device": self.device,
        }
        if self.cfg.motion == "accel":
            out["window"] = "previous, current and next frame; the first and last frames use the two-frame path"
        if self.cfg.motion == "jello":
            out["window"] = (
                f"up to {PAIRS_BEFORE} pairs before the frame and {LOOKAHEAD} frames after it; "
                f"windows of fewer than {MIN_PAIRS} pairs use wobble's two-frame path"
            )
        if self.cfg.motion in ("wobble", "video"):
            out["vibration_fit"] = "every pair while vibration is found; else about one pair in nine"
        if self.cfg.motion == "video":
            out["window"] = (
                f"up to {PAIRS_BEFORE} pairs before the frame and {LOOKAHEAD} frames after it for the "
                "vibration, the previous, current and next frame for the acceleration; frame 0 is read "
                "from frame 1's window; two-frame inputs use wobble's two-frame path"
            )
            out["vibration_fit"] = (
                "the window's trajectory on every frame while it vibrates, else about one in nine: several "
                "frequencies are corrected with it, one goes to wobble's pair fit (used only where it goes on "
                "into the next pair)"
            )
        return out

    def correct_batch(
        self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool = False
    ) -> list[Correction]:
        """Correct N pairs of HxWx3 uint8 RGB top-to-bottom frames; flows only if ``want_flow``.

        For ``accel`` this is its two-frame path (no next frame): the ``flow`` method; for
        ``video``, ``wobble``. ``jello`` uses the pairs of the same video it has seen (a video's
        last frames), else its two-frame path, ``wobble``.
        """
        if len(prev) != len(cur):
            raise ValueError(f"got {len(prev)} previous frames but {len(cur)} current frames")
        return [self._correct(p, c, (), want_flow) for p, c in zip(prev, cur)]

    def correct_window(self, frames: Sequence[np.ndarray], want_flow: bool = False) -> Correction:
        """Correct ``frames[1]`` from the window (prev, cur, next, ...): HxWx3 uint8 RGB
        top-to-bottom frames of one size, at most ``1 + 1 + lookahead`` of them (two: the
        two-frame path; fewer at the end of a stream)."""
        if len(frames) < 2:
            raise ValueError(f"a window needs at least 2 frames, got {len(frames)}")
        return self._correct(frames[0], frames[1], frames[2:] if self.lookahead else (), want_flow)

    def correct_first(self, first: np.ndarray, second: np.ndarray, want_flow: bool = False) -> Correction:
        """The GS frame at the target scanline of ``first`` (a video's frame 0), from the pair (first, second)."""
        motion = {"accel": "constant", "jello": "wobble", "video": "wobble"}.get(self.cfg.motion, self.cfg.motion)
        cfg = dataclasses.replace(self.cfg, target_frame=0, motion=motion)
        return self._correct(first, second, (), want_flow, cfg)

    def correct_first_window(self, frames: Sequence[np.ndarray], want_flow: bool = False) -> Correction:
        """A video's frame 0, at its own target scanline, from frame 1's window (first, second,
        next, ...: HxWx3 uint8 RGB top-to-bottom frames of one size). ``video`` and ``jello``
        read the window as they do for frame 1 (``video``: the trajectory where it vibrates at
        several frequencies, wobble's pair fit where at one, constant velocity where at none), and
        frame 1, which comes from the same pair and frames next, goes on with that fit; the other
        motions, and two frames, are :meth:`correct_first` (measured: docs/flow-method.md, "The
        `video` motion model")."""
        if self.cfg.motion not in ("video", "jello") or len(frames) < 3:
            return self.correct_first(frames[0], frames[1], want_flow)
        return self._correct(frames[0], frames[1], frames[2:], want_flow, dataclasses.replace(self.cfg, target_frame=0))

    def _pair_flows(self, a: np.ndarray, b: np.ndarray) -> PairFlows:
        """The DIS flows of (a, b), from the cache when this pair of frame objects was seen."""
        key, prints = (id(a), id(b)), _fingerprint(a) + _fingerprint(b)
        hit = self._flows.get(key)
        if hit is not None and hit[2] == prints:
            self._flows.move_to_end(key)
            return hit[3]
        flows = estimate_flows(a, b, self.cfg, self._dis)
        self._flows[key] = (a, b, prints, flows)
        while len(self._flows) > FLOW_CACHE:
            self._flows.popitem(last=False)
        return flows

    def _ending_at(self, frame: np.ndarray) -> PairFlows | None:
        """The cached flows of the pair whose later frame is ``frame`` (the pair before a window), if any."""
        prints = _fingerprint(frame)
        for _, b, fingerprints, flows in reversed(self._flows.values()):
            if b is frame and fingerprints.endswith(prints):
                return flows
        return None

    def _correct(
        self,
        prev: np.ndarray,
        cur: np.ndarray,
        ahead: Sequence[np.ndarray],
        want_flow: bool,
        cfg: FlowMethodConfig | None = None,
    ) -> Correction:
        """The pair (prev, cur) corrected with ``cfg`` (default ``self.cfg``), from cached flows,
        with what the frames ``ahead`` of ``cur`` tell (``accel``: the next one; ``jello``: all)."""
        cfg = self.cfg if cfg is None else cfg
        if cfg.readout == 0.0:
            return correct_pair_flow(prev, cur, cfg, self._dis, want_flow)  # no flows needed
        _check_frames(prev, cur)  # before the flows, for its one-line message
        for a, b in zip([cur, *ahead], ahead):
            _check_frames(a, b)
        before = self._pair_flows(prev, cur)
        extra = None
        tau = target_time(cfg.target, cfg.readout, cfg.target_frame)
        if cfg.motion == "jello":
            pairs, i = self._chain.window([prev, cur, *ahead])
            if len(pairs) < MIN_PAIRS:
                cfg = dataclasses.replace(cfg, motion="wobble")  # too few pairs: the two-frame path
            else:
                traj, _ = fit_window(pairs, cfg.readout)
                if traj.vibrates:
                    extra = vibration_extra(traj, i, *before.full(), cfg.readout, tau, cfg.focal_px)
        pair_fit = cfg.motion == "wobble"
        if cfg.motion == "video":
            # The window's trajectory first: a shake at several frequencies is corrected with it
            # (jello); one fast frequency goes to wobble's pair fit, which refines it; none to accel.
            extra, kind = self._window_vibration(prev, cur, ahead, before, cfg, tau)
            pair_fit = kind in ("one", "")
        after = self._pair_flows(cur, ahead[0]) if ahead and cfg.motion in ("accel", "video") else None
        shaking = False
        if extra is None and pair_fit:
            # video: a vibration must go on into the next pair (wobble.continues), where there is one.
            extra, shaking = self._vibration(prev, cur, before, cfg, tau, after)
        if extra is None and not shaking and after is not None and cfg.target_frame == 1:
            # video: no vibration found here (or not fitted), so the acceleration the next frame
            # shows. Without a next frame (a video's last, a two-frame input) this is wobble. A
            # pair that shakes in a way one sinusoid does not follow keeps constant velocity: a
            # quadratic through three frames aliases the shake (measured on the frames of drone
            # and one-frequency clips whose fits wobble accepts: constant velocity 0.1 dB
            # better per frame, docs/flow-method.md). And only where the acceleration also
            # predicts the frame before the window (where a vibration no fit follows makes it
            # alias, it does not; accel.holds_before). Not for a target in the earlier frame (a
            # video's frame 0): the acceleration is the middle frame's, and carried back to frame
            # 0's first row it was worth -2.7 to +3.4 dB on four car clips (mean +0.18 over ten
            # smooth clips); constant velocity there is what wobble's pair fit gave it before.
            earlier = self._ending_at(prev) if cfg.motion == "video" else None
            if earlier is None or holds_before(earlier, before, after, cfg.readout, cfg.consistency_px):
                extra = window_extra(before, after, cfg.readout, tau, cfg.consistency_px)
        if extra is None:  # nothing found or fitted, or no window: constant velocity
            cfg = dataclasses.replace(cfg, motion="constant")
        r = run_flow_method(prev, cur, cfg, self._dis, want_flow=want_flow, flows=before, extra=extra)
        return Correction(image=r.image, flow_prev=r.flow_prev, flow_cur=r.flow_cur)

    def _window_vibration(
        self,
        prev: np.ndarray,
        cur: np.ndarray,
        ahead: Sequence[np.ndarray],
        flows: PairFlows,
        cfg: FlowMethodConfig,
        tau: float,
    ) -> tuple[list[np.ndarray] | None, str]:
        """``video``: what the trajectory of the pair's window (``jello``) says about vibration
        (:func:`rsfix.methods.flow.jello.vibration_kind`, or the last fit's answer on the frames its
        schedule leaves out; "" where no window has been fitted: fewer than MIN_PAIRS pairs, a
        two-frame input), with its correction of the pair (prev, cur) where it is "several".

        The next frame is corrected from the next pair, or, after a video's frame 0 (target in
        the earlier frame), from this same pair and window: frame 1 then goes on with frame 0's
        schedule and trajectory rather than refitting them. (Wobble's schedule starts anew
        there, as before: frame 1 takes the pair's cached fit and its verdict.)
        """
        last = self._window_last
        if last is None or last[0] is not prev or last[1] != _fingerprint(prev):
            self._window_schedule, self._window_kind, self._window_traj = VibrationSchedule(), "", None
        step = cfg.target_frame  # pairs from this one to the next frame's: 0 after frame 0
        nxt = cur if step else prev
        self._window_last = (nxt, _fingerprint(nxt))
        reuse = self._window_traj
        if reuse is not None and reuse[2] > 0 and ahead:
            # The trajectory fitted a frame or two ago still covers this pair with most of its
            # look-ahead: it corrects this frame too, at a fraction of a refit.
            traj, i, left = reuse
            self._window_traj = (traj, i + step, left - step)
            self._last = (cur, _fingerprint(cur))
            return vibration_extra(traj, i, *flows.full(), cfg.readout, tau, cfg.focal_px), "several"
        self._window_traj = None
        # Fitted on every frame while it finds a fast vibration, else on about one in nine (the
        # schedule; the frames left out keep the last answer): the band observations and the fit
        # cost ~20 ms a frame at 640x480.
        if not self._window_schedule.take():
            return None, self._window_kind
        pairs, i = self._chain.window([prev, cur, *ahead])
        if len(pairs) < MIN_PAIRS:
            return None, ""
        traj, self._window_kind = fit_window(pairs, cfg.readout)
        self._window_schedule.record(self._window_kind != "none")
        if self._window_kind != "several":
            return None, self._window_kind
        self._window_traj = (traj, i + step, REUSE_FRAMES + 1 - step)  # frame 1 reuses frame 0's fit as its own
        self._last = (cur, _fingerprint(cur))  # the pair fit's schedule goes on from here
        return vibration_extra(traj, i, *flows.full(), cfg.readout, tau, cfg.focal_px), "several"

    def _vibration(
        self,
        prev: np.ndarray,
        cur: np.ndarray,
        flows: PairFlows,
        cfg: FlowMethodConfig,
        tau: float,
        after: PairFlows | None = None,
    ) -> tuple[list[np.ndarray] | None, bool]:
        """``wobble``'s correction of the pair (prev, cur) (per frame an HxWx2 float32 displacement,
        :func:`rsfix.methods.flow.method.vibration_correction`) on the pairs the schedule picks;
        None on the others and where the fit finds no vibration. With the next pair ``after``
        (cur, next), a vibration that does not go on into it is not used either, and the
        second value says so (the pair shakes, but not at one frequency)."""
        if self._last is None or self._last[0] is not prev or self._last[1] != _fingerprint(prev):
            self._schedule = VibrationSchedule()
        self._last = (cur, _fingerprint(cur))
        if not self._schedule.take():
            return None, False
        if self._fit is None or self._fit[0] is not flows:
            # A video's frames 0 and 1 both come from the pair (0, 1): it is fitted once.
            self._fit = (flows, pair_vibration(flows, cfg.readout, cfg.focal_px))
        fit = self._fit[1]
        goes_on = fit.freq > 0 and (after is None or vibration_goes_on(fit, after, cfg.readout))
        # A vibration that does not go on counts as none found: the schedule backs off.
        self._schedule.record(goes_on)
        if not goes_on:
            return None, fit.freq > 0
        return vibration_correction(fit, *flows.full(), cfg.readout, tau), False


__all__ = ["FlowCorrector"]
