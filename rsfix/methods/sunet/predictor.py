"""The numpy-facing SUNet predictor: uint8 RGB frames in, corrected frames and flows out."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from rsfix.methods.base import Correction, correct_first_by_time_reversal
from rsfix.methods.device import select_device
from rsfix.methods.sunet.runner import InferenceConfig, SUNetRunner, select_precision
from rsfix.model import SUNet
from rsfix.model.checkpoint import WeightsInfo, load_sunet


def load_model(weights: str | Path | None = None, device: str | torch.device = "cpu") -> tuple[SUNet, WeightsInfo]:
    """Load SUNet from an official ``.pth`` or rsfix ``.safetensors`` (None: the shipped model,
    :func:`rsfix.methods.weights.default_weights_path`).

    Raises FileNotFoundError when ``weights`` is None and no shipped model is found, and
    rsfix.model.checkpoint.CheckpointError for a bad file.
    """
    from rsfix.methods.weights import WEIGHTS_ENV, default_weights_path

    path = Path(weights) if weights is not None else default_weights_path()
    if path is None:
        raise FileNotFoundError(
            f"no SUNet weights found: pass a weights file or set {WEIGHTS_ENV} (see weights/README.md)"
        )
    return load_sunet(path, device=device)


def _to_tensor(frames: Sequence[np.ndarray], device: torch.device) -> torch.Tensor:
    """N HxWx3 uint8 RGB -> [N, 3, H, W] float32 in [0, 1] on ``device``."""
    for f in frames:
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
            raise ValueError(f"frames must be HxWx3 uint8 RGB, got {f.dtype} {f.shape}")
    x = torch.from_numpy(np.stack(frames)).to(device)
    return x.permute(0, 3, 1, 2).float().div_(255.0)


def _to_uint8(images: torch.Tensor) -> np.ndarray:
    """[N, 3, H, W] float in [0, 1] -> N x H x W x 3 uint8 (rounded)."""
    return images.clamp(0, 1).mul(255.0).round_().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()


class SUNetPredictor:
    """Correct RS frame pairs with SUNet; implements :class:`rsfix.methods.base.Corrector`.

    Args:
        model: a loaded SUNet (see :func:`load_model`).
        device: "auto" (CUDA, then MPS, then CPU), "cpu", "cuda", "cuda:N", "mps", or a torch.device.
        precision: "auto" (fp16/bf16 on GPU, bf16 on CPUs with AMX, else fp32), "fp32", "bf16", "fp16".
        weights: the file the model came from (reported by :meth:`describe`).

    SUNet is trained for one target time (the later frame's first scanline), so a video's
    frame 0 comes from the time-reversed pair (:func:`correct_first_by_time_reversal`).

    Example:
        >>> model, _ = load_model("weights/rsfix-sunet-synth.safetensors")  # doctest: +SKIP
        >>> out = SUNetPredictor(model).correct(frame0, frame1)             # doctest: +SKIP
        >>> out.image.shape, out.flow_cur.shape                             # doctest: +SKIP
        ((480, 640, 3), (480, 640, 2))
    """

    name = "sunet"
    lookahead = 0
    frame_dtype = np.uint8

    def __init__(
        self, model: SUNet, device: str | torch.device = "auto", precision: str = "auto", weights: str | None = None
    ) -> None:
        self.weights = weights
        self.notes: list[str] = []  # remarks for the user (e.g. how these weights measured)
        dev = device if isinstance(device, torch.device) else select_device(device)
        self.config = InferenceConfig(device=dev, precision=select_precision(precision, dev))
        self.runner = SUNetRunner(model.to(dev).eval(), self.config)
        self.max_batch: int | None = None  # lowered on out-of-memory
        # The last frame seen (a copy) and its encoder features: in a sliding window it is
        # the first frame of the next pair, whose features need not be computed again.
        self._last: tuple[np.ndarray, list[torch.Tensor]] | None = None

    @property
    def device(self) -> torch.device:
        return self.config.device

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "method": self.name,
            "weights": self.weights,
            "device": str(self.device),
            "precision": self.config.precision,
        }
        return {**out, "notes": list(self.notes)} if self.notes else out

    def correct_first(self, first: np.ndarray, second: np.ndarray, want_flow: bool = False) -> Correction:
        """A video's frame 0: the time-reversed pair's correction (see the class docstring)."""
        return correct_first_by_time_reversal(self, first, second, want_flow)

    def correct(self, prev: np.ndarray, cur: np.ndarray) -> Correction:
        """One pair of HxWx3 uint8 RGB frames (top-to-bottom scan) -> the GS frame at ``cur``'s first scanline."""
        return self.correct_batch([prev], [cur], want_flow=True)[0]

    def correct_batch(
        self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool = False
    ) -> list[Correction]:
        """N pairs -> N corrections; halves the batch and retries on out-of-memory."""
        n = len(prev)
        step = min(n, self.max_batch or n)
        out: list[Correction] = []
        i = 0
        while i < n:
            try:
                out.extend(self._run(prev[i : i + step], cur[i : i + step], want_flow))
                i += step
            except torch.OutOfMemoryError:
                if step == 1:
                    raise
                step = max(1, step // 2)
                self.max_batch = step
                if self.device.type == "cuda":
                    torch.cuda.empty_cache()
        return out

    def _encode_pairs(
        self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray]
    ) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        """Encoder features of ``prev`` and ``cur`` (per level, [N, C, h, w]), each distinct
        frame encoded once: ``prev[i]`` equal to ``cur[i - 1]`` (or, for i = 0, to the last
        frame of the previous call) reuses that frame's features. Frames are compared by
        value, so a caller that refills one buffer gets no stale features."""

        def same(a: np.ndarray, b: np.ndarray) -> bool:
            return a is b or (a.shape == b.shape and np.array_equal(a, b))

        last = self._last
        reuse_first = last is not None and same(prev[0], last[0])
        reuse = [reuse_first] + [same(prev[i], cur[i - 1]) for i in range(1, len(prev))]
        todo = [f for f, r in zip(prev, reuse) if not r] + list(cur)
        enc = self.runner.encode(_to_tensor(todo, self.device))
        n_new = len(todo) - len(cur)
        cur_feats = [level[n_new:] for level in enc]
        prev_feats: list[list[torch.Tensor]] = [[] for _ in enc]
        j = 0
        for i, r in enumerate(reuse):
            for lv in range(len(enc)):
                if not r:
                    src = enc[lv][j : j + 1]
                elif i == 0:
                    src = last[1][lv]  # type: ignore[index]
                else:
                    src = cur_feats[lv][i - 1 : i]
                prev_feats[lv].append(src)
            j += not r
        self._last = (np.array(cur[-1], copy=True), [level[-1:].clone() for level in cur_feats])
        prev_out = [p[0] if len(p) == 1 else torch.cat(p, 0) for p in prev_feats]
        return prev_out, cur_feats

    def _run(self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool) -> list[Correction]:
        h, w = cur[0].shape[:2]
        f1, f2 = self._encode_pairs(prev, cur)
        image, flow1, flow2 = self.runner.from_features(f1, f2, h, w)
        images = _to_uint8(image)
        if not want_flow:
            return [Correction(image=im) for im in images]
        f1 = flow1.permute(0, 2, 3, 1).float().cpu().numpy()
        f2 = flow2.permute(0, 2, 3, 1).float().cpu().numpy()
        return [Correction(image=im, flow_prev=a, flow_cur=b) for im, a, b in zip(images, f1, f2)]
