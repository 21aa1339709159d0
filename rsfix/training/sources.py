"""Where training samples come from: dataset folders or the simulator, each sample a pure
function of (seed, global sample index), and the endless loader over them (see
:mod:`rsfix.training.trainer` for the index arithmetic)."""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from rsfix.data.datasets import open_dataset, render_sample
from rsfix.training.config import MULTIPLE, TrainConfig, curriculum_progress
from rsfix.training.distributed import DistInfo

Sample = dict[str, Any]


def _generator(*keys: int) -> torch.Generator:
    """A torch Generator seeded from integer keys (e.g. seed, sample index)."""
    g = torch.Generator()
    g.manual_seed(hash(tuple(keys)) & 0x7FFF_FFFF_FFFF_FFFF)  # hash of an int tuple is stable
    return g


def training_crop(sample: Sample, width: int, gen: torch.Generator) -> Sample:
    """Crop every [..., H, W] tensor of a sample to full height x ``width`` (random offset), for
    the network: unlike :func:`rsfix.data.datasets.random_crop` (an exact crop for any
    consumer), sizes are rounded down to multiples of 16 (SUNet's stride) and flows are cut
    without re-checking their validity (the loss masks them by ``flow_valid`` as given).

    The full height is kept: a row's position in the frame is its exposure time. Height is cut
    at the bottom to a multiple of 16 and the width to ``min(width, W)`` rounded down to one.
    """
    h, w = sample["gs"].shape[-2:]
    cw = min(width, w) // MULTIPLE * MULTIPLE
    ch = h // MULTIPLE * MULTIPLE
    if cw < MULTIPLE or ch < MULTIPLE:
        raise ValueError(f"sample of {w}x{h} is smaller than {MULTIPLE}x{MULTIPLE}")
    x0 = int(torch.randint(0, w - cw + 1, (1,), generator=gen))
    out: Sample = {}
    for k, v in sample.items():
        if isinstance(v, torch.Tensor) and v.dim() >= 3 and tuple(v.shape[-2:]) == (h, w):
            out[k] = v[..., :ch, x0 : x0 + cw].contiguous()
        else:
            out[k] = v
    return out


def hflip(sample: Sample) -> Sample:
    """Mirror a sample left-right (rows, hence scanline times, are unchanged); flow x is negated."""
    out = {k: (v.flip(-1) if isinstance(v, torch.Tensor) and v.dim() >= 3 else v) for k, v in sample.items()}
    if "flow" in out:
        out["flow"] = out["flow"] * torch.tensor([-1.0, 1.0]).view(2, 1, 1)
    return out


def _plain(sample: Sample) -> Sample:
    """Keep tensors only (meta dicts of varying content do not collate); bool -> float."""
    return {k: (v.float() if v.dtype == torch.bool else v) for k, v in sample.items() if isinstance(v, torch.Tensor)}


class FolderSource:
    """Samples from map-style datasets: epoch-wise permutation, random full-height crops."""

    def __init__(self, datasets: Sequence[Dataset], crop_width: int, seed: int, hflip: bool = False) -> None:
        self.datasets = list(datasets)
        self.sizes = [len(d) for d in self.datasets]  # type: ignore[arg-type]
        self.total = sum(self.sizes)
        if self.total == 0:
            raise ValueError("the training data holds no samples")
        self.crop_width, self.seed, self.hflip = crop_width, seed, hflip

    def item(self, k: int) -> Sample:
        for d, n in zip(self.datasets, self.sizes):
            if k < n:
                return d[k]
            k -= n
        raise IndexError(k)

    def __call__(self, index: int, step: int) -> Sample:
        epoch, pos = divmod(index, self.total)
        perm = torch.randperm(self.total, generator=_generator(self.seed, epoch))
        gen = _generator(self.seed, index, 1)
        sample = training_crop(self.item(int(perm[pos])), self.crop_width, gen)
        if self.hflip and bool(torch.randint(0, 2, (1,), generator=gen)):
            sample = hflip(sample)
        return _plain(sample)


