"""What every correction method hands the video pipeline."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np


@dataclass
class Correction:
    """One corrected frame.

    Attributes:
        image: HxWx3 uint8 RGB, the global-shutter frame at the first scanline of ``cur``
            (or the method's target time).
        flow_prev, flow_cur: HxWx2 float32 undistortion flows of the two RS frames in
            pixels (x, y): RS pixel p goes to p + flow(p) in the corrected frame. None when
            the method does not produce them.
    """

    image: np.ndarray
    flow_prev: np.ndarray | None = None
    flow_cur: np.ndarray | None = None


class Corrector(Protocol):
    """A two-frame rolling-shutter correction method (SUNet, optical flow, ...)."""

    name: str

    def correct_batch(self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool = False) -> list[Correction]:
        """Correct N pairs: ``prev[i]``, ``cur[i]`` are HxWx3 uint8 RGB frames of one size,
        top-to-bottom scan; returns N corrections of ``cur[i]``'s first-scanline time."""
        ...
