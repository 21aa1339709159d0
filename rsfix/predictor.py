"""The numpy-facing SUNet predictor: uint8 RGB frames in, corrected frames and flows out."""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from rsfix.inference import InferenceConfig, SUNetRunner, select_device, select_precision
from rsfix.model import SUNet
from rsfix.model.checkpoint import WeightsInfo, load_sunet
from rsfix.pipeline.types import Correction

DEFAULT_WEIGHTS_NAME = "rsfix-sunet-synth.safetensors"
WEIGHTS_ENV = "RSFIX_WEIGHTS"


def shipped_file(name: str) -> Path | None:
    """A file shipped with rsfix: ``rsfix/assets/NAME`` (installed), else ``weights/NAME`` of a source checkout."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "assets" / name, here.parent / "weights" / name):
        if candidate.is_file():
            return candidate
    return None


def default_weights_path() -> Path | None:
    """rsfix's shipped model: ``$RSFIX_WEIGHTS``, else :func:`shipped_file`, else None."""
    env = os.environ.get(WEIGHTS_ENV)
    return Path(env) if env else shipped_file(DEFAULT_WEIGHTS_NAME)


def load_model(weights: str | Path | None = None, device: str | torch.device = "cpu") -> tuple[SUNet, WeightsInfo]:
    """Load SUNet from an official ``.pth`` or rsfix ``.safetensors`` (None: the shipped model).

    Raises FileNotFoundError when ``weights`` is None and no shipped model is found, and
    rsfix.model.checkpoint.CheckpointError for a bad file.
    """
    path = Path(weights) if weights is not None else default_weights_path()
    if path is None:
        raise FileNotFoundError(f"no SUNet weights found: pass a weights file or set {WEIGHTS_ENV} (see weights/README.md)")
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
    """Correct RS frame pairs with SUNet; implements :class:`rsfix.pipeline.types.Corrector`.

    Args:
        model: a loaded SUNet (see :func:`load_model`).
        device: "auto" (CUDA, then MPS, then CPU), "cpu", "cuda", "cuda:N", "mps", or a torch.device.
        precision: "auto" (fp16/bf16 on GPU, bf16 on CPUs with AMX, else fp32), "fp32", "bf16", "fp16".

    Example:
        >>> model, _ = load_model("weights/rsfix-sunet-synth.safetensors")  # doctest: +SKIP
        >>> out = SUNetPredictor(model).correct(frame0, frame1)             # doctest: +SKIP
        >>> out.image.shape, out.flow_cur.shape                             # doctest: +SKIP
        ((480, 640, 3), (480, 640, 2))
    """

    name = "sunet"

    def __init__(self, model: SUNet, device: str | torch.device = "auto", precision: str = "auto") -> None:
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

    def correct(self, prev: np.ndarray, cur: np.ndarray) -> Correction:
        """One pair of HxWx3 uint8 RGB frames (top-to-bottom scan) -> the GS frame at ``cur``'s first scanline."""
        return self.correct_batch([prev], [cur], want_flow=True)[0]

    def correct_batch(self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool = False) -> list[Correction]:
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

    def _encode_pairs(self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray]) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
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
