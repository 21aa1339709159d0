"""The classical rolling-shutter correction that needs no weights: DIS flow + constant-velocity
warping, optionally corrected by a fitted camera-shake model (``FlowMethodConfig(motion="wobble")``,
:mod:`rsfix.methods.flow.wobble`) or by the acceleration a three-frame window shows
(``motion="accel"``, :mod:`rsfix.methods.flow.accel`), or both (``motion="video"``, the default:
the shake model where it finds vibration, the acceleration elsewhere)."""

from rsfix.methods.flow.corrector import FlowCorrector
from rsfix.methods.flow.method import FlowMethodConfig, FlowResult, correct_pair_flow, run_flow_method

__all__ = ["FlowCorrector", "FlowMethodConfig", "FlowResult", "correct_pair_flow", "run_flow_method"]
