"""SUNet as a correction method: the optimised runner (device, precision, any frame size) and the
numpy-facing predictor (:class:`rsfix.methods.sunet.predictor.SUNetPredictor`)."""
