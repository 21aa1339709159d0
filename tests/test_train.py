"""The trainer: resumable checkpoints (bit-for-bit), logs, export, schedules, data plumbing, DDP."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp
from torch.utils.data import Dataset
from typer.testing import CliRunner

from rsfix.model.checkpoint import read_weights
from rsfix.training.checkpoints import export_fp16
from rsfix.training.config import TrainConfig, flow_weight_at, loss_weights_at, lr_at
from rsfix.training.distributed import DistInfo
from rsfix.training.losses import LossWeights
from rsfix.training.sources import IndexedSamples, SynthSource, hflip, training_crop
from rsfix.training.trainer import train


class TinyPairs(Dataset):
    """In-memory pairs (32 x 80): frame 2 is frame 1 shifted by 4 px, GT halfway; with GT flows."""

    def __init__(self, n: int = 4, h: int = 32, w: int = 80) -> None:
        g = torch.Generator().manual_seed(0)
        self.items = []
        for i in range(n):
            base = torch.rand(3, h, w + 8, generator=g)
            flow = torch.zeros(2, 2, h, w)
            flow[0, 0], flow[1, 0] = 2.0, -2.0
            self.items.append(
                {
                    "rs": torch.stack([base[:, :, :w], base[:, :, 4 : w + 4]]),
                    "gs": base[:, :, 2 : w + 2],
                    "mask": torch.ones(1, h, w),
                    "flow": flow,
                    "flow_valid": torch.ones(2, 1, h, w),
                    "meta": {"i": i},
                }
            )

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict:
        return self.items[i]


def _cfg(out: Path, **kw: object) -> TrainConfig:
    base = dict(
        out=str(out),
        data=["tiny"],
        steps=4,
        batch_size=2,
        crop_width=64,
        precision="fp32",
        device="cpu",
        progress=False,
        lr=3e-4,
        flow_loss=1.0,
        flow_loss_steps=3,
        save_every=100,
        hflip=True,
    )
    base.update(kw)
    return TrainConfig(**base)  # type: ignore[arg-type]


def test_resume_continues_bit_for_bit(tmp_path: Path) -> None:
    straight = train(_cfg(tmp_path / "a"), [TinyPairs()])
    assert straight["step"] == 4 and straight["samples"] == 8
    train(_cfg(tmp_path / "b", steps=2), [TinyPairs()])
    resumed = train(_cfg(tmp_path / "b", resume=True), [TinyPairs()])
    assert resumed["step"] == 4
    a, info_a = read_weights(tmp_path / "a" / "last.safetensors")
    b, info_b = read_weights(tmp_path / "b" / "last.safetensors")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert info_b.metadata["steps"] == "4" and info_b.metadata["samples"] == "8"
    assert info_b.metadata["target"] == "first" and info_b.metadata["readout"] == "1.0"
    # The log of the resumed run reads like the straight one: steps 1..4 once each, same losses.
    log_a = [json.loads(x) for x in (tmp_path / "a" / "log.jsonl").read_text().splitlines()]
    log_b = [json.loads(x) for x in (tmp_path / "b" / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log_b] == [1, 2, 3, 4]
    assert [r["total"] for r in log_a] == [r["total"] for r in log_b]
    for key in ("samples", "recon", "perceptual", "consistency", "smooth", "flow", "lr", "seconds", "samples_per_s"):
        assert key in log_b[0]
    assert log_b[0]["flow_weight"] == 1.0 and log_b[-1]["flow_weight"] == 0.0  # annealed over 3 steps
    state = torch.load(tmp_path / "b" / "state.pt", weights_only=True)
    assert state["step"] == 4 and "optimizer" in state and "rng" in state


def test_an_existing_run_is_not_overwritten_without_resume(tmp_path: Path) -> None:
    train(_cfg(tmp_path, steps=1), [TinyPairs()])
    with pytest.raises(ValueError, match="--resume"):
        train(_cfg(tmp_path, steps=2), [TinyPairs()])


def test_export_writes_fp16_weights_under_25_mb(tmp_path: Path) -> None:
    from rsfix.model import SUNet

    path = tmp_path / "w.safetensors"
    export_fp16(SUNet(), path, _cfg(tmp_path), step=7, samples=28)
    sd, info = read_weights(path)
    assert all(v.dtype == torch.float16 for v in sd.values())
    assert path.stat().st_size <= 25_000_000
    assert info.metadata["steps"] == "7"


def test_schedules() -> None:
    cfg = TrainConfig(lr=1e-3, warmup=10, schedule="cosine", steps=110, min_lr_ratio=0.0)
    assert lr_at(0, cfg) == pytest.approx(1e-4)
    assert lr_at(9, cfg) == pytest.approx(1e-3)
    assert lr_at(60, cfg) == pytest.approx(0.5e-3)
    assert lr_at(110, cfg) == pytest.approx(0.0, abs=1e-12)
    step = TrainConfig(lr=1.0, schedule="step", step_every=5)
    assert [lr_at(s, step) for s in (0, 4, 5, 10)] == [1.0, 1.0, 0.5, 0.25]
    fl = TrainConfig(flow_loss=2.0, flow_loss_hold=10, flow_loss_steps=20, flow_only_steps=5)
    assert [flow_weight_at(s, fl) for s in (0, 10, 15, 20, 99)] == [2.0, 2.0, 1.0, 0.0, 0.0]
    early, late, final = loss_weights_at(4, fl), loss_weights_at(5, fl), loss_weights_at(20, fl)
    assert early.recon == early.full_res == early.consistency == 0 and early.flow == 2.0
    assert (late.recon, late.full_res, late.consistency, late.smooth, late.flow) == (10, 20, 5, 0.1, 2.0)
    assert final == LossWeights()  # the paper's objective at the end


def test_crop_keeps_full_height_and_hflip_negates_horizontal_flow() -> None:
    sample = TinyPairs(h=40)[0]
    crop = training_crop(sample, 48, torch.Generator().manual_seed(3))
    assert crop["rs"].shape == (2, 3, 32, 48)  # full height (cut to a multiple of 16), 48 wide
    assert crop["flow"].shape == (2, 2, 32, 48)
    flipped = hflip(crop)
    assert torch.equal(flipped["rs"][..., 0], crop["rs"][..., -1])
    assert torch.equal(flipped["flow"][:, 0], -crop["flow"][:, 0].flip(-1))
    assert torch.equal(flipped["flow"][:, 1], crop["flow"][:, 1].flip(-1))


def test_ranks_and_steps_get_different_samples() -> None:
    seen = {}
    src = lambda index, step: {"index": torch.tensor(index)}  # noqa: E731
    for rank in (0, 1):
        data = IndexedSamples(src, batch_size=3, info=DistInfo(rank=rank, world_size=2))
        seen[rank] = [int(data[p]["index"]) for p in range(9)]
    assert sorted(seen[0] + seen[1]) == list(range(18))


def test_curriculum_grows_render_size_and_motion() -> None:
    src = SynthSource(TrainConfig(synth=True, synth_width=320, synth_height=240, curriculum=True, curriculum_steps=100))
    first, mid, last = src.synth_config(0), src.synth_config(50), src.synth_config(100)
    assert (first.width, first.height) == (160, 128)
    assert first.width < mid.width < last.width == 320 and last.height == 240
    assert first.max_rotation_deg == pytest.approx(last.max_rotation_deg / 2)
    assert all(c.width % 16 == 0 and c.height % 16 == 0 for c in (first, mid, last))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank: int, world: int, port: int, out: str) -> None:
    os.environ.update(
        RANK=str(rank), WORLD_SIZE=str(world), LOCAL_RANK=str(rank), MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port)
    )
    torch.set_num_threads(1)
    cfg = _cfg(Path(out) / "run", steps=2, batch_size=1, crop_width=32)
    result = train(cfg, [TinyPairs()])
    torch.save(result["model"].state_dict(), Path(out) / f"rank{rank}.pt")


def test_ddp_two_gloo_processes_keep_replicas_identical(tmp_path: Path) -> None:
    mp.spawn(_ddp_worker, args=(2, _free_port(), str(tmp_path)), nprocs=2, join=True)
    r0 = torch.load(tmp_path / "rank0.pt", weights_only=True)
    r1 = torch.load(tmp_path / "rank1.pt", weights_only=True)
    assert all(torch.equal(r0[k], r1[k]) for k in r0)
    saved, info = read_weights(tmp_path / "run" / "last.safetensors")
    assert all(torch.equal(saved[k], r0[k]) for k in r0)
    assert info.metadata["samples"] == "4"  # 2 steps x 2 ranks x batch 1
    log = [json.loads(x) for x in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [1, 2]  # only rank 0 writes


def test_cli_rejects_bad_input_with_one_line(tmp_path: Path) -> None:
    from rsfix.cli.main import app

    runner = CliRunner()
    res = runner.invoke(app, ["train", "--out", str(tmp_path), "--steps", "1"])
    assert res.exit_code == 1 and res.stderr.startswith("rsfix: error: no training data")
    res = runner.invoke(app, ["train", "--synth", "--synth-width", "100", "--out", str(tmp_path)])
    assert res.exit_code == 1 and "multiples of 16" in res.stderr and len(res.stderr.splitlines()) == 1


def test_cli_missing_data_folder_is_one_line_on_stderr(tmp_path: Path) -> None:
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "rsfix", "train", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "o"), "-q"],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])},
    )
    assert proc.returncode == 1
    assert proc.stderr.strip() == f"rsfix: error: {tmp_path / 'nope'}: no such data folder"
    assert not (tmp_path / "o").exists()


def test_sigterm_stops_after_the_current_step_and_saves_a_checkpoint(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    script = (
        "import sys; sys.path.insert(0, sys.argv[1]); from test_train import TinyPairs, _cfg; "
        "from pathlib import Path; from rsfix.training.trainer import train; "
        "r = train(_cfg(Path(sys.argv[2]), steps=10_000), [TinyPairs()]); print(r['step'], r['stopped'])"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1]), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-c", script, str(Path(__file__).parent), str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    log = tmp_path / "log.jsonl"
    deadline = time.time() + 90
    while time.time() < deadline and not (log.exists() and log.read_text().count("\n") >= 2):
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    step, stopped = out.split()
    assert stopped == "True" and int(step) >= 2
    state = torch.load(tmp_path / "state.pt", weights_only=True)
    assert state["step"] == int(step)
    assert json.loads(log.read_text().splitlines()[-1])["step"] == int(step)
