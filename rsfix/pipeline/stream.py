"""The sliding window: a stream of RS frames in, a stream of corrected frames out.

Frame convention: output frame i (i >= 1) is the global-shutter image at the first-scanline
time of input frame i, computed from the pair (i-1, i), or, for a corrector that declares a
look-ahead of L frames, from the window (i-1, i, ..., i+L) (its ``correct_window``); the
last L frames, whose window the input does not fill, take the pair path (``correct_batch``).
Frame 0 has no predecessor: it is the corrector's
:meth:`~rsfix.methods.base.Corrector.correct_first` of the pair (0, 1) -- exactly at frame 0's
own first scanline for the flow methods and the hybrid, and from the
time-reversed pair for SUNet (:func:`rsfix.methods.base.correct_first_by_time_reversal`:
up to one readout later than its nominal time) -- or, for a window method with a
``correct_first_window``, that call on frame 1's window (0, 1, ..., 1+L).
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from rsfix.methods.base import Correction, Corrector
from rsfix.pipeline.scan import Scan, flow_from_top_to_bottom, from_top_to_bottom, to_top_to_bottom


class SequenceTooShortError(ValueError):
    """A sequence with fewer than two frames cannot be corrected (no pair to look at)."""


@dataclass
class _Job:
    index: int  # output frame index
    prev: np.ndarray  # top-to-bottom frames as the corrector sees them
    cur: np.ndarray
    first: bool = False  # frame 0: the corrector's correct_first(prev, cur) or correct_first_window
    after: tuple[np.ndarray, ...] = ()  # the look-ahead frames after cur (at the end: those left), else ()


def _jobs(frames: Iterable[np.ndarray], scan: Scan, lookahead: int = 0) -> Iterator[_Job]:
    """The jobs of a stream in output order, holding at most ``lookahead + 2`` frames."""
    it = iter(frames)
    first = next(it, None)
    second = next(it, None)
    if first is None or second is None:
        raise SequenceTooShortError(
            "need at least two frames to correct rolling shutter (got %d)" % (0 if first is None else 1)
        )
    # held = [prev, cur, look-ahead frames...]: output frame i needs frames i-1 .. i+lookahead,
    # and frame 0 the same window as frame 1.
    held = deque([to_top_to_bottom(first, scan), to_top_to_bottom(second, scan)])
    del first, second  # held owns them: dropped frames must not stay alive here
    held.extend(to_top_to_bottom(f, scan) for f in itertools.islice(it, lookahead))
    yield _Job(0, held[0], held[1], first=True, after=tuple(held)[2:])
    i = 1
    while True:
        if len(held) == lookahead + 2:
            yield _Job(i, held[0], held[1], after=tuple(held)[2:])
            held.popleft()
            i += 1
        frame = next(it, None)
        if frame is None:
            break
        held.append(to_top_to_bottom(frame, scan))
    # The end of the stream: the remaining frames get what is left of their window (a method
    # with a long look-ahead still sees the frames after them), the last one the pair path.
    while len(held) >= 2:
        yield _Job(i, held[0], held[1], after=tuple(held)[2:])
        held.popleft()
        i += 1


def _undo(c: Correction, scan: Scan) -> Correction:
    """Map a correction back from the corrector's frame to the input's orientation."""
    image, fp, fc = c.image, c.flow_prev, c.flow_cur
    image = np.ascontiguousarray(from_top_to_bottom(image, scan))
    fp = None if fp is None else flow_from_top_to_bottom(np.ascontiguousarray(fp), scan)
    fc = None if fc is None else flow_from_top_to_bottom(np.ascontiguousarray(fc), scan)
    return Correction(image=image, flow_prev=fp, flow_cur=fc)


def correct_frames(
    frames: Iterable[np.ndarray],
    corrector: Corrector,
    *,
    batch_size: int = 1,
    scan: Scan = Scan.top_to_bottom,
    want_flow: bool = False,
) -> Iterator[Correction]:
    """Correct a stream of HxWx3 uint8 RGB frames, yielding one Correction per input frame, in order.

    Holds at most ``batch_size + lookahead + 1`` input frames (the corrector's look-ahead), so
    memory is flat in the video length.
    Raises SequenceTooShortError for fewer than two frames.
    """
    if batch_size < 1:
        raise ValueError(f"batch size must be >= 1, got {batch_size}")
    batch: list[_Job] = []
    lookahead = int(getattr(corrector, "lookahead", 0))
    if lookahead and not callable(getattr(corrector, "correct_window", None)):
        raise ValueError(f"{corrector.name} declares a look-ahead of {lookahead} frame(s) but has no correct_window")
    for job in _jobs(frames, Scan(scan), lookahead):
        batch.append(job)
        del job  # only the batch holds it: its frames go as soon as the batch is done
        if len(batch) == batch_size:
            yield from _run(batch, corrector, Scan(scan), want_flow)
            batch = []
    if batch:
        yield from _run(batch, corrector, Scan(scan), want_flow)


def _run(batch: list[_Job], corrector: Corrector, scan: Scan, want_flow: bool) -> Iterator[Correction]:
    pairs = [j for j in batch if not j.first and not j.after]
    out = iter(
        corrector.correct_batch([j.prev for j in pairs], [j.cur for j in pairs], want_flow=want_flow) if pairs else []
    )
    for job in batch:
        if job.first and job.after and callable(getattr(corrector, "correct_first_window", None)):
            c = corrector.correct_first_window([job.prev, job.cur, *job.after], want_flow=want_flow)  # type: ignore[attr-defined]
        elif job.first:
            c = corrector.correct_first(job.prev, job.cur, want_flow=want_flow)
        elif job.after:
            c = corrector.correct_window([job.prev, job.cur, *job.after], want_flow=want_flow)  # type: ignore[attr-defined]
        else:
            c = next(out)
        yield _undo(c, scan)
