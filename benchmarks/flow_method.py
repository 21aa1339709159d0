"""Quality and speed of the classical flow method (``rsfix correct --method flow``) on synthetic RS pairs.

Pairs come from the exact rolling-shutter simulator ``rsfix.data.synth`` (validation
textures, disjoint from training ones). The method sees the RS frames quantised to uint8, as
it would from a video; PSNR is computed in float against the simulator's global-shutter
frame with scikit-image (data_range 1), over all pixels and over ``mask`` (pixels whose
surface point the simulator could render at the target time). Identity = the later RS
frame as is. Timings are medians over the pairs, one process, OpenCV on its default threads;
flow = principal-colour projection + DIS both ways, warp = displacements, their inversion,
consistency and the two colour remaps, fuse = blend + inpainting of unseen borders.

Run:  PYTHONPATH=. python benchmarks/flow_method.py [--pairs 20] [--width 640 --height 480] [--motion wobble]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from skimage.metrics import peak_signal_noise_ratio

from rsfix.data.synth import SynthConfig, render_pair
from rsfix.methods.flow.flows import PRESETS, dis_for
from rsfix.methods.flow.method import FlowMethodConfig, Timings, run_flow_method


@dataclass(frozen=True)
class Case:
    """One benchmark row: how the data is rendered and how the method is configured."""

    name: str
    motion: str
    gamma: float
    target: str  # "first" -> compare with gs_f, "middle" -> gs_m


CASES = (
    Case("smooth", "smooth", 1.0, "first"),
    Case("vibration", "vibration", 1.0, "first"),
    Case("rotation", "rotation", 1.0, "first"),
    Case("smooth, gamma 0.5", "smooth", 0.5, "first"),
    Case("smooth, target middle", "smooth", 1.0, "middle"),
)

# Pictures of docs/flow-method.md: case -> which pairs (ranked by masked PSNR).
FIGURES = {"smooth": ("median",), "vibration": ("worst",), "smooth, gamma 0.5": ("worst",)}


def psnr(gt: np.ndarray, img: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR (dB) of HxWx3 float images in [0, 1], over all pixels or the HxW bool ``mask``."""
    if mask is not None:
        gt, img = gt[mask], img[mask]
    return float(peak_signal_noise_ratio(gt, img, data_range=1.0))


def to_uint8(img: np.ndarray) -> np.ndarray:
    """float [0, 1] -> uint8 with rounding (what a decoded video frame looks like)."""
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def render_case(case: Case, pairs: int, width: int, height: int, seed0: int) -> list[dict]:
    """The simulator pairs of one case (seeds seed0 .. seed0 + pairs - 1)."""
    scfg = SynthConfig(width=width, height=height, gamma=case.gamma, motion=case.motion, scene="planes", textures="val")
    return [render_pair(seed0 + i, scfg) for i in range(pairs)]


def run_case(
    case: Case, data: list[dict], preset: str, stride: int | None, motion: str = "constant"
) -> dict[str, float]:
    """Mean PSNRs of method and identity, and median stage timings, over the pairs ``data``."""
    cfg = FlowMethodConfig(readout=case.gamma, target=case.target, preset=preset, patch_stride=stride, motion=motion)
    dis = dis_for(cfg)
    rows: dict[str, list[float]] = {
        k: [] for k in ("psnr", "psnr_mask", "id", "id_mask", "flow_ms", "motion_ms", "warp_ms", "fuse_ms", "total_ms")
    }
    for pair in data:
        gt = pair["gs_f"] if case.target == "first" else pair["gs_m"]
        mask = np.asarray(pair["mask"], bool)
        prev, cur = to_uint8(pair["rs"][0]), to_uint8(pair["rs"][1])
        t = Timings()
        start = time.perf_counter()
        img = run_flow_method(prev, cur, cfg, dis, want_flow=False, timings=t).image.astype(np.float32) / np.float32(
            255.0
        )
        rows["total_ms"].append((time.perf_counter() - start) * 1e3)
        cur_f = cur.astype(np.float32) / 255.0
        rows["psnr"].append(psnr(gt, img))
        rows["psnr_mask"].append(psnr(gt, img, mask))
        rows["id"].append(psnr(gt, cur_f))
        rows["id_mask"].append(psnr(gt, cur_f, mask))
        rows["flow_ms"].append(t.flow_ms)
        rows["motion_ms"].append(t.motion_ms)
        rows["warp_ms"].append(t.warp_ms)
        rows["fuse_ms"].append(t.fuse_ms)
    out = {k: float(np.mean(v)) for k, v in rows.items() if not k.endswith("_ms")}
    out.update({k: float(np.median(v)) for k, v in rows.items() if k.endswith("_ms")})
    out["min_psnr_mask"] = float(np.min(rows["psnr_mask"]))
    out["per_pair_mask"] = rows["psnr_mask"]  # type: ignore[assignment]
    return out


