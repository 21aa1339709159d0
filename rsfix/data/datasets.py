"""Dataset loaders (Carla-RS, Fastec-RS, simulator folders) and an on-the-fly simulator stream.

Every dataset yields samples in the contract of :mod:`rsfix.data` (float32 tensors, RGB,
[0, 1]): ``rs`` [2, 3, H, W], ``gs`` [3, H, W], ``mask`` [1, H, W], optional ``flow``
[2, 2, H, W] and ``flow_valid`` [2, 1, H, W], and ``meta`` (plain values). A sample is the
pair (i, i+1) of a sequence; its target is frame i+1's GS image at the first scanline
(``target="first"``, SUNet's) or at the middle scanline (``target="middle"``).

Crops keep the full height: row y of an RS frame was exposed at ``k + gamma * y / H``, so a
crop that drops rows would shift every remaining row's exposure time relative to the target
(the first scanline of the full frame) by an amount the network cannot see. Cropping columns
leaves the timing untouched (the paper trains on full-height x 256 crops).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Iterator

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset, IterableDataset, get_worker_info

from rsfix.data.synth import SynthConfig, render_pair, sample_seed

TARGETS = ("first", "middle")


# ----------------------------------------------------------------------------- helpers


def read_rgb(path: Path) -> torch.Tensor:
    """Read an 8-bit image file as a [3, H, W] float32 RGB tensor in [0, 1] (OpenCV reads BGR)."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise OSError(f"cannot read image {path}")
    return torch.from_numpy(np.ascontiguousarray(img[..., ::-1])).permute(2, 0, 1).float().div_(255.0)


def read_mask(path: Path) -> torch.Tensor:
    """Read a mask image as a [1, H, W] float32 tensor of 0/1 (pixels above half range are 1)."""
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise OSError(f"cannot read mask {path}")
    return torch.from_numpy((img > 127).astype(np.float32))[None]


def crop_columns(sample: dict[str, Any], x0: int, width: int) -> dict[str, Any]:
    """Crop columns [x0, x0 + width) of every image-like entry of a sample, keeping all rows.

    Flows keep their values (source and target are cropped by the same offset) but a flow
    whose target column leaves the crop becomes invalid.
    """
    out = dict(sample)
    for key in ("rs", "gs", "mask", "flow", "flow_valid"):
        if key in sample:
            out[key] = sample[key][..., x0 : x0 + width].contiguous()
    if "flow" in sample and "flow_valid" in sample:
        xs = torch.arange(width, dtype=torch.float32)
        target_x = xs + out["flow"][:, 0]
        inside = (target_x >= 0) & (target_x <= width - 1)
        out["flow_valid"] = out["flow_valid"] * inside[:, None].float()
    return out


def random_crop(
    sample: dict[str, Any], crop: tuple[int, int], generator: torch.Generator | None = None
) -> dict[str, Any]:
    """Random crop (height, width) of a sample; the height must be the full image height.

    Raises ValueError otherwise (see the module docstring: dropping rows breaks the scanline
    timing) or when the crop is wider than the image.
    """
    h, w = sample["rs"].shape[-2:]
    ch, cw = crop
    if ch != h:
        raise ValueError(f"crop height {ch} must equal the image height {h}: RS rows carry their exposure time")
    if cw > w or cw < 1:
        raise ValueError(f"crop width {cw} must be in [1, {w}]")
    x0 = int(torch.randint(0, w - cw + 1, (1,), generator=generator))
    return crop_columns(sample, x0, cw)


def _check_target(target: str) -> None:
    if target not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}, got {target!r}")


def _sequence_dirs(root: Path, marker: str) -> list[Path]:
    """Folders under ``root`` (recursively, sorted) holding a file named ``marker``."""
    if not root.is_dir():
        raise FileNotFoundError(f"dataset folder {root} does not exist")
    return sorted(
        p.parent
        for p in root.rglob(marker)
        if not any(part.startswith(".") for part in p.parent.relative_to(root).parts)
    )


def _frame_indices(folder: Path, pattern: str) -> list[int]:
    """Sorted frame numbers of files matching ``pattern`` (a regex with one group) in ``folder``."""
    rx = re.compile(pattern)
    return sorted(int(m.group(1)) for p in folder.iterdir() if (m := rx.fullmatch(p.name)))


