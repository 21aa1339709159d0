"""Whole videos from Python: ``rsfix.correct_video(src, dst, readout="auto")``, resolving the readout as the CLI does.

The readout of each input is resolved before its corrector is built (:func:`readout_corrector_for`,
shared with ``rsfix correct``): the user's value, else a saved profile of the file's camera
mode, else an estimate from the whole file (a pipe or an image folder: its first frames),
else the fallback (0.8 for a video) with a note (:func:`rsfix.methods.readout.resolve_readout`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from rsfix.methods.base import Corrector
from rsfix.methods.flow.readout import ReadoutEstimate
from rsfix.methods.readout import ReadoutSpec, parse_readout, resolve_readout
from rsfix.pipeline.job import CorrectorFor, Job, JobOptions, correct_job
from rsfix.pipeline.readout_pass import WINDOW, estimate_file_readout
from rsfix.pipeline.scan import Scan, to_top_to_bottom
from rsfix.video.camera import read_camera_mode
from rsfix.video.reader import STDIO, av_errors, median_frame_rate


def file_estimate(src: str, scan: Scan, focal_px: float | None) -> tuple[ReadoutEstimate, str]:
    """The whole-file readout pass of ``src`` and a phrase saying what it rests on (never raises for bad media:
    the main decode reports those)."""
    try:
        res = estimate_file_readout(src, scan=scan, focal_px=focal_px)
    except (ValueError, OSError, *av_errors()) as e:
        return ReadoutEstimate(None, (0.0, 1.0), f"cannot tell: the readout pass could not read the file ({e})"), "it"
    if res.frames >= res.total:
        return res.estimate, f"the whole clip ({res.frames} frames)"
    return res.estimate, f"{len(res.segments)} windows of {WINDOW} frames across the clip ({res.frames} of {res.total})"


def readout_corrector_for(
    build: Callable[[float], Corrector],
    spec: ReadoutSpec,
    scan: Scan = Scan.top_to_bottom,
    focal_px: float | None = None,
) -> CorrectorFor:
    """A :data:`rsfix.pipeline.job.CorrectorFor` that resolves ``spec`` for each input and builds
    its corrector with ``build(readout)``. ValueError for a readout that cannot apply (ms longer
    than the frame period); an unreadable profiles file is a note, not an error."""

    def make(head: Any, info: Any, src: str) -> tuple[Corrector, list[str], dict[str, Any]]:
        frames = [to_top_to_bottom(f, scan) for f in head]
        estimate = camera = None
        fps = info.fps
        if src != STDIO and Path(src).is_file():
            camera = read_camera_mode(src)
            estimate = lambda: file_estimate(src, scan, focal_px)  # noqa: E731
            fps = median_frame_rate(src) or info.fps  # VFR: the typical frame, not the container's average
        video = len(frames) > 2 or (info.frames or 0) > 2  # a huge frame's head may hold two
        r = resolve_readout(spec, frames, fps, estimate=estimate, camera=camera, video=video)
        return build(r.value), list(r.notes), r.details()

    return make


def correct_video(
    src: str | Path,
    dst: str | Path,
    *,
    method: str = "auto",
    readout: float | str = "auto",
    scan: Scan | str = Scan.top_to_bottom,
    overwrite: bool = False,
    **options: Any,
) -> dict[str, Any]:
    """Correct the video file ``src`` into ``dst`` (container from the suffix; audio, subtitles and tags kept).

    Args:
        method: a registered method name (``rsfix.method_names()``).
        readout: ``"auto"`` (as ``rsfix correct --readout auto``), ``"24ms"``, or a fraction in [0, 1].
        scan: the sensor's readout direction.
        overwrite: replace an existing ``dst`` (never ``src`` itself).
        options: the other fields of :class:`rsfix.methods.registry.MethodOptions` (``quality``,
            ``device``, ``precision``, ``focal_px``, ``weights``, ``target``).

    Returns:
        ``{"frames", "seconds", "readout", "readout_source", "readout_interval", "camera", "notes"}``.

    Raises:
        ValueError for a bad readout, the same path as input and output, or an existing output
        without ``overwrite``; :class:`rsfix.methods.registry.MethodError`; :class:`rsfix.video.VideoError`.
    """
    from rsfix.methods.registry import METHODS, build_corrector

    src, dst = str(src), str(dst)
    if Path(dst).exists() and Path(dst).resolve() == Path(src).resolve():
        raise ValueError(f"the output {dst} is the input; choose another file")
    if Path(dst).exists() and not overwrite:
        raise ValueError(f"{dst} exists; pass overwrite=True to replace it")
    parsed = parse_readout(str(readout)) if isinstance(readout, str) else float(readout)
    scan = Scan(scan)

    def build(value: float) -> Corrector:
        return build_corrector(method, readout=value, **options)

    notes: list[str] = []
    runner: Corrector | CorrectorFor
    if isinstance(parsed, ReadoutSpec):
        first = build(1.0)  # which method "auto" is, and whether it can run at all
        if METHODS[first.name].learned:
            runner, lookahead = first, 0
            notes.append(f"{first.name} is trained for readout 1.0: readout={readout!r} uses 1.0")
        else:
            runner = readout_corrector_for(build, parsed, scan, options.get("focal_px"))
            lookahead = parsed.lookahead
    else:
        runner, lookahead = build(parsed), 0
    stats, corrector = correct_job(
        Job(src, dst, "video"), runner, JobOptions(overwrite=overwrite, scan=scan, lookahead=lookahead)
    )
    source = "fallback" if notes else "user"  # a number given, or a learned method's fixed 1.0
    details = {"readout_source": source, "readout_interval": None, "camera": None, **stats.details}
    return {
        "frames": stats.frames,
        "seconds": round(stats.times.wall, 3),
        "readout": corrector.describe().get("readout"),
        **details,
        "notes": notes + list(corrector.describe().get("notes", [])) + stats.notes,
    }