def save_figure(path: Path, case: Case, pair: dict, preset: str, stride: int | None, title_px: int = 256) -> None:
    """Save a 2x2 panel PNG: RS frame 1 | GT global shutter / method | |error| x 4 (each ``title_px`` wide)."""
    import cv2

    cfg = FlowMethodConfig(readout=case.gamma, target=case.target, preset=preset, patch_stride=stride)
    gt = pair["gs_f"] if case.target == "first" else pair["gs_m"]
    cur = to_uint8(pair["rs"][1])
    img = run_flow_method(to_uint8(pair["rs"][0]), cur, cfg, want_flow=False).image.astype(np.float32) / np.float32(
        255.0
    )
    err = np.repeat(np.clip(4.0 * np.abs(img - gt).mean(-1, keepdims=True), 0, 1), 3, -1)
    grid = np.concatenate([np.concatenate([cur / 255.0, gt], 1), np.concatenate([img, err], 1)], 0)
    h, w = gt.shape[:2]
    small = cv2.resize(to_uint8(grid), (2 * title_px, round(2 * title_px * h / w)), interpolation=cv2.INTER_AREA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(small, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--seed", type=int, default=1000, help="first simulator seed")
    ap.add_argument("--preset", default=FlowMethodConfig().preset, choices=list(PRESETS))
    ap.add_argument(
        "--stride", type=int, default=FlowMethodConfig().patch_stride, help="DIS patch stride (0: the preset's own)"
    )
    ap.add_argument(
        "--presets",
        action="store_true",
        help="also compare all DIS presets (own stride and --stride) on the 'smooth' case",
    )
    ap.add_argument(
        "--motion", default="constant", choices=["constant", "wobble"], help="motion model (wobble: --method wobble)"
    )
    ap.add_argument("--json", action="store_true", help="print JSON instead of a Markdown table")
    ap.add_argument(
        "--figures", type=Path, help="save the pictures of docs/flow-method.md (median and worst pairs) in this folder"
    )
    args = ap.parse_args()
    stride = args.stride or None

    results, presets = {}, {}
    for case in CASES:
        data = render_case(case, args.pairs, args.width, args.height, args.seed)
        results[case.name] = run_case(case, data, args.preset, stride, args.motion)
        if args.presets and case is CASES[0]:
            for p in PRESETS:
                presets[f"{p} (own stride)"] = run_case(case, data, p, None)
                if stride is not None:
                    presets[f"{p}, stride {stride}"] = run_case(case, data, p, stride)
        if args.figures and case.name in FIGURES:
            order = np.argsort(results[case.name]["per_pair_mask"])
            for label in FIGURES[case.name]:
                idx = order[0] if label == "worst" else order[len(order) // 2]
                save_figure(
                    args.figures / f"flow-{case.name.replace(', ', '-').replace(' ', '-')}-{label}.png",
                    case,
                    data[idx],
                    args.preset,
                    stride,
                )
        del data
    for r in (*results.values(), *presets.values()):
        r.pop("per_pair_mask")
    if args.json:
        print(json.dumps({"cases": results, "presets": presets}, indent=2))
        return
    print(
        f"{args.pairs} pairs, {args.width}x{args.height}, preset {args.preset}, patch stride {stride or 'preset'}, "
        f"motion model {args.motion}, scene planes, textures val\n"
    )
    print(
        (
            "| case | method PSNR (mask) | worst pair (mask) | identity PSNR (mask) | flow ms | motion ms | warp ms "
            "| fuse ms | total ms | pairs/s |"
        )
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, r in results.items():
        print(
            (
                f"| {name} | {r['psnr']:.2f} ({r['psnr_mask']:.2f}) | {r['min_psnr_mask']:.2f} | {r['id']:.2f} "
                f"({r['id_mask']:.2f}) | "
            )(
                f"{r['flow_ms']:.1f} | {r['motion_ms']:.1f} | {r['warp_ms']:.1f} | {r['fuse_ms']:.1f} | "
                f"{r['total_ms']:.1f} | {1e3 / r['total_ms']:.1f} |"
            )
        )
    if presets:
        print("\n| DIS preset (smooth) | method PSNR (mask) | flow ms | total ms | pairs/s |")
        print("|---|---|---|---|---|")
        for name, r in presets.items():
            print(
                (
                    f"| {name} | {r['psnr']:.2f} ({r['psnr_mask']:.2f}) | {r['flow_ms']:.1f} | {r['total_ms']:.1f} | "
                    f"{1e3 / r['total_ms']:.1f} |"
                )
            )


if __name__ == "__main__":
    main()