class _PairFolders(Dataset):
    """Pairs (i, i+1) of consecutive frames over sequence folders; subclasses name the files."""

    marker = ""
    rs_name = ""
    rs_regex = ""
    target_names: dict[str, str] = {}
    mask_name: str | None = None
    dataset_name = ""

    def __init__(
        self, root: str | Path, split: str | None = None, target: str = "first", crop: tuple[int, int] | None = None
    ) -> None:
        _check_target(target)
        base = Path(root) / split if split else Path(root)
        self.root = base
        self.target = target
        self.crop = crop
        self.pairs: list[tuple[Path, int, int]] = []
        for folder in _sequence_dirs(base, self.marker):
            frames = _frame_indices(folder, self.rs_regex)
            present = set(frames)
            self.pairs += [(folder, i, i + 1) for i in frames if i + 1 in present]
        if not self.pairs:
            raise FileNotFoundError(f"no {self.dataset_name} frame pairs under {base} (folders holding {self.marker})")

    def __len__(self) -> int:
        return len(self.pairs)

    def _meta(self, folder: Path, frame: int) -> dict[str, Any]:
        return {
            "sequence": str(folder.relative_to(self.root)),
            "frame": frame,
            "gamma": 1.0,
            "motion": self.dataset_name,
        }

    def __getitem__(self, index: int) -> dict[str, Any]:
        folder, i, j = self.pairs[index]
        rs = torch.stack([read_rgb(folder / (self.rs_name % k)) for k in (i, j)])
        gs = read_rgb(folder / (self.target_names[self.target] % j))
        mask_path = folder / (self.mask_name % j) if self.mask_name else None
        if mask_path is not None and mask_path.is_file():
            mask = read_mask(mask_path)
        else:
            mask = torch.ones(1, *gs.shape[1:])
        sample: dict[str, Any] = {"rs": rs, "gs": gs, "mask": mask, "meta": self._meta(folder, j)}
        sample.update(self._extra(folder, j))
        if self.crop is not None:
            sample = random_crop(sample, self.crop)
        return sample

    def _extra(self, folder: Path, frame: int) -> dict[str, Any]:
        return {}


class CarlaRS(_PairFolders):
    """Carla-RS as published: sequence folders holding ``gt_vel.log`` with ``%04d_rs.png``,
    ``%04d_gs_f.png``, ``%04d_gs_m.png`` and ``%04d_mask.png``. ``split`` ("train", "test")
    selects a sub-folder of ``root``. The mask of pair (i, i+1) is frame i+1's ``_mask.png``
    (ones when missing); Carla-RS ships one mask per frame, used for either target.
    ``crop``: (full height, width) random crop per sample."""

    marker = "gt_vel.log"
    rs_name = "%04d_rs.png"
    rs_regex = r"(\d{4})_rs\.png"
    target_names = {"first": "%04d_gs_f.png", "middle": "%04d_gs_m.png"}
    mask_name = "%04d_mask.png"
    dataset_name = "carla-rs"


class FastecRS(_PairFolders):
    """Fastec-RS: sequence folders holding ``meta.log`` with ``%03d_rolling.png``,
    ``%03d_global_first.png`` and ``%03d_global_middle.png``; no masks (all ones)."""

    marker = "meta.log"
    rs_name = "%03d_rolling.png"
    rs_regex = r"(\d{3})_rolling\.png"
    target_names = {"first": "%03d_global_first.png", "middle": "%03d_global_middle.png"}
    mask_name = None
    dataset_name = "fastec-rs"


class SynthFolder(_PairFolders):
    """Folders written by ``rsfix synth``: the Carla-RS layout plus ``meta.json`` per sequence
    and, with ``--flows``, ``%04d_flow.npz`` (ground-truth flows of pair (i-1, i) to frame i's
    ``gs_f``). Flows are returned only for ``target="first"`` (they point to ``gs_f``)."""

    marker = "meta.json"
    rs_name = "%04d_rs.png"
    rs_regex = r"(\d{4})_rs\.png"
    target_names = {"first": "%04d_gs_f.png", "middle": "%04d_gs_m.png"}
    mask_name = "%04d_mask.png"
    dataset_name = "synth"

    def _meta(self, folder: Path, frame: int) -> dict[str, Any]:
        info = json.loads((folder / "meta.json").read_text())
        return {
            "sequence": str(folder.relative_to(self.root)),
            "frame": frame,
            "gamma": float(info["gamma"]),
            "motion": str(info["motion_kind"]),
        }

    def _extra(self, folder: Path, frame: int) -> dict[str, Any]:
        path = folder / ("%04d_flow.npz" % frame)
        if self.target != "first" or not path.is_file():
            return {}
        with np.load(path) as data:
            return flow_tensors(data["flow"], data["flow_valid"])