class SynthSource:
    """Pairs rendered on the fly (textures='train'); the curriculum scales size and motion ranges.

    Rendering a 320x240 pair costs about as much CPU as a training step on it, so each
    rendered pair can be used ``synth_reuse`` times in consecutive steps (each use with its
    own crop offset and, with ``hflip``, its own mirror). Sample j of step s uses pair
    ``(s // R) * B + j`` of the rank's stream, so a batch still holds B different pairs.
    """

    def __init__(self, cfg: TrainConfig, info: DistInfo = DistInfo()) -> None:
        self.cfg, self.info = cfg, info
        self._cache: dict[tuple[int, int, int], Sample] = {}

    def synth_config(self, step: int) -> Any:
        """The SynthConfig of ``step``: with the curriculum, render size and the motion bounds
        (rotation, translation, jitter amplitude) grow linearly from ``curriculum_start`` of
        their full values (sizes stay multiples of 16)."""
        from rsfix.data.synth import SynthConfig

        c = self.cfg
        base = SynthConfig(width=c.synth_width, height=c.synth_height, gamma=c.gamma, motion=c.motion, textures="train")
        p = curriculum_progress(step, c)
        if p >= 1.0:
            return base
        f = c.curriculum_start + (1.0 - c.curriculum_start) * p
        size = lambda n: max(MULTIPLE * 2, int(round(n * f / MULTIPLE)) * MULTIPLE)  # noqa: E731
        lo, hi = base.jitter_amp_deg
        return dataclasses.replace(
            base,
            width=size(c.synth_width),
            height=size(c.synth_height),
            max_rotation_deg=base.max_rotation_deg * f,
            max_translation=base.max_translation * f,
            jitter_amp_deg=(min(lo, hi * f), hi * f),
        )

    def pair(self, index: int) -> tuple[int, int]:
        """Global sample index -> (pair id in the global stream, first step that uses it)."""
        b, r = self.cfg.batch_size, max(self.cfg.synth_reuse, 1)
        w, rank = self.info.world_size, self.info.rank
        local_step = index // b // w  # index = (step * W + rank) * B + j
        j = index % b
        block = local_step // r
        return (block * w + rank) * b + j, block * r

    def __call__(self, index: int, step: int) -> Sample:
        pair_id, first_step = self.pair(index)
        cfg = self.synth_config(first_step)
        key = (pair_id, cfg.width, cfg.height)
        if key not in self._cache:
            if len(self._cache) >= 4 * self.cfg.batch_size:
                self._cache.clear()
            self._cache[key] = render_sample(hash((self.cfg.seed, pair_id, 2)) & 0x7FFF_FFFF, cfg)
        gen = _generator(self.cfg.seed, index, 1)
        sample = training_crop(self._cache[key], self.cfg.crop_width, gen)
        if self.cfg.hflip and bool(torch.randint(0, 2, (1,), generator=gen)):
            sample = hflip(sample)
        return _plain(sample)


class IndexedSamples(Dataset):
    """Position p of this rank's stream -> that sample (a pure function, so workers and resumes agree)."""

    def __init__(self, source: Callable[[int, int], Sample], batch_size: int, info: DistInfo) -> None:
        self.source, self.batch_size, self.info = source, batch_size, info

    def __len__(self) -> int:
        return sys.maxsize

    def __getitem__(self, p: int) -> Sample:
        step, j = divmod(p, self.batch_size)
        index = (step * self.info.world_size + self.info.rank) * self.batch_size + j
        return self.source(index, step)


class CountFrom(Sampler[int]):
    """Positions start, start + 1, ... (endless)."""

    def __init__(self, start: int) -> None:
        self.start = start

    def __iter__(self) -> Iterator[int]:
        p = self.start
        while True:
            yield p
            p += 1


def _open_data(root: str) -> Dataset:
    """Carla-RS, Fastec-RS or an rsfix synth folder, by layout; ValueError with one line otherwise."""
    if not Path(root).is_dir():
        raise ValueError(f"{root}: no such data folder")
    try:
        return open_dataset(root)
    except FileNotFoundError as e:
        raise ValueError(str(e)) from None


def make_source(
    cfg: TrainConfig, info: DistInfo, datasets: Sequence[Dataset] | None = None
) -> Callable[[int, int], Sample]:
    """The sample function of the configured data (``datasets`` overrides ``cfg.data``)."""
    if datasets is not None:
        return FolderSource(datasets, cfg.crop_width, cfg.seed, cfg.hflip)
    if cfg.synth:
        return SynthSource(cfg, info)
    return FolderSource([_open_data(d) for d in cfg.data], cfg.crop_width, cfg.seed, cfg.hflip)


def make_loader(
    cfg: TrainConfig, info: DistInfo, start_step: int, datasets: Sequence[Dataset] | None = None
) -> Iterator[Sample]:
    """Endless iterator over this rank's batches, starting at ``start_step``."""
    data = IndexedSamples(make_source(cfg, info, datasets), cfg.batch_size, info)
    loader = DataLoader(
        data,
        batch_size=cfg.batch_size,
        sampler=CountFrom(start_step * cfg.batch_size),
        num_workers=cfg.workers,
        persistent_workers=cfg.workers > 0,
    )
    return iter(loader)
