"""``--method hybrid`` as a :class:`rsfix.methods.base.Corrector`, plus loading its weights.

Each pair runs the flow method (:func:`rsfix.methods.flow.method.run_flow_method` with its
intermediates, CPU, OpenCV) and then :func:`rsfix.methods.hybrid.model.refine` on the whole frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from rsfix.methods.base import Correction
from rsfix.methods.flow.corrector import FlowCorrector
from rsfix.methods.flow.flows import dis_for
from rsfix.methods.flow.method import FlowMethodConfig, FlowParts, run_flow_method
from rsfix.methods.hybrid.model import HybridInputs, HybridNet, refine
from rsfix.methods.weights import HYBRID_MODEL

MODEL_NAME = HYBRID_MODEL  # the ``model`` metadata of its weights files
# The hybrid networks were trained on the flow method as it was before the quality presets;
# their inputs must come from the same one.
LEGACY = FlowMethodConfig.quality("legacy")


def inputs_from_parts(
    prev: np.ndarray, cur: np.ndarray, parts: FlowParts, device: torch.device | str = "cpu"
) -> HybridInputs:
    """One pair's HybridInputs (batch of 1, whole frame) from its HxWx3 uint8 RGB frames and flow-method parts."""
    h = cur.shape[0]
    t = lambda a: torch.from_numpy(np.ascontiguousarray(a)).to(device)  # noqa: E731
    frames = torch.stack([t(prev), t(cur)]).permute(0, 3, 1, 2).float() / 255.0
    rows = torch.arange(h, dtype=torch.float32, device=device).div(h).view(1, 1, h, 1).expand(1, 1, h, cur.shape[1])
    return HybridInputs(
        frames=frames[None],
        coords=torch.stack([t(c) for c in parts.coords]).permute(0, 3, 1, 2)[None],
        warped=torch.stack([t(x) for x in parts.warped]).permute(0, 3, 1, 2)[None],
        weights=torch.stack([t(x) for x in parts.weights])[None],
        fused=t(parts.image).permute(2, 0, 1)[None],
        holes=t(parts.holes.astype(np.float32))[None, None],
        rows=rows.contiguous(),
    )


def flow_parts(prev: np.ndarray, cur: np.ndarray, cfg: FlowMethodConfig, dis: Any = None) -> FlowParts:
    """The flow method's intermediates of one pair of HxWx3 uint8 RGB frames (the hybrid's input)."""
    parts = run_flow_method(prev, cur, cfg, dis, keep_parts=True).parts
    assert parts is not None
    return parts


def load_hybrid(path: str | Path, device: torch.device | str = "cpu") -> tuple[HybridNet, dict[str, str]]:
    """HybridNet (fp32, eval mode) and the metadata of a ``.safetensors`` file written by rsfix.training.hybrid.

    Raises FileNotFoundError or ValueError (not a hybrid weights file) with a one-line message.
    """
    from safetensors import SafetensorError, safe_open
    from safetensors.torch import load_file

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such weights file")
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = dict(f.metadata() or {})
        state = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as e:  # damaged or foreign files
        raise ValueError(f"{path}: not a readable .safetensors file ({type(e).__name__})") from None
    if meta.get("model") != MODEL_NAME:
        raise ValueError(f"{path}: not hybrid weights (model={meta.get('model')!r}; expected {MODEL_NAME!r})")
    widths = tuple(int(x) for x in meta.get("widths", "24,32,48,64").split(","))
    net = HybridNet(widths)  # type: ignore[arg-type]
    try:
        net.load_state_dict({k: v.float() for k, v in state.items()})
    except RuntimeError as e:
        raise ValueError(f"{path}: weights do not fit the hybrid network ({str(e).splitlines()[0]})") from None
    return net.to(device).eval(), meta


class HybridCorrector:
    """Flow method + refinement network. Flows returned with ``want_flow`` are the flow
    method's (the network's small warp corrections are not included)."""

    name = "hybrid"
    lookahead = 0
    frame_dtype = np.uint8

    def __init__(
        self,
        net: HybridNet,
        cfg: FlowMethodConfig = LEGACY,
        device: torch.device | str = "cpu",
        autocast_bf16: bool = False,
        weights: str | None = None,
    ) -> None:
        if cfg.target != "first" or cfg.target_frame != 1:
            raise ValueError("the hybrid network is trained for target='first' of the current frame only")
        self.weights = weights
        self.net = net.eval()
        self.cfg = cfg
        self.device = torch.device(device)
        self.autocast_bf16 = autocast_bf16
        self._dis = dis_for(cfg)
        self._flow = FlowCorrector(cfg)

    def describe(self) -> dict[str, Any]:
        return {"method": self.name, "weights": self.weights, "device": str(self.device)}

    @torch.inference_mode()
    def correct_pair(self, prev: np.ndarray, cur: np.ndarray, want_flow: bool = False) -> Correction:
        """One pair of HxWx3 uint8 RGB top-to-bottom frames -> Correction (uint8 RGB image)."""
        parts = flow_parts(prev, cur, self.cfg, self._dis)
        out = refine(self.net, inputs_from_parts(prev, cur, parts, self.device), self.autocast_bf16)[0]
        image = (out.clamp(0, 1) * 255.0 + 0.5).to(torch.uint8).permute(1, 2, 0).cpu().numpy()
        if not want_flow:
            return Correction(image=np.ascontiguousarray(image))
        return Correction(image=np.ascontiguousarray(image), flow_prev=parts.flow_prev, flow_cur=parts.flow_cur)

    def correct_batch(
        self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool = False
    ) -> list[Correction]:
        """Correct N pairs of HxWx3 uint8 RGB top-to-bottom frames; flows only if ``want_flow``."""
        if len(prev) != len(cur):
            raise ValueError(f"got {len(prev)} previous frames but {len(cur)} current frames")
        return [self.correct_pair(p, c, want_flow) for p, c in zip(prev, cur)]

    def correct_first(self, first: np.ndarray, second: np.ndarray, want_flow: bool = False) -> Correction:
        """A video's frame 0: the plain flow method's time-reversed correction (the network
        is trained for the later frame's target only)."""
        return self._flow.correct_first(first, second, want_flow)


__all__ = ["HybridCorrector", "flow_parts", "inputs_from_parts", "load_hybrid", "MODEL_NAME"]
