"""Image folders as frame sequences: read in natural order, write back with the same names.

Pixels are decoded with OpenCV ignoring any EXIF orientation (frames stay in sensor
orientation, like :class:`rsfix.video.reader.VideoReader`), converted to 8-bit RGB
(16-bit images are scaled down, grey is replicated to 3 channels, alpha is dropped).
Image sizes are checked up front from the file headers (Pillow reads them without
decoding), so a mixed folder fails before any work.
"""
from __future__ import annotations

import os
import re
import shutil
from fractions import Fraction
from pathlib import Path
from typing import Generator, Iterator

import numpy as np

from rsfix.video.reader import DEFAULT_FPS, VideoError, VideoInfo, reserve_temp_path
from rsfix.video.threads import CloseOrAbort, prefetch

IMAGE_EXTENSIONS = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"})
JPEG_QUALITY = 95
PNG_COMPRESSION = 3  # zlib level: 3 is several times faster than 9 for ~10% larger files
WEBP_QUALITY = 95


def natural_key(name: str) -> list[int | str]:
    """Sort key where digit runs compare as numbers: frame2 < frame10 (case-insensitive)."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def list_images(folder: Path) -> list[Path]:
    """Image files (by extension, hidden files skipped) directly in ``folder``, natural order."""
    files = [
        p for p in folder.iterdir()
        if p.is_file() and not p.name.startswith(".") and p.suffix.lower() in IMAGE_EXTENSIONS
    ]
    return sorted(files, key=lambda p: natural_key(p.name))


def _header_size(path: Path) -> tuple[int, int]:
    """(width, height) from the file header, without decoding the pixels."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            return image.size
    except (UnidentifiedImageError, OSError) as exc:
        raise VideoError(f"{path}: not a readable image ({exc})") from exc


