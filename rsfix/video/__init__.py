"""Video and image-sequence I/O: frames in and out as np.ndarray [H, W, 3] uint8 RGB.

- :func:`open_source` picks the reader: a folder -> :class:`ImageFolderReader`, ``'-'``
  -> :class:`VideoReader` on stdin, a file -> :class:`VideoReader`.
- :class:`VideoReader` yields frames in sensor orientation (no auto-rotation) and queues
  the input's frame times and other tracks for a :class:`VideoWriter` built with
  ``streams_from=reader``.
- :class:`VideoWriter` writes atomically (temporary file + rename), with the input's frame
  times (variable frame rates kept), every audio/subtitle/data track, the container's tags,
  rotation, sample aspect ratio, colour tags and bit depth.
- :func:`prefetch` and :class:`BackgroundWriter` overlap decoding/encoding with compute.

Every user-caused problem raises :class:`VideoError` with a one-line message.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

from rsfix.video.images import ImageFolderReader, ImageFolderWriter, natural_key
from rsfix.video.reader import (
    STDIO,
    TruncatedVideoError,
    VideoError,
    VideoInfo,
    VideoReader,
    probe,
)
from rsfix.video.threads import BackgroundWriter, prefetch
from rsfix.video.writer import VideoWriter


def open_source(
    source: str | Path, *, fps: Fraction | int | None = None, threads: bool = True, audio: bool = True
) -> VideoReader | ImageFolderReader:
    """Open ``source`` for reading: a folder of images, ``'-'`` (stdin) or a video file.

    ``fps`` is used for image folders only (default 30); a video keeps its own rate.
    ``audio=False``: do not queue a video's audio packets (no writer will drain them).
    Raises :class:`VideoError` for a missing path or an unreadable input.
    """
    if str(source) != STDIO and not Path(source).exists():
        raise VideoError(f"{source}: no such file or folder")
    if str(source) != STDIO and Path(source).is_dir():
        return ImageFolderReader(source, fps=fps, threads=threads)
    return VideoReader(source, threads=threads, audio=audio)


__all__ = [
    "BackgroundWriter",
    "ImageFolderReader",
    "ImageFolderWriter",
    "STDIO",
    "TruncatedVideoError",
    "VideoError",
    "VideoInfo",
    "VideoReader",
    "VideoWriter",
    "natural_key",
    "open_source",
    "prefetch",
    "probe",
]
