"""Resumable training state: fp32 weights (``last.safetensors``), optimizer/scaler/RNG state
(``state.pt``), each written atomically, and the fp16 export that ships."""

from __future__ import annotations

import dataclasses
import json
import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn as nn

from rsfix.model.checkpoint import read_weights, save_safetensors
from rsfix.training.config import TrainConfig

WEIGHTS_NAME = "last.safetensors"
STATE_NAME = "state.pt"
LOG_NAME = "log.jsonl"


def _atomic_torch_save(obj: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".part")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def rng_state() -> dict[str, Any]:
    """RNG states of python, numpy and torch as tensors / plain types (weights_only-loadable)."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    state: dict[str, Any] = {
        "python": random.getstate(),
        "numpy": (kind, torch.from_numpy(keys.astype(np.int64)), int(pos), int(has_gauss), float(cached)),
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Inverse of :func:`rng_state`."""
    py = state["python"]
    random.setstate((py[0], tuple(py[1]), py[2]))
    kind, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def weights_metadata(cfg: TrainConfig, step: int, samples: int) -> dict[str, str]:
    """Metadata stored with every weights file written by the trainer."""
    return {
        "training_data": cfg.data_description(),
        "readout": str(cfg.gamma),
        "target": "first",
        "steps": str(step),
        "samples": str(samples),
    }


def save_checkpoint(
    out: Path,
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    scaler: Any,
    cfg: TrainConfig,
    step: int,
    samples: int,
    seconds: float = 0.0,
) -> None:
    """Write ``last.safetensors`` (fp32 weights) then ``state.pt``, each atomically."""
    out.mkdir(parents=True, exist_ok=True)
    save_safetensors(model.state_dict(), out / WEIGHTS_NAME, **weights_metadata(cfg, step, samples))
    state = {
        "step": step,
        "samples": samples,
        "optimizer": optimizer.state_dict(),
        "scaler": scaler.state_dict() if scaler is not None else {},
        "rng": rng_state(),
        "config": dataclasses.asdict(cfg),
        "data_position": step * cfg.batch_size,
        "seconds": seconds,
    }
    _atomic_torch_save(state, out / STATE_NAME)


def load_checkpoint(
    out: Path, model: nn.Module, optimizer: torch.optim.Optimizer, scaler: Any
) -> tuple[int, int, float]:
    """Restore weights, optimizer, scaler and RNG states from ``out``; returns (step, samples, seconds)."""
    sd, info = read_weights(out / WEIGHTS_NAME)
    state = torch.load(out / STATE_NAME, map_location="cpu", weights_only=True)
    if info.metadata.get("steps") != str(state["step"]):
        raise ValueError(
            f"{out}: {WEIGHTS_NAME} (step {info.metadata.get('steps')}) and {STATE_NAME} "
            f"(step {state['step']}) do not match; the run was cut while saving"
        )
    model.load_state_dict(sd, strict=True)
    optimizer.load_state_dict(state["optimizer"])
    if scaler is not None and state.get("scaler"):
        scaler.load_state_dict(state["scaler"])
    set_rng_state(state["rng"])
    return int(state["step"]), int(state["samples"]), float(state.get("seconds", 0.0))


def export_fp16(model: nn.Module, path: str | Path, cfg: TrainConfig, step: int, samples: int) -> None:
    """Write the weights as an fp16 rsfix safetensors file (the shipped format, ~21.6 MB)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    save_safetensors(model.state_dict(), path, dtype=torch.float16, **weights_metadata(cfg, step, samples))


def trim_log(path: Path, step: int) -> None:
    """Drop log lines beyond ``step`` (they belong to work lost after the last checkpoint)."""
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln)["step"] <= step]
    path.write_text("".join(ln + "\n" for ln in keep))
