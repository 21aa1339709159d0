"""Dataset loaders on tiny fake trees, crops, and the on-the-fly simulator stream."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader, default_collate

from rsfix.data.datasets import CarlaRS, FastecRS, SynthStream, crop_columns, random_crop
from rsfix.data.synth import SynthConfig

H, W = 16, 24


def _png(path: Path, value: int, channels: int = 3) -> None:
    """Write a constant image whose red channel is ``value`` (green = value // 2, blue = 7)."""
    if channels == 1:
        img = np.full((H, W), value, np.uint8)
    else:
        img = np.zeros((H, W, 3), np.uint8)
        img[..., 2], img[..., 1], img[..., 0] = value, value // 2, 7  # BGR on disk
    assert cv2.imwrite(str(path), img)


def _carla_sequence(folder: Path, n: int, with_masks: bool = True) -> None:
    folder.mkdir(parents=True)
    (folder / "gt_vel.log").write_text("0 0 0 0 0 0\n")
    for k in range(n):
        _png(folder / f"{k:04d}_rs.png", 10 + k)
        _png(folder / f"{k:04d}_gs_f.png", 100 + k)
        _png(folder / f"{k:04d}_gs_m.png", 200 + k)
        if with_masks:
            mask = np.full((H, W), 255, np.uint8)
            mask[:, :k] = 0  # frame k's mask has k invalid columns
            assert cv2.imwrite(str(folder / f"{k:04d}_mask.png"), mask)


def _red(t: torch.Tensor) -> int:
    return int(round(float(t[0].mean()) * 255))


def test_carla_pairs_targets_and_masks(tmp_path: Path) -> None:
    _carla_sequence(tmp_path / "train" / "seq_a", 3)
    _carla_sequence(tmp_path / "train" / "town02" / "seq_b", 4)  # nested: found recursively
    _carla_sequence(tmp_path / "test" / "seq_c", 2)
    data = CarlaRS(tmp_path, split="train")
    assert len(data) == 2 + 3
    s = data[1]  # seq_a pair (1, 2)
    assert s["rs"].shape == (2, 3, H, W) and s["gs"].shape == (3, H, W) and s["mask"].shape == (1, H, W)
    assert s["rs"].dtype == torch.float32 and 0.0 <= float(s["rs"].min()) and float(s["rs"].max()) <= 1.0
    assert [_red(s["rs"][0]), _red(s["rs"][1])] == [11, 12]
    assert _red(s["gs"]) == 102, "target is frame i+1's gs_f"
    assert abs(float(s["gs"][1].mean()) * 255 - 51) < 1 and abs(float(s["gs"][2].mean()) * 255 - 7) < 1, "RGB order"
    assert s["mask"][0, :, :2].sum() == 0 and s["mask"][0, :, 2:].min() == 1, "mask is frame i+1's"
    assert s["meta"]["sequence"] == "seq_a" and s["meta"]["frame"] == 2
    assert _red(CarlaRS(tmp_path, split="train", target="middle")[1]["gs"]) == 202
    assert len(CarlaRS(tmp_path)) == 5 + 1
    batch = default_collate([data[0], data[1]])
    assert batch["rs"].shape == (2, 2, 3, H, W)


def test_carla_missing_masks_are_ones_and_errors_are_clear(tmp_path: Path) -> None:
    _carla_sequence(tmp_path / "s", 2, with_masks=False)
    assert float(CarlaRS(tmp_path)[0]["mask"].min()) == 1.0
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no carla-rs frame pairs"):
        CarlaRS(tmp_path / "empty")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        CarlaRS(tmp_path, split="test")
    with pytest.raises(ValueError, match="target"):
        CarlaRS(tmp_path, target="last")


def test_fastec_layout(tmp_path: Path) -> None:
    folder = tmp_path / "test" / "seq"
    folder.mkdir(parents=True)
    (folder / "meta.log").write_text("fastec\n")
    for k in range(3):
        _png(folder / f"{k:03d}_rolling.png", 20 + k)
        _png(folder / f"{k:03d}_global_first.png", 120 + k)
        _png(folder / f"{k:03d}_global_middle.png", 220 + k)
    data = FastecRS(tmp_path, split="test")
    assert len(data) == 2
    assert _red(data[1]["gs"]) == 122 and [_red(x) for x in data[1]["rs"]] == [21, 22]
    assert _red(FastecRS(tmp_path, target="middle")[0]["gs"]) == 221
    assert float(data[0]["mask"].min()) == 1.0


def test_crop_keeps_full_height(tmp_path: Path) -> None:
    _carla_sequence(tmp_path / "s", 3)
    data = CarlaRS(tmp_path, crop=(H, 8))
    s = data[1]
    assert s["rs"].shape == (2, 3, H, 8) and s["gs"].shape == (3, H, 8) and s["mask"].shape == (1, H, 8)
    with pytest.raises(ValueError, match="height"):
        random_crop(CarlaRS(tmp_path)[0], (H - 4, 8))


def test_crop_invalidates_flows_leaving_the_crop() -> None:
    flow = torch.zeros(2, 2, 4, 10)
    flow[:, 0] = 3.0  # everything moves 3 px right
    sample = {
        "rs": torch.rand(2, 3, 4, 10),
        "gs": torch.rand(3, 4, 10),
        "mask": torch.ones(1, 4, 10),
        "flow": flow,
        "flow_valid": torch.ones(2, 1, 4, 10),
    }
    out = crop_columns(sample, 2, 5)
    assert out["flow"].shape == (2, 2, 4, 5)
    np.testing.assert_array_equal(out["flow_valid"][0, 0, 0].numpy(), [1, 1, 0, 0, 0])
    torch.testing.assert_close(out["rs"], sample["rs"][..., 2:7])


def test_synth_stream_is_deterministic_cropped_and_collatable() -> None:
    cfg = SynthConfig(width=40, height=32, textures="procedural")
    stream = SynthStream(cfg, seed=3, crop=(32, 24))
    a = [s for _, s in zip(range(3), stream)]
    b = [s for _, s in zip(range(3), SynthStream(cfg, seed=3, crop=(32, 24)))]
    for x, y in zip(a, b):
        torch.testing.assert_close(x["rs"], y["rs"])
        torch.testing.assert_close(x["flow"], y["flow"])
    assert not torch.equal(a[0]["rs"], a[1]["rs"])
    s = a[0]
    assert s["rs"].shape == (2, 3, 32, 24) and s["gs"].shape == (3, 32, 24) and s["mask"].shape == (1, 32, 24)
    assert s["flow"].shape == (2, 2, 32, 24) and s["flow_valid"].shape == (2, 1, 32, 24)
    batch = default_collate(a)
    assert batch["rs"].shape == (3, 2, 3, 32, 24)
    assert not torch.equal(SynthStream(cfg, seed=4).sample(0)["rs"], SynthStream(cfg, seed=3).sample(0)["rs"][..., :40])
    with pytest.raises(ValueError, match="height"):
        SynthStream(cfg, seed=0, crop=(16, 24))
    middle = SynthStream(cfg, seed=3, target="middle").sample(0)
    assert "flow" not in middle


def test_synth_stream_workers_split_the_indices() -> None:
    cfg = SynthConfig(width=16, height=16, textures="procedural", max_foreground=0)
    loader = DataLoader(SynthStream(cfg, seed=1), batch_size=None, num_workers=2)
    indices = []
    for _, s in zip(range(6), loader):
        indices.append(s["meta"]["index"])
    assert sorted(indices) == list(range(6))


def test_open_dataset_recognises_layouts(tmp_path: Path) -> None:
    from rsfix.data.datasets import SynthFolder, open_dataset

    _carla_sequence(tmp_path / "carla" / "s", 2)
    assert isinstance(open_dataset(tmp_path / "carla"), CarlaRS)
    _carla_sequence(tmp_path / "synth" / "seq_0000", 2)
    (tmp_path / "synth" / "seq_0000" / "meta.json").write_text('{"gamma": 0.7, "motion_kind": "smooth"}')
    synth = open_dataset(tmp_path / "synth")
    assert isinstance(synth, SynthFolder) and synth[0]["meta"]["gamma"] == 0.7
    (tmp_path / "none").mkdir()
    with pytest.raises(FileNotFoundError):
        open_dataset(tmp_path / "none")
