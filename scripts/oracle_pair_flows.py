"""Is it the optical flow or the motion model? `flow` and `video` with the simulator's exact flows.

Each realistic clip of :func:`rsfix.data.trajectories.render_clip` is corrected four ways,
readout told:

- ``dis``: as shipped (DIS flows);
- ``exact``: every pair's DIS flows replaced by the simulator's exact optical flows between the
  two RS frames (:func:`rsfix.data.render.pair_flow`) where those are valid (DIS elsewhere:
  occlusions, pixels leaving the frame);
- ``exact-base``: the exact flows for the flow method's own warp and fusion, DIS for the
  three-frame acceleration that ``video`` adds (``accel.window_extra``, ``accel.holds_before``);
- ``exact-accel``: the other way round.

What ``exact`` gains over ``dis`` is what a perfect optical flow would give in this warp and
fusion; what is left against the truth then belongs to the motion model (and to the warp).
These are oracles: they read the ground truth. PSNR over the recoverable-pixel mask against the
global-shutter frame at the first scanline, mean over the frames; residual as in
``benchmarks/video_motion.py`` (px RMS of the per-row displacement error).

    PYTHONPATH=. .venv/bin/python scripts/oracle_pair_flows.py --kinds car drone --clips 2 --frames 24 --seed 4000

The exact flows enter by patching the name ``estimate_flows`` in the two modules that call it
(and the acceleration's two functions in the corrector) for the length of one run: this script
measures, it is not a way to run rsfix.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from _common import add_clip_arguments, clip_plan, mean_psnr, to_u8  # noqa: E402

import rsfix.methods.flow.corrector as corrector  # noqa: E402
import rsfix.methods.flow.method as method  # noqa: E402
from rsfix.data.trajectories import render_clip  # noqa: E402
from rsfix.evaluation.metrics import residual_rms, row_residual  # noqa: E402
from rsfix.methods.flow.flows import PairFlows, estimate_flows  # noqa: E402
from rsfix.methods.registry import build_corrector  # noqa: E402
from rsfix.pipeline.stream import correct_frames  # noqa: E402

MODES = ("dis", "exact", "exact-base", "exact-accel")


def _key(frame: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(frame).tobytes()).hexdigest()


def exact_pair_flows(clip: dict[str, Any], frames: list[np.ndarray]) -> dict[tuple[str, str], tuple[np.ndarray, ...]]:
    """(key of frame a, key of frame b) -> (exact flow a -> b, its validity, exact flow b -> a, its
    validity) for each consecutive pair (a, b) of the clip (``render_clip(..., pair_flows=True)``)."""
    out = {}
    for k in range(1, len(frames)):
        f, v = clip["pair_flow"][k], clip["pair_flow_valid"][k]
        out[(_key(frames[k - 1]), _key(frames[k]))] = (f[0], v[0], f[1], v[1])
    return out


def _patched(table: dict[tuple[str, str], tuple[np.ndarray, ...]], mode: str):
    """An ``estimate_flows`` for ``mode``: the exact flows put in where valid (DIS's elsewhere)
    for "exact" and "exact-base", DIS's for "exact-accel"; the other kind rides along as
    ``.other``, for the acceleration to take."""

    def estimate(prev: np.ndarray, cur: np.ndarray, cfg: Any, dis: Any) -> PairFlows:
        flows = estimate_flows(prev, cur, cfg, dis)
        hit = table.get((_key(prev), _key(cur)))
        if hit is None or flows.f01.shape[:2] != hit[0].shape[:2]:
            return flows  # not a pair of this clip, or DIS ran on a downscaled copy
        f01, v01, f10, v10 = hit
        exact = PairFlows(
            flows.grey,
            np.where(v01[..., None], f01, flows.f01).astype(np.float32),
            np.where(v10[..., None], f10, flows.f10).astype(np.float32),
        )
        if mode == "exact-accel":
            flows.other = exact  # type: ignore[attr-defined]
            return flows
        exact.other = flows  # type: ignore[attr-defined]
        return exact

    return estimate


def run_mode(
    clip: dict[str, Any], frames: list[np.ndarray], method_name: str, gamma: float, mode: str
) -> dict[str, float]:
    """PSNR and residual of one method on one clip with the flows of ``mode`` (module docstring)."""
    with ExitStack() as stack:
        if mode != "dis":
            table = exact_pair_flows(clip, frames)
            estimate = _patched(table, mode)
            for module in (corrector, method):
                stack.enter_context(mock.patch.object(module, "estimate_flows", estimate))
            if mode in ("exact-base", "exact-accel"):
                extra, holds = corrector.window_extra, corrector.holds_before
                stack.enter_context(
                    mock.patch.object(corrector, "window_extra", lambda b, a, *r: extra(b.other, a.other, *r))
                )
                stack.enter_context(
                    mock.patch.object(
                        corrector, "holds_before", lambda e, b, a, *r: holds(e.other, b.other, a.other, *r)
                    )
                )
        results = list(correct_frames(frames, build_corrector(method_name, readout=gamma), want_flow=True))
    truth = [to_u8(x) for x in clip["gs_f"]]
    curves = [row_residual(c.flow_cur, clip["flow"][k, 1], clip["flow_valid"][k, 1]) for k, c in enumerate(results)]
    return {
        "psnr": mean_psnr([c.image for c in results], truth, list(clip["mask"])),
        "residual": float(np.nanmean([residual_rms(c) for c in curves[1:]])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_clip_arguments(ap, frames=24, seed=4000)
    args = ap.parse_args()
    print("| clip | method | " + " | ".join(MODES) + " |")
    print("|---|---|" + "---|" * len(MODES))
    for kind, seed, gamma in clip_plan(args):
        clip = render_clip(
            seed, kind, args.frames, width=args.width, height=args.height, gamma=gamma, flows=True, pair_flows=True
        )
        frames = [to_u8(x) for x in clip["rs"]]
        for name in ("flow", "video"):
            cells = []
            for mode in MODES:
                if name == "flow" and mode in ("exact-base", "exact-accel"):
                    cells.append("")  # flow has no acceleration
                    continue
                r = run_mode(clip, frames, name, gamma, mode)
                cells.append(f"{r['psnr']:.2f} ({r['residual']:.2f} px)")
            print(f"| {kind} {seed} (readout {gamma}) | {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
