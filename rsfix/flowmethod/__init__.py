"""The classical rolling-shutter correction that needs no weights: DIS flow + constant-velocity warping,
optionally corrected by a fitted camera-shake model (``FlowMethodConfig(motion="wobble")``, :mod:`rsfix.flowmethod.wobble`)."""
from rsfix.flowmethod.correct import FlowCorrector, FlowMethodConfig, correct_pair_flow, correct_pair_flow_float

__all__ = ["FlowCorrector", "FlowMethodConfig", "correct_pair_flow", "correct_pair_flow_float"]
