"""Where corrected frames go (a video writer or an image folder), and the guard that turns a
truncated input into a note instead of a failure when asked to."""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from rsfix.video import STDIO, ImageFolderWriter, TruncatedVideoError, VideoReader, VideoWriter

_PATTERN = re.compile(r"%0?(\d*)d")
DEFAULT_PATTERN = "%06d.png"


@dataclass(frozen=True)
class Encoding:
    """Encoder settings of a video output (see :class:`rsfix.video.VideoWriter`)."""

    codec: str = "auto"
    crf: int = 18
    preset: str = "medium"
    pix_fmt: str = "auto"


def has_frame_pattern(name: str) -> bool:
    """Whether a file name holds a printf frame-number pattern such as ``%06d``."""
    return _PATTERN.search(name) is not None


def frame_name(pattern: str, index: int) -> str:
    """The file name of frame ``index`` of an image-sequence pattern such as ``%06d.png``."""
    return _PATTERN.sub(lambda m: f"{index:0{m.group(1) or 1}d}", pattern, count=1)


def pattern_regex(pattern: str) -> re.Pattern[str]:
    """A regex matching every file name of an image-sequence pattern (``%06d.png`` -> digits + ``.png``)."""
    m = _PATTERN.search(pattern)
    if m is None:
        return re.compile(re.escape(pattern))
    return re.compile(re.escape(pattern[: m.start()]) + r"\d+" + re.escape(pattern[m.end() :]))


class FolderSink:
    """Adapt :class:`ImageFolderWriter` (which takes a name per frame) to the pipeline's sink.

    ``names``: the input's file names (image folders), or None to name frame i
    ``frame_name(pattern, i)`` (e.g. ``000000.png``).
    """

    def __init__(self, writer: ImageFolderWriter, names: list[str] | None, pattern: str = DEFAULT_PATTERN) -> None:
        self.writer, self.names, self.pattern, self.i = writer, names, pattern, 0

    def write(self, frame: np.ndarray) -> None:
        self.writer.write(frame, self.names[self.i] if self.names is not None else frame_name(self.pattern, self.i))
        self.i += 1

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


def open_sink(
    reader: Any,
    kind: str,
    dst: str,
    *,
    pattern: str | None = None,
    encoding: Encoding = Encoding(),
    overwrite: bool = False,
) -> VideoWriter | FolderSink:
    """The sink of one output: ``kind`` ``images`` (folder ``dst``, frames named by ``pattern`` or
    the reader's own names), ``video`` (file ``dst``) or ``stdout`` (Matroska). Video outputs keep
    a video reader's frame times, tags and other tracks. Raises :class:`rsfix.video.VideoError`."""
    if kind == "images":
        names = None if pattern else list(getattr(reader, "names", None) or []) or None
        return FolderSink(ImageFolderWriter(dst, overwrite=overwrite), names, pattern or DEFAULT_PATTERN)
    target: Any = sys.stdout.buffer if kind == "stdout" or dst == STDIO else dst
    return VideoWriter(
        target,
        reader.info,
        codec=encoding.codec,
        crf=encoding.crf,
        preset=encoding.preset,
        pix_fmt=encoding.pix_fmt,
        streams_from=reader if isinstance(reader, VideoReader) else None,
        container_format="matroska" if target is sys.stdout.buffer else None,
    )


class TruncationGuard:
    """Iterate ``reader``; with ``allow`` a truncated input ends the stream with a note instead of failing."""

    def __init__(self, reader: Any, allow: bool) -> None:
        self.reader, self.allow = reader, allow
        self.notes: list[str] = []

    def __iter__(self) -> Iterator[np.ndarray]:
        try:
            yield from self.reader
        except TruncatedVideoError as e:
            if not self.allow:
                raise
            self.notes.append(f"{e}; corrected the {e.frames_read} readable frames")
