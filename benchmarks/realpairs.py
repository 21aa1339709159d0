"""Score flow-method configurations on a folder of real RS pairs with ground truth.

Each sub-folder of ``ROOT`` is one pair: ``rs_0.png``, ``rs_1.png`` (consecutive top-to-bottom
rolling-shutter frames) and ``gs_first.png`` (the global-shutter truth at the first scanline
of ``rs_1``; ``gs_middle.png`` with ``--target middle``). Pairs are grouped into subsets by the
folder name's prefix before the first ``-`` (``carla-01`` -> ``carla``). Other PNGs named on
the command line with ``--ref NAME`` (e.g. ``cvr_first``: a published network's output stored
next to the pair) are scored as extra rows.

For every configuration the script prints per pair and per subset mean PSNR (dB, 8-bit RGB,
unmasked, the output rounded to uint8 as the product writes it) and SSIM
(:func:`rsfix.evaluation.metrics.ssim`: scikit-image, Gaussian sigma 1.5), and the median
wall time of :func:`rsfix.methods.flow.method.run_flow_method` per pair (the
configurations are interleaved pair by pair and repetition by repetition, so that they share
the machine's load; OpenCV single-threaded unless ``--threads``).

Configurations: a quality preset name (``legacy``, ``fast``, ``balanced``, ``best``; see
``rsfix.methods.flow.method.QUALITY_PRESETS``), optionally followed by ``:`` and
comma-separated ``field=value`` overrides of :class:`FlowMethodConfig`
(``balanced:fill_px=3,var_iters=None``). ``--resize WxH`` resizes frames and truth (bicubic)
before correcting, e.g. to time 1920x1080 frames on upsampled pairs.

Run:  PYTHONPATH=. python benchmarks/realpairs.py ROOT [-c legacy -c balanced -c best] [--ref cvr_first]
          [--target first|middle] [--repeat 3] [--resize 1920x1080] [--threads 1] [--json out.json]
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import os
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

from rsfix.evaluation.metrics import ssim
from rsfix.methods.flow.flows import dis_for
from rsfix.methods.flow.method import FlowMethodConfig, run_flow_method


def parse_config(spec: str) -> FlowMethodConfig:
    """``preset[:field=value,...]`` -> FlowMethodConfig (values are Python literals: 3, 2.5, None)."""
    name, _, rest = spec.partition(":")
    overrides = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        overrides[key.strip()] = ast.literal_eval(value.strip())
    return FlowMethodConfig.quality(name, **overrides)


def load_rgb(path: Path, size: tuple[int, int] | None) -> np.ndarray:
    """HxWx3 uint8 RGB image, resized (bicubic) to ``size`` = (w, h) when given."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise FileNotFoundError(f"cannot read {path}")
    if size is not None and (bgr.shape[1], bgr.shape[0]) != size:
        bgr = cv2.resize(bgr, size, interpolation=cv2.INTER_CUBIC)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def psnr_u8(img: np.ndarray, gt: np.ndarray) -> float:
    """PSNR (dB) of two HxWx3 uint8 images over all pixels and channels."""
    d = img.astype(np.float64) - gt.astype(np.float64)
    mse = float(np.mean(d * d))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def to_u8(img: np.ndarray) -> np.ndarray:
    """float [0, 1] -> uint8 with rounding."""
    return np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="folder of pair folders")
    ap.add_argument(
        "-c", "--config", action="append", help="preset[:field=value,...] (repeatable; default: legacy and balanced)"
    )
    ap.add_argument("--ref", action="append", default=[], help="stored output PNG (name without .png) to score as well")
    ap.add_argument("--target", default="first", choices=("first", "middle"))
    ap.add_argument("--repeat", type=int, default=1, help="timing repetitions per pair and config")
    ap.add_argument("--resize", default=None, help="WxH: resize frames and truth first")
    ap.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads (default 1)")
    ap.add_argument("--json", type=Path, default=None, help="also write all numbers here")
    a = ap.parse_args()
    cv2.setNumThreads(a.threads)
    specs = a.config or ["legacy", "balanced"]
    cfgs = {s: parse_config(s) for s in specs}
    cfgs = {s: dataclasses.replace(c, target=a.target) for s, c in cfgs.items()}
    dis = {s: dis_for(c) for s, c in cfgs.items()}
    size = tuple(int(v) for v in a.resize.split("x")) if a.resize else None
    folders = sorted(p for p in a.root.iterdir() if (p / "rs_0.png").exists())
    if not folders:
        raise SystemExit(f"no pair folders (with rs_0.png) under {a.root}")
    gt_name = f"gs_{a.target}.png"
    rows: dict[str, dict[str, dict[str, float]]] = {s: {} for s in [*specs, *a.ref]}
    for folder in folders:
        prev, cur, gt = (load_rgb(folder / n, size) for n in ("rs_0.png", "rs_1.png", gt_name))
        times: dict[str, list[float]] = {s: [] for s in specs}
        images: dict[str, np.ndarray] = {}
        for _ in range(max(1, a.repeat)):
            for s in specs:
                t0 = time.perf_counter()
                images[s] = run_flow_method(prev, cur, cfgs[s], dis[s], want_flow=False).image
                times[s].append(time.perf_counter() - t0)
        for s in specs:
            rows[s][folder.name] = {
                "psnr": psnr_u8(images[s], gt),
                "ssim": ssim(images[s] / 255.0, gt / 255.0),
                "ms": 1e3 * statistics.median(times[s]),
            }
        for r in a.ref:
            path = folder / f"{r}.png"
            if path.exists():
                out = load_rgb(path, size)
                rows[r][folder.name] = {
                    "psnr": psnr_u8(out, gt),
                    "ssim": ssim(out / 255.0, gt / 255.0),
                    "ms": float("nan"),
                }
    subsets = sorted({f.name.split("-")[0] for f in folders})
    h, w = gt.shape[:2]
    print(
        f"{len(folders)} pairs from {a.root} at {w}x{h} (last pair), target {a.target}, "
        f"OpenCV threads {a.threads}, load average {os.getloadavg()[0]:.1f}"
    )
    print(
        "| config | "
        + " | ".join(f.name for f in folders)
        + " | "
        + " | ".join(f"{s} mean" for s in subsets)
        + " | ms/pair (median) |"
    )
    print("|---" * (len(folders) + len(subsets) + 2) + "|")
    for s, per in rows.items():
        cells = [f"{per[f.name]['psnr']:.2f} / {per[f.name]['ssim']:.3f}" if f.name in per else "-" for f in folders]
        means = []
        for sub in subsets:
            vals = [v for k, v in per.items() if k.split("-")[0] == sub]
            means.append(
                f"**{np.mean([v['psnr'] for v in vals]):.2f} / {np.mean([v['ssim'] for v in vals]):.3f}**"
                if vals
                else "-"
            )
        ms = [v["ms"] for v in per.values() if np.isfinite(v["ms"])]
        print(
            f"| {s} | " + " | ".join(cells) + " | " + " | ".join(means) + f" | {statistics.median(ms):.0f} |"
            if ms
            else f"| {s} | " + " | ".join(cells) + " | " + " | ".join(means) + " | - |"
        )
    if a.json is not None:
        a.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
