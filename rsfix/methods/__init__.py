"""Correction methods behind one contract (:mod:`rsfix.methods.base`), built by name
(:mod:`rsfix.methods.registry`): the flow methods (:mod:`rsfix.methods.flow`), SUNet
(:mod:`rsfix.methods.sunet`) and the hybrid (:mod:`rsfix.methods.hybrid`)."""
