"""One correction job: a frame source, a corrector and a sink, with overlapping I/O and stats.

Decoding runs in a background thread a few frames ahead (``prefetch``) and encoding in another
(``BackgroundWriter``), so the corrector in the calling thread rarely waits for I/O. Each stage
measures its own busy time, so the summary can show where the time went.
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from rsfix.methods.base import Correction, Corrector
from rsfix.pipeline.flowviz import flow_scale, flow_to_rgb
from rsfix.pipeline.scan import Scan
from rsfix.pipeline.sinks import Encoding, TruncationGuard, open_sink
from rsfix.pipeline.stream import correct_frames
from rsfix.video import STDIO, open_source
from rsfix.video.folder import StagedFolder
from rsfix.video.signals import held_signals
from rsfix.video.threads import BackgroundWriter, prefetch


@dataclass(frozen=True)
class Job:
    """One input and where its output goes.

    ``kind``: ``video`` (a file), ``stdout``, or ``images`` (an image folder ``dst``; frame
    names from ``pattern`` such as ``%06d.png``, or the input's own names when None).
    ``flow_dir``: where ``--save-flow`` writes, or None. ``skip``: why this job is left out
    (``--skip-existing``), ``error``: why it cannot run (a missing input), else None.
    """

    src: str
    dst: str
    kind: str
    pattern: str | None = None
    flow_dir: Path | None = None
    skip: str | None = None
    error: str | None = None


class FrameSink(Protocol):
    def write(self, frame: np.ndarray) -> None: ...
    def close(self) -> None: ...
    def abort(self) -> None: ...


@dataclass
class StageTimes:
    """Busy seconds of each stage (they overlap, so they may sum to more than the wall time).

    ``decode``: the read-ahead thread decoding frames; ``compute``: the calling thread getting
    corrected frames (including any wait for a frame not yet decoded); ``encode``: the writer
    thread encoding and closing the output.
    """

    decode: float = 0.0
    compute: float = 0.0
    encode: float = 0.0
    wall: float = 0.0


@dataclass
class JobStats:
    frames: int = 0
    times: StageTimes = field(default_factory=StageTimes)
    flow_scale: float | None = None
    notes: list[str] = field(default_factory=list)
    details: dict[str, Any] = field(default_factory=dict)  # extra --json fields (e.g. where the readout came from)

    @property
    def fps(self) -> float:
        return self.frames / self.times.wall if self.times.wall > 0 else 0.0


def _timed_iter(it: Iterable[np.ndarray], times: StageTimes) -> Iterator[np.ndarray]:
    """Yield from ``it`` adding the time spent producing each item to ``times.decode``."""
    iterator = iter(it)
    while True:
        t = time.perf_counter()
        try:
            item = next(iterator)
        except StopIteration:
            return
        finally:
            times.decode += time.perf_counter() - t
        yield item


class _TimedSink:
    """Wrap a sink to add its write/close time to ``times.encode`` (runs in the writer thread)."""

    def __init__(self, sink: FrameSink, times: StageTimes) -> None:
        self.sink, self.times = sink, times

    def write(self, frame: np.ndarray) -> None:
        t = time.perf_counter()
        self.sink.write(frame)
        self.times.encode += time.perf_counter() - t

    def close(self) -> None:
        t = time.perf_counter()
        self.sink.close()
        self.times.encode += time.perf_counter() - t

    def abort(self) -> None:
        self.sink.abort()


class FlowExporter:
    """Write colour-coded (and optionally raw ``.npy``) undistortion flows of both frames.

    Files: ``<name>_prev.png`` / ``<name>_cur.png`` (RGB, Middlebury wheel, one scale for the
    whole run), ``<name>_prev.npy`` / ``<name>_cur.npy`` (HxWx2 float32, x then y, pixels) with
    ``raw=True``, and ``flow.json`` stating the scale and conventions. They are staged and
    moved into ``directory`` by :meth:`close` (:class:`rsfix.video.folder.StagedFolder`: other
    files there are never touched; ``overwrite`` replaces this run's names only).
    """

    def __init__(self, directory: Path, raw: bool = False, scale: float | None = None, overwrite: bool = False) -> None:
        self.directory, self.raw, self.scale = directory, raw, scale
        self._folder = StagedFolder(directory, overwrite=overwrite)
        self.count = 0

    def write(self, name: str, c: Correction) -> None:
        import cv2

        if c.flow_prev is None or c.flow_cur is None:
            raise ValueError("this method produced no flows to save")
        if self.scale is None:
            self.scale = flow_scale([c.flow_prev, c.flow_cur])
        for tag, flow in (("prev", c.flow_prev), ("cur", c.flow_cur)):
            cv2.imwrite(str(self._folder.path(f"{name}_{tag}.png")), flow_to_rgb(flow, self.scale)[..., ::-1])
            if self.raw:
                np.save(self._folder.path(f"{name}_{tag}.npy"), flow.astype(np.float32))
        self.count += 1

    def close(self, method: str) -> None:
        legend = {
            "colour_wheel": (
                "Middlebury (flow_vis); hue = direction, saturation = magnitude / scale_px, darker = beyond scale"
            ),
            "scale_px": self.scale,
            "flows": "undistortion flows: RS pixel p of frame prev/cur goes to p + flow(p) in the corrected frame",
            "channels": "x (along width), y (along height), pixels",
            "method": method,
            "frames": self.count,
        }
        self._folder.path("flow.json").write_text(json.dumps(legend, indent=2))
        self._folder.commit()

    def abort(self) -> None:
        self._folder.abort()


def run_job(
    frames: Iterable[np.ndarray],
    sink: FrameSink,
    corrector: Corrector,
    *,
    names: Callable[[int], str] = lambda i: f"{i:06d}",
    batch_size: int = 1,
    scan: Scan = Scan.top_to_bottom,
    flows: FlowExporter | None = None,
    progress: Any = None,
) -> JobStats:
    """Correct every frame of ``frames`` into ``sink``; on any exception the sink and flow
    export are aborted (nothing left under their final names) and the exception re-raised.

    Args:
        frames: HxWx3 uint8 RGB frames in sensor orientation.
        names: output frame index -> file stem for flow files.
        progress: an object with ``update(n)`` (e.g. tqdm), or None.
    """
    stats = JobStats()
    times = stats.times
    start = time.perf_counter()
    writer = BackgroundWriter(_TimedSink(sink, times), depth=8)
    try:
        source = prefetch(_timed_iter(frames, times), depth=max(4, 2 * batch_size))
        stream = correct_frames(source, corrector, batch_size=batch_size, scan=scan, want_flow=flows is not None)
        while True:
            t = time.perf_counter()
            c = next(stream, None)
            times.compute += time.perf_counter() - t
            if c is None:
                break
            writer.write(c.image)
            if flows is not None:
                flows.write(names(stats.frames), c)
            stats.frames += 1
            if progress is not None:
                progress.update(1)
        writer.close()
        if flows is not None:
            flows.close(corrector.name)
            stats.flow_scale = flows.scale
    except BaseException:
        writer.abort()
        if flows is not None:
            flows.abort()
        raise
    times.wall = time.perf_counter() - start
    return stats


# Builds the corrector of one input from its first frames (``lookahead`` of them, in sensor
# orientation), its VideoInfo and its source (a path, or "-" for stdin), e.g. once its readout
# is resolved; returns the corrector, notes for the user and extra --json fields.
CorrectorFor = Callable[[Sequence[np.ndarray], Any, str], tuple[Corrector, list[str], dict[str, Any]]]
LOOKAHEAD_BYTES = 512 << 20


def look_ahead(frames: Iterable[np.ndarray], n: int) -> tuple[list[np.ndarray], Iterator[np.ndarray]]:
    """The first ``n`` frames (fewer if the input is shorter), and an iterator over all of them.

    Memory: the ``n`` frames are held until they are consumed again (a bounded look-ahead,
    which also works on a pipe that cannot be read twice).
    """
    it = iter(frames)
    head = list(itertools.islice(it, n))
    return head, itertools.chain(head, it)


@dataclass(frozen=True)
class JobOptions:
    """How :func:`correct_job` runs: ``overwrite`` existing outputs (only this job's names),
    ``fps`` of image-folder inputs (None: 30), ``allow_truncated`` inputs (a note instead of
    an error), ``raw_flow`` .npy files beside the flow pictures, ``batch_size`` pairs per call."""

    encoding: Encoding = Encoding()
    overwrite: bool = False
    fps: Fraction | None = None
    allow_truncated: bool = False
    raw_flow: bool = False
    batch_size: int = 1
    scan: Scan = Scan.top_to_bottom
    lookahead: int = 0  # frames a CorrectorFor sees before the corrector exists


def correct_job(
    job: Job,
    corrector: Corrector | CorrectorFor,
    options: JobOptions = JobOptions(),
    progress: Callable[[int | None, str], Any] | None = None,
) -> tuple[JobStats, Corrector]:
    """Correct the input of ``job`` into its output(s), atomically; returns the stats and the
    corrector that ran.

    ``corrector``: a Corrector, or a :data:`CorrectorFor` that builds one from the input's
    first ``options.lookahead`` frames (its notes go into the stats). ``progress(total_frames,
    label)`` makes a progress object (``update(n)``, ``close()``).
    Raises :class:`rsfix.video.VideoError` (including a truncated input without
    ``allow_truncated``) and :class:`rsfix.pipeline.stream.SequenceTooShortError`; whatever is
    raised, even Ctrl-C, nothing is left under the final names.
    """
    # threads=False: the pipeline decodes in its own read-ahead thread, where the decode
    # time is measured; a second thread inside the reader would hide it. No audio is queued
    # when no video output will drain it.
    reader = open_source(job.src, fps=options.fps, threads=False, audio=job.kind != "images")
    names = list(getattr(reader, "names", None) or []) or None
    sink = flows = None
    try:
        # Held until both are stored, so the ``finally`` below can remove what they created.
        with held_signals():
            sink = open_sink(
                reader, job.kind, job.dst, pattern=job.pattern, encoding=options.encoding, overwrite=options.overwrite
            )
            if job.flow_dir is not None:
                flows = FlowExporter(job.flow_dir, raw=options.raw_flow, overwrite=options.overwrite)
        label = Path(job.src).name if job.src != STDIO else "stdin"
        stem = (lambda i: Path(names[i]).stem) if names else (lambda i: f"{i:06d}")
        guard = TruncationGuard(reader, options.allow_truncated)
        frames: Iterable[np.ndarray] = guard
        notes: list[str] = []
        details: dict[str, Any] = {}
        if not hasattr(corrector, "correct_batch"):
            # A stage of its own (the readout pass over a file takes seconds), before the bar
            # whose rate and ETA then count only the correction.
            t0 = time.perf_counter()
            stage = progress(None, f"{label}: estimating the readout") if progress else None
            # Bounded in memory too: at most LOOKAHEAD_BYTES of decoded frames wait.
            n = min(options.lookahead, max(2, LOOKAHEAD_BYTES // (3 * reader.info.width * reader.info.height)))
            head, frames = look_ahead(guard, n)
            try:
                corrector, notes, details = corrector(head, reader.info, str(job.src))  # type: ignore[operator]
            finally:
                if stage is not None:
                    stage.close()
            details = {**details, "readout_seconds": round(time.perf_counter() - t0, 3)}
        bar = progress(reader.info.frames, label) if progress else None
        try:
            stats = run_job(
                frames,
                sink,
                corrector,  # type: ignore[arg-type]
                names=stem,
                batch_size=options.batch_size,
                scan=options.scan,
                flows=flows,
                progress=bar,
            )
        finally:
            if bar is not None:
                bar.close()
        stats.notes[:0] = notes
        stats.details.update(details)
        stats.notes.extend(getattr(sink, "notes", []))
        stats.notes.extend(guard.notes)
        return stats, corrector  # type: ignore[return-value]
    finally:
        if sys.exc_info()[0] is not None:
            # run_job aborts both on failure; this covers one (or a signal) before it starts.
            for part in (sink, flows):
                if part is not None:
                    part.abort()
        reader.close()
