"""Evaluate correction methods on RS/GS pairs: any registered method, and identity.

A *method* here maps one sample's RS pair ([2, 3, H, W] float RGB [0, 1]) to the predicted GS
image at the first scanline of the later frame (HxWx3 float RGB [0, 1]). Every registered
method is scored through one adapter, :class:`CorrectorMethod`, which runs exactly what the
product runs: the frames are rounded to uint8 (what a decoder hands it), corrected by the
:class:`~rsfix.methods.base.Corrector` that :func:`rsfix.methods.registry.build_corrector`
builds, and the uint8 result is scored. Every pair is scored with PSNR (unmasked and masked by
the sample's mask, CRM-style), scikit-image SSIM and the paper-compatible SSIM
(:mod:`rsfix.evaluation.metrics`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from rsfix.evaluation.metrics import psnr, ssim, ssim_paper

METRICS = ("psnr", "psnr_masked", "ssim", "ssim_paper")
VAL_SEED_OFFSET = 2**31  # simulator seeds of --synth-val; training seeds stay below 2**31


class Method(Protocol):
    name: str

    def predict(self, rs: torch.Tensor) -> np.ndarray:
        """[2, 3, H, W] float RGB [0, 1] -> HxWx3 float32 RGB [0, 1] GS image."""
        ...


def _hwc(x: torch.Tensor) -> np.ndarray:
    """[3, H, W] tensor -> HxWx3 float32 array."""
    return x.detach().float().permute(1, 2, 0).cpu().numpy()


def _uint8(x: torch.Tensor) -> np.ndarray:
    """[3, H, W] float [0, 1] -> HxWx3 uint8 (what a video decoder would hand the methods)."""
    return np.ascontiguousarray(
        (x.detach().float().clamp(0, 1) * 255.0 + 0.5).to(torch.uint8).permute(1, 2, 0).cpu().numpy()
    )


class IdentityMethod:
    """The later RS frame as is (the 'do nothing' baseline)."""

    name = "identity"

    def predict(self, rs: torch.Tensor) -> np.ndarray:
        return _hwc(rs[1])


class CorrectorMethod:
    """A :class:`~rsfix.methods.base.Corrector` scored as the product runs it (see the module docstring)."""

    def __init__(self, corrector: Any, name: str | None = None) -> None:
        self.corrector = corrector
        self.name = name or corrector.name

    def predict(self, rs: torch.Tensor) -> np.ndarray:
        c = self.corrector.correct_batch([_uint8(rs[0])], [_uint8(rs[1])])[0]
        return c.image.astype(np.float32) * np.float32(1.0 / 255.0)


class AutoReadoutMethod:
    """Method ``name`` with ``--readout auto`` resolved per sample from its own frames by
    ``resolve`` (the CLI passes the product's resolution: frames -> (readout, source)).

    A pair is two frames, which can never tell the readout (docs/flow-method.md), so every pair
    resolves to the fallback, 1.0; ``resolved`` keeps (value, source) per sample for the report.
    """

    def __init__(self, name: str, resolve: Callable[[list[np.ndarray]], tuple[float, str]], **options: Any) -> None:
        self.name = name
        self.resolve = resolve
        self.options = options
        self.resolved: list[tuple[float, str]] = []
        self._by_value: dict[float, CorrectorMethod] = {}

    def predict(self, rs: torch.Tensor) -> np.ndarray:
        value, source = self.resolve([_uint8(rs[0]), _uint8(rs[1])])
        self.resolved.append((value, source))
        if value not in self._by_value:
            self._by_value[value] = build_method(self.name, readout=value, **self.options)
        return self._by_value[value].predict(rs)


def build_method(name: str, **options: Any) -> CorrectorMethod:
    """The registered method ``name`` (readout, weights, ... as :func:`rsfix.methods.registry.build_corrector`)."""
    from rsfix.methods.registry import build_corrector

    return CorrectorMethod(build_corrector(name, **options), name)


@dataclass
class PairScore:
    """Scores of one method on one pair; ``subset``: the pair folder's prefix before ``-``
    (``carla-01`` -> ``carla``), or "" for other samples."""

    pair: str
    method: str
    psnr: float
    psnr_masked: float
    ssim: float
    ssim_paper: float
    subset: str = ""


def score_pair(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None) -> dict[str, float]:
    """All metrics of one HxWx3 prediction against its HxWx3 target (mask HxW or None)."""
    pred = np.clip(pred, 0.0, 1.0)
    return {
        "psnr": psnr(pred, gt),
        "psnr_masked": psnr(pred, gt, mask) if mask is not None and mask.any() else psnr(pred, gt),
        "ssim": ssim(pred, gt),
        "ssim_paper": ssim_paper(pred, gt),
    }


def _name(sample: dict[str, Any], i: int) -> str:
    meta = sample.get("meta") or {}
    if isinstance(meta, dict):
        parts = [str(meta[k]) for k in ("sequence", "frame", "motion") if k in meta]
        if parts:
            return "/".join(parts)
    return f"pair{i:04d}"


def evaluate(
    samples: Iterable[dict[str, Any]], methods: Sequence[Method], limit: int = 0, progress: bool = False
) -> list[PairScore]:
    """Score every method on every sample (rsfix contract: rs [2,3,H,W], gs [3,H,W], mask [1,H,W])."""
    bar = None
    if progress:
        import sys

        from tqdm import tqdm

        bar = tqdm(desc="eval", unit="pair", file=sys.stderr, total=limit or None)
    scores: list[PairScore] = []
    try:
        for i, sample in enumerate(samples):
            if limit and i >= limit:
                break
            gt = _hwc(sample["gs"])
            mask = sample["mask"][0].numpy() > 0.5 if "mask" in sample else None
            name, subset = _name(sample, i), str((sample.get("meta") or {}).get("subset", ""))
            for m in methods:
                s = score_pair(m.predict(sample["rs"]), gt, mask)
                scores.append(PairScore(pair=name, method=m.name, subset=subset, **s))
            # Images another method made for this pair (e.g. a published network's outputs).
            for ref, image in (sample.get("references") or {}).items():
                scores.append(PairScore(pair=name, method=ref, subset=subset, **score_pair(image, gt, mask)))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return scores


def summarize(scores: Sequence[PairScore]) -> dict[str, dict[str, float]]:
    """Per method: the mean of each metric over pairs (inf PSNRs of perfect pairs are skipped) and 'pairs'."""
    out: dict[str, dict[str, float]] = {}
    for name in dict.fromkeys(s.method for s in scores):
        rows = [s for s in scores if s.method == name]
        res: dict[str, float] = {"pairs": float(len(rows))}
        for k in METRICS:
            vals = [getattr(s, k) for s in rows if math.isfinite(getattr(s, k))]
            res[k] = float(np.mean(vals)) if vals else float("nan")
        out[name] = res
    return out


def synth_val_samples(
    n: int, width: int, height: int, motion: str, gamma: float = 1.0, realism: str = "clean", target: str = "first"
) -> Iterable[dict[str, Any]]:
    """``n`` simulator pairs with the held-out textures ('val') and seeds no training run uses
    (``render_pair(2**31 + i)``); ``realism``: a preset of :mod:`rsfix.data.realism`."""
    from rsfix.data.datasets import render_sample
    from rsfix.data.synth import SynthConfig

    cfg = SynthConfig(width=width, height=height, gamma=gamma, motion=motion, textures="val", realism=realism)
    for i in range(n):
        yield render_sample(VAL_SEED_OFFSET + i, cfg, target)


PAIR_IMAGES = ("rs_0.png", "rs_1.png", "gs_first.png", "gs_middle.png")


def pair_folder_samples(root: str | Path, target: str = "first") -> Iterable[dict[str, Any]]:
    """The pairs of a folder of pair folders (``rsfix eval --pairs``), in name order.

    Each pair folder holds ``rs_0.png``, ``rs_1.png``, ``gs_first.png``, optionally
    ``gs_middle.png``, and optionally other PNGs named ``<method>_<target>.png`` (e.g.
    ``cvr_first.png``): another method's output, scored as a reference. Samples carry ``meta``
    (``sequence``: the folder's name, ``subset``: its prefix before ``-``) and ``references``
    ({method: HxWx3 float32 RGB [0, 1]}). ValueError (one line) for a folder that holds no pair
    folder, or a pair folder without its images or of mixed sizes.
    """
    from rsfix.data.datasets import read_rgb

    root = Path(root)
    folders = sorted(p for p in root.iterdir() if p.is_dir() and (p / "rs_0.png").is_file()) if root.is_dir() else []
    if not folders:
        raise ValueError(f"{root}: no pair folders (each holding rs_0.png, rs_1.png, gs_{target}.png)")
    for folder in folders:
        truth = folder / f"gs_{target}.png"
        missing = [p.name for p in (folder / "rs_1.png", truth) if not p.is_file()]
        if missing:
            raise ValueError(f"{folder}: no {', '.join(missing)}")
        rs = torch.stack([read_rgb(folder / "rs_0.png"), read_rgb(folder / "rs_1.png")])
        gs = read_rgb(truth)
        if rs.shape[1:] != gs.shape:
            raise ValueError(f"{folder}: the images differ in size")
        refs = {}
        for path in sorted(folder.glob(f"*_{target}.png")):
            if path.name not in PAIR_IMAGES:
                image = _hwc(read_rgb(path))
                if image.shape != _hwc(gs).shape:
                    raise ValueError(f"{path}: is {image.shape[1]}x{image.shape[0]}, not the pair's size")
                refs[path.name[: -len(f"_{target}.png")]] = image
        yield {
            "rs": rs,
            "gs": gs,
            "references": refs,
            "meta": {"sequence": folder.name, "subset": folder.name.split("-")[0]},
        }


def summarize_subsets(scores: Sequence[PairScore]) -> dict[str, dict[str, dict[str, float]]]:
    """``summarize`` per subset (in order of appearance), when the scores have subsets."""
    subsets = list(dict.fromkeys(s.subset for s in scores if s.subset))
    return {sub: summarize([s for s in scores if s.subset == sub]) for sub in subsets}


def folder_samples(root: str) -> Iterable[dict[str, Any]]:
    """Every pair of a Carla-RS / Fastec-RS / synth folder, full size, in dataset order
    (ValueError with one line for a folder of none of these layouts)."""
    from rsfix.data.datasets import open_dataset

    try:
        ds = open_dataset(root)
    except FileNotFoundError as e:
        raise ValueError(str(e)) from None
    for i in range(len(ds)):  # type: ignore[arg-type]
        yield ds[i]