def read_image(path: Path) -> np.ndarray:
    """Decode one image file to np.ndarray [H, W, 3] uint8 RGB (EXIF orientation ignored)."""
    import cv2

    data = np.fromfile(path, dtype=np.uint8)  # np.fromfile + imdecode handles any path
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION)
    if bgr is None:
        raise VideoError(f"{path}: not a readable image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def write_image(path: Path, frame: np.ndarray) -> None:
    """Encode np.ndarray [H, W, 3] uint8 RGB to ``path`` in the format of its extension."""
    import cv2

    suffix = path.suffix.lower()
    params: list[int] = []
    if suffix in (".jpg", ".jpeg"):
        params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
    elif suffix == ".png":
        params = [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION]
    elif suffix == ".webp":
        params = [cv2.IMWRITE_WEBP_QUALITY, WEBP_QUALITY]
    ok, data = cv2.imencode(suffix, cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise VideoError(f"{path}: cannot encode a {suffix} image")
    data.tofile(path)


class ImageFolderReader:
    """Iterate the images of a folder as frames (np.ndarray [H, W, 3] uint8 RGB).

    Files with the extensions in :data:`IMAGE_EXTENSIONS` are taken in natural order
    (``frame2`` before ``frame10``); other files are ignored. All must have the same
    size. ``fps`` is the rate to assume (a folder has none), default 30.

    Raises :class:`VideoError` at open for a missing path, a folder without images, or an
    image whose size differs from the first one (the message names that file).

    Attributes: ``names`` (file names, in order), ``paths``, ``info`` (``codec='images'``,
    ``rotation=0``, no audio), ``frames_read``, ``audio`` (always None). Iterating yields
    frames; :meth:`items` yields ``(name, frame)``.
    """

    audio = None

    def __init__(self, folder: str | Path, *, fps: Fraction | int | None = None, threads: bool = True) -> None:
        self.folder = Path(folder)
        if not self.folder.exists():
            raise VideoError(f"{self.folder}: no such folder")
        if not self.folder.is_dir():
            raise VideoError(f"{self.folder}: not a folder")
        self.paths = list_images(self.folder)
        if not self.paths:
            exts = ", ".join(sorted(IMAGE_EXTENSIONS))
            raise VideoError(f"{self.folder}: no images in this folder (looked for {exts})")
        self.names = [p.name for p in self.paths]
        width, height = _header_size(self.paths[0])
        for path in self.paths[1:]:
            size = _header_size(path)
            if size != (width, height):
                raise VideoError(
                    f"{path}: is {size[0]}x{size[1]} but {self.paths[0].name} is {width}x{height}; "
                    f"all images of a sequence must have the same size"
                )
        rate = Fraction(fps) if fps is not None else DEFAULT_FPS
        if rate <= 0:
            raise VideoError(f"{self.folder}: invalid frame rate {fps}")
        self.info = VideoInfo(
            width=width, height=height, fps=rate, frames=len(self.paths), rotation=0,
            has_audio=False, codec="images", duration=float(len(self.paths) / rate),
        )
        self.threads = threads
        self.frames_read = 0
        self._source: Generator[np.ndarray, None, None] | None = None

    def _read_all(self) -> Generator[np.ndarray, None, None]:
        for path in self.paths:
            frame = read_image(path)
            if frame.shape[:2] != (self.info.height, self.info.width):
                raise VideoError(f"{path}: decodes to {frame.shape[1]}x{frame.shape[0]}, not "
                                 f"{self.info.width}x{self.info.height}")
            yield frame

    def __iter__(self) -> Iterator[np.ndarray]:
        """Yield the frames in natural file-name order (read ahead in a thread if ``threads``)."""
        frames = self._read_all()
        self._source = prefetch(frames, depth=4) if self.threads else frames
        for frame in self._source:
            self.frames_read += 1
            yield frame

    def items(self) -> Iterator[tuple[str, np.ndarray]]:
        """Yield ``(file name, frame)`` pairs."""
        yield from zip(self.names, self)

    def close(self) -> None:
        """Stop a read-ahead thread, if any (idempotent)."""
        if self._source is not None:
            self._source.close()

    def __enter__(self) -> "ImageFolderReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ImageFolderWriter(CloseOrAbort):
    """Write frames as image files named like the input's into ``outdir``, atomically.

    Atomic per run: files go into a hidden temporary folder next to ``outdir``
    (``.<outdir name>.<random>.tmp``) and :meth:`close` renames that folder to ``outdir``.
    :meth:`abort` (or an exception in the ``with`` block) deletes it, so a failed run leaves
    no partial folder. ``outdir`` must not exist, or be empty, or ``overwrite=True``
    replaces it as a whole at close (the old folder is deleted only after the new one
    is complete). The format follows each name's extension (JPEG quality 95, PNG level 3).

    ``write(frame, name)``: ``frame`` np.ndarray [H, W, 3] uint8 RGB, ``name`` a bare file
    name (no folder part) with an image extension.
    """

    def __init__(self, outdir: str | Path, *, overwrite: bool = False) -> None:
        self.outdir = Path(outdir)
        self.frames_written = 0
        self._names: set[str] = set()
        if self.outdir.exists():
            if not self.outdir.is_dir():
                raise VideoError(f"{self.outdir}: exists and is not a folder")
            if any(self.outdir.iterdir()) and not overwrite:
                raise VideoError(f"{self.outdir}: folder exists and is not empty (allow overwriting to replace it)")
        parent = self.outdir.parent
        if not parent.is_dir():
            raise VideoError(f"{self.outdir}: the folder {parent} does not exist")
        self._temp: Path | None = reserve_temp_path(self.outdir, suffix=".tmp", folder=True)

    def write(self, frame: np.ndarray, name: str) -> None:
        """Encode ``frame`` (np.ndarray [H, W, 3] uint8 RGB) as ``name`` in the output folder."""
        if self._temp is None:
            raise VideoError(f"{self.outdir}: write() after close")
        if Path(name).name != name or Path(name).suffix.lower() not in IMAGE_EXTENSIONS:
            raise VideoError(f"{name!r}: not a bare image file name")
        if name in self._names:
            raise VideoError(f"{name}: written twice to {self.outdir}")
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise VideoError(f"{name}: frame is {frame.shape} {frame.dtype}, expected [H, W, 3] uint8 RGB")
        write_image(self._temp / name, frame)
        self._names.add(name)
        self.frames_written += 1

    def close(self) -> None:
        """Move the finished folder to ``outdir`` (VideoError if nothing was written)."""
        if self._temp is None:
            return
        try:
            if self.frames_written == 0:
                raise VideoError(f"{self.outdir}: no frames to write; nothing was written")
            old: Path | None = None
            if self.outdir.exists():
                # os.replace cannot put a folder over a non-empty one: move the old aside
                # first, and delete it only once the new one is in place.
                old = reserve_temp_path(self.outdir, suffix=".old", folder=True)
                os.replace(self.outdir, old / self.outdir.name)
            try:
                os.replace(self._temp, self.outdir)
            except OSError:
                if old is not None:
                    os.replace(old / self.outdir.name, self.outdir)  # put the old one back
                    old.rmdir()
                raise
            self._temp = None
            if old is not None:
                shutil.rmtree(old)
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Delete the temporary folder (idempotent)."""
        if self._temp is not None:
            shutil.rmtree(self._temp, ignore_errors=True)
            self._temp = None
