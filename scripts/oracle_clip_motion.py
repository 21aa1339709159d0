"""How much could a better motion model still give on whole realistic clips? (issue #19)

The per-clip counterpart of ``scripts/oracle_row_correction.py`` (which works on pairs). For
each frame k of a clip of :func:`rsfix.data.trajectories.render_clip` that has both neighbours,
the flow method's undistortion flows D_k of the pair (k - 1, k) are replaced, before its own
warping and fusion, by corrections computed from the simulator's exact undistortion flows G_k
(:func:`oracle_row_correction.flow_with_extra`):

- ``exact``: G_k where valid (the base flows elsewhere): the best any per-pixel motion model
  could do with the method's warping and fusion;
- ``row-shift``: the base flows plus the per-row median of G_k minus them: what a per-row
  (rotation-like, time-varying) correction could still add.

Both are taken on top of ``flow``'s constant-velocity flows and on top of ``video``'s own
(``want_flow``), so the second pair says what ``video`` leaves. These are oracles: they read
the ground truth. PSNR over the recoverable-pixel mask against the global-shutter frame at the
first scanline, readout told, frames 1..N-2 (those with both neighbours).

    PYTHONPATH=. .venv/bin/python scripts/oracle_clip_motion.py --seed 4000 --clips 2 --kinds walk pan_turn car
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from _common import add_clip_arguments, clip_plan, to_u8  # noqa: E402
from oracle_row_correction import flow_with_extra, row_fits  # noqa: E402

from rsfix.data.trajectories import render_clip  # noqa: E402
from rsfix.evaluation.metrics import psnr  # noqa: E402
from rsfix.methods.flow.flows import dis_for  # noqa: E402
from rsfix.methods.flow.method import FlowMethodConfig, run_flow_method  # noqa: E402
from rsfix.methods.registry import build_corrector  # noqa: E402
from rsfix.pipeline.stream import correct_frames  # noqa: E402


def masked_psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """PSNR (dB) of two HxWx3 uint8 images over the HxW bool ``mask`` (the metric of the evaluation)."""
    return psnr(a.astype(np.float32) / 255.0, b.astype(np.float32) / 255.0, mask)


def clip_scores(clip: dict, gamma: float) -> dict[str, float]:
    """Mean PSNR per column (module docstring) over frames 1..N-2 of one clip (``flows=True``)."""
    rs, gs = [to_u8(x) for x in clip["rs"]], [to_u8(x) for x in clip["gs_f"]]
    cfg = FlowMethodConfig(readout=gamma)
    dis = dis_for(cfg)
    video = list(correct_frames(rs, build_corrector("video", readout=gamma), want_flow=True))
    scores: dict[str, list[float]] = {}

    def add(name: str, image: np.ndarray, k: int) -> None:
        scores.setdefault(name, []).append(masked_psnr(image, gs[k], clip["mask"][k]))

    for k in range(1, len(rs) - 1):
        result = run_flow_method(rs[k - 1], rs[k], cfg, dis, keep_parts=True)
        base = result.parts
        add("flow", result.image, k)
        add("video", video[k].image, k)
        models = {"flow": (base.flow_prev, base.flow_cur), "video": (video[k].flow_prev, video[k].flow_cur)}
        for name, flows in models.items():
            shift, exact = [], []
            for j, (d, d_base) in enumerate(zip(flows, (base.flow_prev, base.flow_cur))):
                valid = clip["flow_valid"][k, j]
                residual = np.where(valid[..., None], clip["flow"][k, j] - d, 0.0).astype(np.float32)
                own = (d - d_base).astype(np.float32)  # the model's change to flow's flows
                shift.append(own + row_fits(residual, valid)[1])
                exact.append(own + residual)
            add(f"{name}+row-shift", to_u8(flow_with_extra(rs[k - 1], rs[k], cfg, dis, shift)), k)
            add(f"{name}+exact", to_u8(flow_with_extra(rs[k - 1], rs[k], cfg, dis, exact)), k)
    return {name: float(np.mean(v)) for name, v in scores.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_clip_arguments(ap, 16, 4000)
    a = ap.parse_args()
    for kind, seed, gamma in clip_plan(a):
        clip = render_clip(seed, kind, a.frames, width=a.width, height=a.height, gamma=gamma, flows=True)
        s = clip_scores(clip, gamma)
        line = "  ".join(f"{k} {v:.2f}" for k, v in s.items())
        print(f"{kind:9s} seed {seed} readout {gamma:.2f}  {line}", flush=True)


if __name__ == "__main__":
    main()
