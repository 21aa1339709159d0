"""The classical rolling-shutter correction that needs no weights: DIS flow + constant-velocity
warping, optionally corrected by a fitted camera-shake model (``FlowMethodConfig(motion="wobble")``,
:mod:`rsfix.methods.flow.wobble`)."""

from rsfix.methods.flow.method import FlowCorrector, FlowMethodConfig, FlowResult, correct_pair_flow, run_flow_method

__all__ = ["FlowCorrector", "FlowMethodConfig", "FlowResult", "correct_pair_flow", "run_flow_method"]
