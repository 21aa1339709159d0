"""The flow methods as a :class:`rsfix.methods.base.Corrector`: ``flow``, ``wobble`` and ``accel``.

``flow`` and ``wobble`` correct each frame from its pair (prev, cur). ``accel`` sees a window
of three frames (prev, cur, next; ``lookahead`` 1) and adds the acceleration they show
(:mod:`rsfix.methods.flow.accel`); where a frame has no successor (a video's last frame, a
two-frame input) it takes the two-frame path, which is the ``flow`` method exactly. The DIS
flows of a pair are computed once: consecutive windows share a pair, and the corrector keeps
the flows of the last ``FLOW_CACHE`` pairs, keyed by the frame objects the pipeline passes.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from typing import Sequence

import numpy as np

from rsfix.methods.base import Correction
from rsfix.methods.flow.accel import window_extra
from rsfix.methods.flow.method import (
    FlowMethodConfig,
    PairFlows,
    _check_frames,
    correct_pair_flow,
    dis_for,
    estimate_flows,
    quality_name,
    run_flow_method,
)
from rsfix.methods.flow.timing import check_readout, target_time

FLOW_CACHE = 2  # pairs whose flows are kept (a three-frame window holds two)


class FlowCorrector:
    """The flow method as a :class:`rsfix.methods.base.Corrector` (one DIS estimator reused).

    ``name`` is ``cfg.method_name``: "flow", or the motion model's ("wobble", "accel"). It runs
    on the CPU (OpenCV). ``lookahead`` is 1 for ``accel`` (frames after the corrected one that
    :meth:`correct_window` takes), else 0.
    """

    frame_dtype = np.uint8
    device = "cpu"

    def __init__(self, cfg: FlowMethodConfig = FlowMethodConfig()) -> None:
        self.cfg = cfg
        self.name = cfg.method_name
        self.lookahead = 1 if cfg.motion == "accel" else 0
        self._dis = dis_for(cfg)
        self._flows: OrderedDict[tuple[int, int], tuple[np.ndarray, np.ndarray, PairFlows]] = OrderedDict()

    def describe(self) -> dict[str, object]:
        out: dict[str, object] = {
            "method": self.name,
            "quality": quality_name(self.cfg),
            "readout": self.cfg.readout,
            "target": self.cfg.target,
            "device": self.device,
        }
        if self.lookahead:
            out["window"] = "previous, current and next frame; the first and last frames use the two-frame path"
        return out

    def correct_batch(
        self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool = False
    ) -> list[Correction]:
        """Correct N pairs of HxWx3 uint8 RGB top-to-bottom frames; flows only if ``want_flow``.

        For ``accel`` this is its two-frame path (no next frame): the ``flow`` method.
        """
        if len(prev) != len(cur):
            raise ValueError(f"got {len(prev)} previous frames but {len(cur)} current frames")
        if self.lookahead:
            return [self._correct(p, c, None, want_flow) for p, c in zip(prev, cur)]
        return [correct_pair_flow(p, c, self.cfg, self._dis, want_flow) for p, c in zip(prev, cur)]

    def correct_window(self, frames: Sequence[np.ndarray], want_flow: bool = False) -> Correction:
        """Correct ``frames[1]`` from the window (prev, cur, next, ...): HxWx3 uint8 RGB
        top-to-bottom frames of one size, ``1 + 1 + lookahead`` of them (two: the two-frame path)."""
        if len(frames) < 2:
            raise ValueError(f"a window needs at least 2 frames, got {len(frames)}")
        return self._correct(frames[0], frames[1], frames[2] if len(frames) > 2 and self.lookahead else None, want_flow)

    def correct_first(self, first: np.ndarray, second: np.ndarray, want_flow: bool = False) -> Correction:
        """The GS frame at the target scanline of ``first`` (a video's frame 0), from the pair (first, second)."""
        cfg = dataclasses.replace(self.cfg, target_frame=0, motion="constant" if self.lookahead else self.cfg.motion)
        return correct_pair_flow(first, second, cfg, self._dis, want_flow)

    def _pair_flows(self, a: np.ndarray, b: np.ndarray) -> PairFlows:
        """The DIS flows of (a, b), from the cache when this pair of frame objects was seen."""
        key = (id(a), id(b))
        hit = self._flows.get(key)
        if hit is not None and hit[0] is a and hit[1] is b:
            self._flows.move_to_end(key)
            return hit[2]
        flows = estimate_flows(a, b, self.cfg, self._dis)
        # The frames are kept with their flows, so their ids cannot be reused while cached.
        self._flows[key] = (a, b, flows)
        while len(self._flows) > FLOW_CACHE:
            self._flows.popitem(last=False)
        return flows

    def _correct(self, prev: np.ndarray, cur: np.ndarray, nxt: np.ndarray | None, want_flow: bool) -> Correction:
        _check_frames(prev, cur)
        gamma = check_readout(self.cfg.readout)
        if gamma == 0.0:
            return correct_pair_flow(prev, cur, self.cfg, self._dis, want_flow)
        before = self._pair_flows(prev, cur)
        extra = None
        if nxt is not None:
            _check_frames(cur, nxt)
            tau = target_time(self.cfg.target, gamma, self.cfg.target_frame)
            extra = window_extra(before, self._pair_flows(cur, nxt), gamma, tau, self.cfg.consistency_px)
        r = run_flow_method(prev, cur, self.cfg, self._dis, want_flow=want_flow, flows=before, extra=extra)
        return Correction(image=r.image, flow_prev=r.flow_prev, flow_cur=r.flow_cur)


__all__ = ["FlowCorrector"]
