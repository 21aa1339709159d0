"""Inference-only SUNet blocks whose convolutions carry their ReLU / residual add (oneDNN post-ops).

On CPU an element-wise pass over a bfloat16 activation costs about half a convolution of
it (memory-bound), and SUNet runs ~110 of them (ReLU after most convolutions, the residual
add of every ResBlock). oneDNN applies them inside the convolution while the output tile
is still in registers. PyTorch exposes that as ``torch.ops.mkldnn._convolution_pointwise``
(the kernel ``torch.compile`` uses on CPU), a private op: :func:`fusion_available` checks it
exists and matches the eager result before :func:`fuse_for_inference` relies on it.

The fused classes only override ``forward``: parameters, module names and state_dict keys
are those of :mod:`rsfix.model.blocks`, :mod:`rsfix.model.encoder` and
:mod:`rsfix.model.flow_estimator`.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from rsfix.model.blocks import LEAKY_SLOPE, ResBlock
from rsfix.model.encoder import EncoderStage
from rsfix.model.flow_estimator import FlowEstimator


def _geometry(conv: nn.Conv2d) -> tuple[list[int], list[int], list[int], int]:
    return list(conv.padding), list(conv.stride), list(conv.dilation), conv.groups


def conv_relu(conv: nn.Conv2d, x: torch.Tensor) -> torch.Tensor:
    """ReLU(conv(x)) in one oneDNN call. x: [B, C, H, W] channels_last, CPU."""
    pad, stride, dil, groups = _geometry(conv)
    return torch.ops.mkldnn._convolution_pointwise(x, conv.weight, conv.bias, pad, stride, dil, groups, "relu", [], "")


def conv_add(conv: nn.Conv2d, x: torch.Tensor, other: torch.Tensor) -> torch.Tensor:
    """conv(x) + other in one oneDNN call; other has conv(x)'s shape and memory format."""
    pad, stride, dil, groups = _geometry(conv)
    return torch.ops.mkldnn._convolution_pointwise.binary(
        x, other, conv.weight, conv.bias, pad, stride, dil, groups, "add", None, None, [], None
    )


def fusion_available(dtype: torch.dtype, device: torch.device) -> bool:
    """True when the fused ops exist here and agree with eager conv + ReLU / + add on a tiny input."""
    if device.type != "cpu" or dtype not in (torch.float32, torch.bfloat16) or not torch.backends.mkldnn.is_available():
        return False
    g = torch.Generator().manual_seed(0)
    conv = nn.Conv2d(8, 8, 3, padding=1).to(dtype=dtype, memory_format=torch.channels_last)
    x = torch.rand(1, 8, 6, 5, generator=g).to(dtype).contiguous(memory_format=torch.channels_last)
    try:
        with torch.inference_mode():
            relu, add = conv_relu(conv, x), conv_add(conv, x, x)
            want_relu, want_add = F.relu(conv(x)), conv(x) + x
    except (RuntimeError, AttributeError, NotImplementedError):  # op missing or unsupported in this build
        return False
    tol = 1e-2 if dtype == torch.bfloat16 else 1e-5
    return (
        relu.shape == want_relu.shape
        and relu.is_contiguous(memory_format=torch.channels_last)
        and bool(torch.allclose(relu.float(), want_relu.float(), atol=tol, rtol=tol))
        and bool(torch.allclose(add.float(), want_add.float(), atol=tol, rtol=tol))
    )


class FusedResBlock(ResBlock):
    """:class:`ResBlock` with ReLU and the residual add inside its two convolutions."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return conv_add(self.conv2, conv_relu(self.conv1, x), x)


class FusedEncoderStage(EncoderStage):
    """:class:`EncoderStage` with the ReLU inside its strided convolution."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.res(conv_relu(self.conv, x))


class FusedFlowEstimator(FlowEstimator):
    """:class:`FlowEstimator` with each DenseNet convolution's ReLU inside it."""

    def forward(self, cost: torch.Tensor, features: torch.Tensor, prev_flow: torch.Tensor | None) -> torch.Tensor:
        parts = [cost, features] if prev_flow is None else [cost, features, prev_flow]
        x = torch.cat(parts, dim=1)
        for layer in self.dense:
            x = torch.cat([conv_relu(layer, x), x], dim=1)
        flow = F.leaky_relu(self.head(x), LEAKY_SLOPE)
        return 2.0 * self.upsample(flow)


FUSED = {ResBlock: FusedResBlock, EncoderStage: FusedEncoderStage, FlowEstimator: FusedFlowEstimator}


def fuse_for_inference(net: nn.Module) -> int:
    """Switch ``net``'s blocks (in place) to their fused forward; returns how many were switched.

    Only for a copy used under ``torch.inference_mode`` on CPU with channels_last activations
    (the fused ops have no backward). Parameters and state_dict keys are unchanged.
    """
    count = 0
    for m in net.modules():
        fused = FUSED.get(type(m))
        if fused is not None:
            m.__class__ = fused
            count += 1
    return count
