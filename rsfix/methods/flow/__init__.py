"""The classical rolling-shutter correction that needs no weights: DIS flow + constant-velocity
warping, optionally corrected by a fitted camera-shake model (``FlowMethodConfig(motion="wobble")``,
:mod:`rsfix.methods.flow.wobble`) or by the acceleration a three-frame window shows
(``motion="accel"``, :mod:`rsfix.methods.flow.accel`), or both (``motion="video"``, the default:
the shake model where it finds vibration, the acceleration elsewhere)."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rsfix.methods.flow.corrector import FlowCorrector
    from rsfix.methods.flow.method import FlowMethodConfig, FlowResult, correct_pair_flow, run_flow_method

# Imported on first use (PEP 562): the readout estimator's modules live in this package too, and
# `rsfix readout` should not pay for torch, which the correction's models import (~2.5 s).
_HOME = {
    "FlowCorrector": "rsfix.methods.flow.corrector",
    "FlowMethodConfig": "rsfix.methods.flow.method",
    "FlowResult": "rsfix.methods.flow.method",
    "correct_pair_flow": "rsfix.methods.flow.method",
    "run_flow_method": "rsfix.methods.flow.method",
}


def __getattr__(name: str) -> Any:
    if name in _HOME:
        return getattr(importlib.import_module(_HOME[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["FlowCorrector", "FlowMethodConfig", "FlowResult", "correct_pair_flow", "run_flow_method"]
