"""The readout a method corrects for: a fraction of the frame period, milliseconds, or ``auto``.

``--readout 0.8`` is 80 % of the frame period; ``--readout 24ms`` is what camera databases and
Gyroflow state (converted with the input's frame rate: 24 ms at 30 fps is 0.72); ``--readout
auto`` estimates it from the input's first frames (:func:`rsfix.methods.flow.readout.estimate_readout`)
and falls back to :data:`FALLBACK` with a note where the motion cannot tell it (a steady pan).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

FALLBACK = 1.0  # the full frame period: the datasets' and SUNet's convention, rsfix's old default
LOOKAHEAD_MAX_FRAMES = 60  # frames ``auto`` looks at (the pipeline also caps their memory)
_MS = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*ms\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class ReadoutSpec:
    """``auto``, or a readout in milliseconds (``ms``) to convert with each input's frame rate."""

    auto: bool = False
    ms: float | None = None

    @property
    def lookahead(self) -> int:
        """Frames ``auto`` reads ahead (0 for milliseconds): about 2 s of 30 fps footage."""
        return LOOKAHEAD_MAX_FRAMES if self.auto else 0


def parse_readout(text: str) -> float | ReadoutSpec:
    """``"0.8"`` -> 0.8; ``"24ms"`` -> ReadoutSpec(ms=24); ``"auto"`` -> ReadoutSpec(auto=True).

    ValueError with one line otherwise (a fraction must lie in [0, 1]).
    """
    t = text.strip().lower()
    if t == "auto":
        return ReadoutSpec(auto=True)
    m = _MS.match(t)
    if m:
        return ReadoutSpec(ms=float(m.group(1)))
    try:
        value = float(t)
    except ValueError:
        raise ValueError(
            f"--readout must be a fraction of the frame period (0-1), milliseconds like 24ms, or auto; got {text!r}"
        ) from None
    if not (np.isfinite(value) and 0.0 <= value <= 1.0):
        raise ValueError(
            f"readout must be a fraction of the frame period in [0, 1] (or milliseconds like 24ms), got {text!r}"
        )
    return value


def resolve_readout(spec: ReadoutSpec, frames: Sequence[np.ndarray], fps: Fraction | float) -> tuple[float, list[str]]:
    """The readout fraction for one input, and notes for the user.

    ``frames``: its first HxWx3 uint8 RGB frames, top-to-bottom scan (up to ``spec.lookahead``).
    Milliseconds are converted with ``fps`` (ValueError if longer than a frame period).
    """
    period_ms = 1000.0 / float(fps)
    if spec.ms is not None:
        if spec.ms > period_ms * 1.0001:
            raise ValueError(
                f"readout {spec.ms:g} ms is longer than the frame period ({period_ms:.2f} ms at {float(fps):.3f} fps)"
            )
        return min(1.0, spec.ms / period_ms), []
    if len(frames) < 2:
        return FALLBACK, []  # nothing to estimate from; the pipeline refuses such an input itself
    from rsfix.methods.flow.readout import estimate_readout

    est = estimate_readout(frames)
    if est.value is None:
        return FALLBACK, [f"readout: {est.reason}; using {FALLBACK:g} of the frame period (set --readout R or NNms)"]
    return float(est.value), [
        f"readout estimated from the first {len(frames)} frames: {est.value:.2f} of the frame "
        f"period ({est.value * period_ms:.1f} ms)"
    ]