def flow_tensors(flow: np.ndarray, valid: np.ndarray) -> dict[str, torch.Tensor]:
    """Simulator flows [2, H, W, 2] and validity [2, H, W] -> contract tensors
    ``flow`` [2, 2, H, W] float32 and ``flow_valid`` [2, 1, H, W] float32 0/1."""
    return {
        "flow": torch.from_numpy(np.ascontiguousarray(flow, dtype=np.float32)).permute(0, 3, 1, 2).contiguous(),
        "flow_valid": torch.from_numpy(np.asarray(valid, dtype=np.float32))[:, None],
    }


def pair_to_sample(pair: dict[str, Any], target: str = "first") -> dict[str, Any]:
    """Convert a :func:`rsfix.data.synth.render_pair` result to a sample of the contract.

    Flows (which point to ``gs_f``) are included for ``target="first"`` only.
    """
    _check_target(target)
    gs = pair["gs_f"] if target == "first" else pair["gs_m"]
    sample: dict[str, Any] = {
        "rs": torch.from_numpy(np.ascontiguousarray(pair["rs"])).permute(0, 3, 1, 2).contiguous(),
        "gs": torch.from_numpy(np.ascontiguousarray(gs)).permute(2, 0, 1).contiguous(),
        "mask": torch.from_numpy(pair["mask"].astype(np.float32))[None],
        "meta": {
            "sequence": f"synth-{pair['meta']['seed']}",
            "frame": 1,
            "gamma": float(pair["meta"]["gamma"]),
            "motion": str(pair["meta"]["motion_kind"]),
        },
    }
    if target == "first":
        sample.update(flow_tensors(pair["flow"], pair["flow_valid"]))
    return sample


def render_sample(seed: int, cfg: SynthConfig, target: str = "first") -> dict[str, Any]:
    """One simulator pair as a sample of the contract (target ``first``: with GT flows)."""
    return pair_to_sample(render_pair(seed, cfg), target)


class SynthStream(IterableDataset):
    """An endless stream of simulated pairs rendered on the fly.

    Sample n of the stream is ``render_pair(sample_seed(seed, n), cfg)``; DataLoader worker
    w of W renders samples w, w + W, w + 2W, ... so the stream is deterministic and
    duplicate-free whatever the number of workers (the interleaving order across workers
    follows the DataLoader). ``crop``: (full height, width) random crop, its column drawn from
    the sample's seed. ``target``: "first" (with flows) or "middle".
    """

    def __init__(self, cfg: SynthConfig, seed: int, crop: tuple[int, int] | None = None, target: str = "first") -> None:
        _check_target(target)
        if crop is not None and crop[0] != cfg.height:
            raise ValueError(
                f"crop height {crop[0]} must equal the image height {cfg.height}: RS rows carry their exposure time"
            )
        self.cfg = cfg
        self.seed = seed
        self.crop = crop
        self.target = target

    def sample(self, index: int) -> dict[str, Any]:
        """Sample number ``index`` of the stream."""
        s = sample_seed(self.seed, index)
        out = pair_to_sample(render_pair(s, self.cfg), self.target)
        out["meta"]["index"] = index
        if self.crop is not None:
            out = random_crop(out, self.crop, torch.Generator().manual_seed(s))
        return out

    def __iter__(self) -> Iterator[dict[str, Any]]:
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info is not None else (0, 1)
        index = worker
        while True:
            yield self.sample(index)
            index += workers


def open_dataset(
    root: str | Path, split: str | None = None, target: str = "first", crop: tuple[int, int] | None = None
) -> Dataset:
    """Open a folder by its layout: ``rsfix synth`` output (``meta.json`` beside ``gt_vel.log``),
    Carla-RS (``gt_vel.log``) or Fastec-RS (``meta.log``). Raises FileNotFoundError otherwise."""
    base = Path(root) / split if split else Path(root)
    if not base.is_dir():
        raise FileNotFoundError(f"dataset folder {base} does not exist")
    carla = [p.parent for p in base.rglob("gt_vel.log")]
    if carla and all((folder / "meta.json").is_file() for folder in carla):
        return SynthFolder(root, split, target, crop)
    if carla:
        return CarlaRS(root, split, target, crop)
    if any(base.rglob("meta.log")):
        return FastecRS(root, split, target, crop)
    raise FileNotFoundError(f"{base} holds no Carla-RS (gt_vel.log), Fastec-RS (meta.log) or rsfix synth sequences")
