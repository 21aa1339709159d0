"""Which torch device a method runs on: ``--device`` names to ``torch.device``, with one-line errors."""

from __future__ import annotations

import torch


def select_device(name: str = "auto") -> torch.device:
    """ "auto" (CUDA > MPS > CPU), "cpu", "cuda", "cuda:N" or "mps" -> torch.device.

    Raises ValueError with a one-line message for a device this machine lacks.
    """
    name = name.strip().lower()
    if name == "auto":
        if torch.cuda.is_available():
            return torch.device("cuda")
        if torch.backends.mps.is_available():
            return torch.device("mps")
        return torch.device("cpu")
    try:
        dev = torch.device(name)
    except RuntimeError as err:
        raise ValueError(f"unknown device {name!r}: use auto, cpu, cuda, cuda:N or mps") from err
    if dev.type == "cpu":
        return dev
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(
                (
                    f"device {name!r} requested but CUDA is not available (this PyTorch build or machine has no "
                    "usable NVIDIA GPU); use --device cpu"
                )
            )
        count = torch.cuda.device_count()
        if dev.index is not None and dev.index >= count:
            raise ValueError(
                f"device {name!r} does not exist: this machine has {count} CUDA device(s), cuda:0..cuda:{count - 1}"
            )
        return dev
    if dev.type == "mps":
        if not torch.backends.mps.is_available():
            raise ValueError(f"device {name!r} requested but MPS (Apple GPU) is not available; use --device cpu")
        return dev
    raise ValueError(f"unsupported device {name!r}: use auto, cpu, cuda, cuda:N or mps")


def free_cores(samples: int = 5, interval_s: float = 0.01) -> int:
    """CPU cores not busy with other processes right now (at least 1).

    Counts runnable tasks (Linux ``/proc/loadavg``'s fourth field, which includes this
    process) over a few samples: unlike the load average it sees busy neighbours at once.
    Elsewhere, all usable cores.
    """
    import os
    import time

    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    counts = []
    for _ in range(samples):
        try:
            with open("/proc/loadavg") as f:
                counts.append(int(f.read().split()[3].split("/")[0]) - 1)  # minus this process
        except (OSError, ValueError, IndexError):
            return cores
        time.sleep(interval_s)
    busy = sorted(counts)[len(counts) // 2]
    return max(1, min(cores, cores - busy))
