"""Image folders as frame sequences: read in natural order, write back with the same names.

Pixels are decoded with OpenCV ignoring any EXIF orientation (frames stay in sensor
orientation, like :class:`rsfix.video.reader.VideoReader`), converted to 8-bit RGB
(16-bit images are scaled down, grey is replicated to 3 channels, alpha is dropped).
Image sizes are checked up front from the file headers (Pillow reads them without
decoding), so a mixed folder fails before any work.
"""

from __future__ import annotations

import re
from fractions import Fraction
from pathlib import Path
from typing import Generator, Iterator

import numpy as np

from rsfix.video.folder import StagedFolder
from rsfix.video.reader import DEFAULT_FPS, VideoError, VideoInfo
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
        p
        for p in folder.iterdir()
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
            width=width,
            height=height,
            fps=rate,
            frames=len(self.paths),
            rotation=0,
            has_audio=False,
            codec="images",
            duration=float(len(self.paths) / rate),
        )
        self.threads = threads
        self.frames_read = 0
        self._source: Generator[np.ndarray, None, None] | None = None

    def _read_all(self) -> Generator[np.ndarray, None, None]:
        for path in self.paths:
            frame = read_image(path)
            if frame.shape[:2] != (self.info.height, self.info.width):
                raise VideoError(
                    f"{path}: decodes to {frame.shape[1]}x{frame.shape[0]}, not {self.info.width}x{self.info.height}"
                )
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
    """Write frames as image files into ``outdir``, all at once when the run succeeds.

    Files are staged and moved into place by :meth:`close` (see
    :class:`rsfix.video.folder.StagedFolder`): a new ``outdir`` appears whole; into an
    existing one only the written names are added, and other files are never touched.
    Without ``overwrite`` a name that already exists there is an error; with it, those
    names are replaced (each atomically) and stale frames of an earlier rsfix run into the
    same folder are removed (only files its manifest lists, unchanged). :meth:`abort` (or
    an exception in the ``with`` block) leaves ``outdir`` as it was. The format follows each
    name's extension (JPEG quality 95, PNG level 3).

    ``write(frame, name)``: ``frame`` np.ndarray [H, W, 3] uint8 RGB, ``name`` a bare file
    name (no folder part) with an image extension.
    """

    def __init__(self, outdir: str | Path, *, overwrite: bool = False) -> None:
        self.outdir = Path(outdir)
        self.frames_written = 0
        self._folder: StagedFolder | None = StagedFolder(self.outdir, overwrite=overwrite)

    def write(self, frame: np.ndarray, name: str) -> None:
        """Encode ``frame`` (np.ndarray [H, W, 3] uint8 RGB) as ``name`` in the output folder."""
        if self._folder is None:
            raise VideoError(f"{self.outdir}: write() after close")
        if Path(name).suffix.lower() not in IMAGE_EXTENSIONS:
            raise VideoError(f"{name!r}: not a bare image file name")
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise VideoError(f"{name}: frame is {frame.shape} {frame.dtype}, expected [H, W, 3] uint8 RGB")
        write_image(self._folder.path(name), frame)
        self.frames_written += 1

    def close(self) -> None:
        """Move the written frames into ``outdir`` (VideoError if nothing was written)."""
        if self._folder is None:
            return
        try:
            if self.frames_written == 0:
                raise VideoError(f"{self.outdir}: no frames to write; nothing was written")
            self._folder.commit()
            self._folder = None
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Drop the staged frames; ``outdir`` stays as it was (idempotent)."""
        if self._folder is not None:
            self._folder.abort()
            self._folder = None
