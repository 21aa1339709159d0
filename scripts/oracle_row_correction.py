"""How much would a better motion model give the flow method? (docs/hybrid.md, "Headroom")

The flow method assumes each pixel moves at constant velocity between its two capture times.
Under handheld vibration that assumption, not the optical flow, is what fails. This script
replaces the flow method's undistortion flows D_k by corrections computed from the
simulator's exact flows G_k (``render_pair``'s ``flow``/``flow_valid``), added to the
constant-velocity displacements before the warp (:func:`flow_with_extra`, the method's own
steps with a correction given from outside), and reports PSNR:

- ``exact``: G_k itself where valid (D_k elsewhere): the best any per-pixel model could do
  with the method's warping and fusion;
- ``row-affine``: D_k plus, per row, the least-squares fit a + b * x of G_k - D_k over the
  row's valid pixels: what a per-row (rotational, time-varying) motion model could give;
- ``row-shift``: D_k plus the per-row median of G_k - D_k (a shift only).

These are oracles (they read the ground truth): upper bounds for a learned or fitted motion
model, not methods. Pairs: ``rsfix eval --synth-val``'s (textures 'val', seeds 2**31 + i),
RS frames rounded to uint8; PSNR by scikit-image, data_range 1, unmasked.

    PYTHONPATH=. .venv/bin/python scripts/oracle_row_correction.py --pairs 12 --size 320x240
"""

from __future__ import annotations

import argparse

import numpy as np
from skimage.metrics import peak_signal_noise_ratio

from rsfix.data.synth import SynthConfig, render_pair
from rsfix.methods.flow.flows import dis_for, estimate_flows
from rsfix.methods.flow.method import FlowMethodConfig, run_flow_method
from rsfix.methods.flow.timing import target_time
from rsfix.methods.flow.warp import fuse_frames, warp_frames


def flow_with_extra(
    prev: np.ndarray, cur: np.ndarray, cfg: FlowMethodConfig, dis: object, extra: list[np.ndarray]
) -> np.ndarray:
    """The flow method's HxWx3 float32 [0, 1] image of one uint8 pair with ``extra`` (per frame an
    HxWx2 float32 displacement in pixels) added to its undistortion flows (readout > 0)."""
    tau = target_time(cfg.target, cfg.readout, cfg.target_frame)
    flows = estimate_flows(prev, cur, cfg, dis)  # type: ignore[arg-type]
    fill = None if cfg.fill_px is None else cfg.fill_px / flows.f01.shape[0]
    warped, weight, holes, *_ = warp_frames(
        prev, cur, flows.f01, flows.f10, cfg.readout, tau, cfg.consistency_px, extra, fill
    )
    return fuse_frames(warped, weight, holes)[0].astype(np.float32) / np.float32(255.0)


def row_fits(residual: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-row corrections of an HxWx2 residual over its HxW valid pixels: (affine, shift), both HxWx2.

    Rows with fewer than 8 valid pixels get no correction.
    """
    h, w = valid.shape
    xs = np.arange(w, dtype=np.float64) / w - 0.5
    affine = np.zeros((h, w, 2), np.float32)
    shift = np.zeros((h, w, 2), np.float32)
    for y in range(h):
        m = valid[y]
        if m.sum() < 8:
            continue
        shift[y] = np.median(residual[y][m], axis=0)
        coef, *_ = np.linalg.lstsq(np.stack([np.ones(m.sum()), xs[m]], 1), residual[y][m], rcond=None)
        affine[y] = coef[0] + xs[:, None] * coef[1]
    return affine, shift


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=12)
    ap.add_argument("--size", default="320x240", help="WxH of the rendered pairs")
    ap.add_argument("--motions", default="smooth,vibration")
    a = ap.parse_args()
    width, height = (int(v) for v in a.size.split("x"))
    cfg = FlowMethodConfig.quality("legacy")  # what docs/hybrid.md's oracle table measured
    dis = dis_for(cfg)
    to_u8 = lambda x: (np.clip(x, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)  # noqa: E731
    print("| motion | pairs | flow method | row-shift oracle | row-affine oracle | exact-flow oracle |")
    print("|---|---|---|---|---|---|")
    for motion in a.motions.split(","):
        scfg = SynthConfig(width=width, height=height, motion=motion, textures="val")
        scores: dict[str, list[float]] = {k: [] for k in ("flow", "shift", "affine", "exact")}
        for i in range(a.pairs):
            d = render_pair(2**31 + i, scfg)
            prev, cur = to_u8(d["rs"][0]), to_u8(d["rs"][1])
            base = run_flow_method(prev, cur, cfg, dis, keep_parts=True).parts
            extras: dict[str, list[np.ndarray]] = {"shift": [], "affine": [], "exact": []}
            for k, D in enumerate((base.flow_prev, base.flow_cur)):
                valid = d["flow_valid"][k]
                residual = np.where(valid[..., None], d["flow"][k] - D, 0.0).astype(np.float32)
                affine, shift = row_fits(residual, valid)
                extras["exact"].append(residual)
                extras["affine"].append(affine)
                extras["shift"].append(shift)
            scores["flow"].append(peak_signal_noise_ratio(d["gs_f"], base.image, data_range=1))
            for name, extra in extras.items():
                image = flow_with_extra(prev, cur, cfg, dis, extra)
                scores[name].append(peak_signal_noise_ratio(d["gs_f"], image, data_range=1))
        m = {k: float(np.mean(v)) for k, v in scores.items()}
        print(
            f"| {motion} | {a.pairs} | {m['flow']:.2f} | {m['shift']:.2f} | {m['affine']:.2f} | {m['exact']:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
