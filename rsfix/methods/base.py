"""The one contract every correction method meets, and what it hands the video pipeline.

A *corrector* turns rolling-shutter frame pairs into global-shutter frames. Frames are
HxWx3 uint8 RGB numpy arrays (``frame_dtype``; room is left for a method to take 16-bit
frames later), scanned top to bottom: the pipeline turns other scan directions before and
after (:mod:`rsfix.pipeline.scan`). For a pair (prev, cur) the output is the global-shutter
image at the target time of ``cur`` (its first scanline unless the method was built for
another target); :meth:`Corrector.correct_first` makes a video's frame 0, at the target time
of the *earlier* frame of its first pair.

New methods register a builder in :mod:`rsfix.methods.registry`; the contract test
(``tests/test_methods_contract.py``) then checks them with everything else.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, Sequence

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
    """A rolling-shutter correction method (optical flow, SUNet, hybrid, ...).

    Attributes:
        name: the registry's name of the method ("flow", "wobble", "video", "sunet", "hybrid", ...).
        device: where it computes (a ``torch.device`` or ``"cpu"``; ``str(device)`` names it).
        lookahead: frames after ``cur`` the method looks at (0: each output comes from its
            pair alone; ``accel`` declares 1). A method with a look-ahead also has
            ``correct_window(frames, want_flow)``, which corrects ``frames[1]`` from the
            window (prev, cur, next 1..lookahead); near the end of a stream it gets the
            frames left (fewer than ``lookahead`` after ``cur``), and the last frame, which
            has none after it, goes to ``correct_batch``. It may also have
            ``correct_first_window(frames, want_flow)``: frame 0 from frame 1's window
            (first, second, next 1..lookahead), in place of ``correct_first``.
        frame_dtype: the frames it takes (``np.uint8``).
    """

    name: str
    lookahead: int
    frame_dtype: type

    @property
    def device(self) -> Any: ...

    def correct_batch(
        self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool = False
    ) -> list[Correction]:
        """Correct N pairs: ``prev[i]``, ``cur[i]`` are HxWx3 uint8 RGB frames of one size,
        top-to-bottom scan; returns N corrections at ``cur[i]``'s target time (flows only if
        ``want_flow`` and the method makes them)."""
        ...

    def correct_first(self, first: np.ndarray, second: np.ndarray, want_flow: bool = False) -> Correction:
        """A video's frame 0 (no predecessor) from the pair (first, second): the corrected
        frame at ``first``'s target time, or as close to it as the method can get."""
        ...

    def describe(self) -> dict[str, Any]:
        """What runs, for reports and ``--json``: at least ``method`` and ``device``."""
        ...


def correct_first_by_time_reversal(
    corrector: Corrector, first: np.ndarray, second: np.ndarray, want_flow: bool = False
) -> Correction:
    """Frame 0 for a method that can only target the later frame of a pair (SUNet).

    The time-reversed pair (second, first) with both frames flipped upside down is again a
    valid top-to-bottom RS pair (reversing time reverses the scan direction). Its correction,
    flipped back, is the global-shutter image at the time of ``first``'s *last* scanline:
    undistorted like every other frame, up to one readout later than its nominal time.
    """
    c = corrector.correct_batch(
        [np.ascontiguousarray(second[::-1])], [np.ascontiguousarray(first[::-1])], want_flow=want_flow
    )[0]
    flip_y = np.array([1.0, -1.0], dtype=np.float32)
    # The pair was (second, first): its "prev" flow belongs to ``second``, so swap them back.
    flow_first = None if c.flow_cur is None else np.ascontiguousarray(c.flow_cur[::-1] * flip_y)
    flow_second = None if c.flow_prev is None else np.ascontiguousarray(c.flow_prev[::-1] * flip_y)
    return Correction(image=np.ascontiguousarray(c.image[::-1]), flow_prev=flow_first, flow_cur=flow_second)
