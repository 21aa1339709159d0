"""Encode HxWx3 uint8 RGB frames into a video file or stream with PyAV, atomically.

A file target is written to a hidden temporary file in the same folder
(``.<name>.<random>.tmp<suffix>``) and renamed over the target by a successful
:meth:`VideoWriter.close`, after a cheap check that the result opens and decodes. On an
exception, :meth:`VideoWriter.abort` (or leaving the ``with`` block by an exception)
removes the temporary file, so a failed run never leaves a file under the final name.
A stream target (``'-'`` = ``sys.stdout.buffer``, or a binary file object) cannot be
atomic: bytes already written stay written.

Frame timing: frame ``i`` gets ``pts = i`` in a ``1/fps`` time base, so the output frame
rate equals ``info.fps`` exactly (e.g. 30000/1001) and variable-rate input becomes
constant-rate. Rotation: ``info.rotation`` is stored as a display matrix (PyAV 18
``VideoStream.set_display_rotation``; verified to survive in MP4, MOV and Matroska), so
players show the output turned like the input. Colour: RGB is converted with the BT.709
matrix, limited range, and the stream is tagged so (players then invert it correctly).
"""
from __future__ import annotations

import os
import sys
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import numpy as np

from rsfix.video.reader import STDIO, VideoError, VideoInfo, VideoReader, reserve_temp_path, source_name
from rsfix.video.threads import CloseOrAbort

if TYPE_CHECKING:
    import av
    import av.container

# Codecs whose encoders take a ``crf`` option, and those that also take a named ``preset``.
CRF_CODECS = frozenset({"libx264", "libx264rgb", "libx265", "libvpx", "libvpx-vp9", "libaom-av1", "libsvtav1"})
PRESET_CODECS = frozenset({"libx264", "libx264rgb", "libx265"})
# Container format for a stream target when none is given: Matroska needs no seeking.
STREAM_FORMAT = "matroska"
# Audio codec to re-encode to when the output container cannot hold the input's codec.
FALLBACK_AUDIO = {"webm": "libopus", "ogg": "libvorbis"}
DEFAULT_FALLBACK_AUDIO = "aac"


def needs_even_size(pix_fmt: str) -> tuple[bool, bool]:
    """Whether ``pix_fmt`` subsamples chroma horizontally / vertically (yuv420p: both)."""
    import av

    probe_fmt = av.VideoFormat(pix_fmt, 2, 2)
    chroma = [c for c in probe_fmt.components if c.is_chroma]
    if not chroma:
        return False, False
    return chroma[0].width < 2, chroma[0].height < 2


def pad_to_even(frame: np.ndarray, even_w: bool, even_h: bool) -> np.ndarray:
    """Pad [H, W, 3] by repeating the last column/row so W/H become even where required."""
    pad_h = frame.shape[0] % 2 if even_h else 0
    pad_w = frame.shape[1] % 2 if even_w else 0
    if not (pad_h or pad_w):
        return frame
    return np.pad(frame, ((0, pad_h), (0, pad_w), (0, 0)), mode="edge")


class VideoWriter(CloseOrAbort):
    """Write frames (np.ndarray [H, W, 3] uint8 RGB, H x W = ``info`` size) to a video.

    ``target``: a path (atomic, see module doc), ``'-'`` for stdout, or a writable binary
    file object. ``info``: size, exact ``fps`` and ``rotation`` to write (usually the
    reader's info; ``frames``/``codec``/audio fields are ignored). ``codec``, ``crf``,
    ``preset`` and ``pix_fmt`` go to the encoder (``crf`` only to CRF codecs: x264/x265/
    vpx/aom/svtav1; ``preset`` only to x264/x265). ``container_format`` overrides the
    format guessed from the suffix (stream targets default to Matroska; ``'mp4'`` to a
    stream is written fragmented). ``audio_from``: a :class:`VideoReader` whose audio is
    copied (stream copy when the container accepts the codec, else re-encoded to AAC, or
    Opus/Vorbis for WebM/Ogg); the writer drains the reader's queued audio packets up to
    the time of each frame it writes, and the rest on close. ``odd_size``: with a
    chroma-subsampled ``pix_fmt`` (yuv420p) an odd width/height cannot be encoded;
    ``'pad'`` (default) repeats the last column/row to make it even (the output is then
    one pixel larger, see ``size`` and ``notes``), ``'error'`` raises VideoError at open.
    ``threads``: encoder threads (0 = codec default, 1 = single-threaded).

    Raises :class:`VideoError` at open for an unknown codec, a codec the container cannot
    hold, an unsupported pixel format, an unwritable target or an odd size with
    ``odd_size='error'``; at ``write`` for a frame of the wrong shape/dtype; at ``close``
    when nothing was written or the result does not decode.

    Attributes: ``frames_written``, ``size`` ((width, height) actually encoded),
    ``notes`` (user-facing one-line remarks: padding, audio re-encoding, dropped audio).
    """

    def __init__(
        self,
        target: str | Path | BinaryIO,
        info: VideoInfo,
        *,
        codec: str = "libx264",
        crf: int = 18,
        preset: str = "medium",
        pix_fmt: str = "yuv420p",
        audio_from: VideoReader | None = None,
        container_format: str | None = None,
        odd_size: str = "pad",
        threads: int = 0,
    ) -> None:

        self.name = source_name(target) if target != STDIO else "stdout"
        self.info = info
        self.frames_written = 0
        self.notes: list[str] = []
        self._closed = False
        self._final: Path | None = None
        self._temp: Path | None = None
        if odd_size not in ("pad", "error"):
            raise ValueError(f"odd_size must be 'pad' or 'error', got {odd_size!r}")
        if info.fps <= 0:
            raise VideoError(f"{self.name}: invalid frame rate {info.fps}")
        encoder = _check_codec(codec, pix_fmt)
        self._even_w, self._even_h = needs_even_size(pix_fmt)
        width, height = info.width, info.height
        if (self._even_w and width % 2) or (self._even_h and height % 2):
            if odd_size == "error":
                raise VideoError(
                    f"{self.name}: {width}x{height} cannot be encoded as {pix_fmt} (needs an even "
                    f"size); crop or pad the frames, or use pix_fmt yuv444p"
                )
            width += width % 2 if self._even_w else 0
            height += height % 2 if self._even_h else 0
            self.notes.append(
                f"padded {info.width}x{info.height} to {width}x{height} ({pix_fmt} needs an even size)"
            )
        self.size = (width, height)
        self._container = self._open_output(target, container_format)
        try:
            self._video = self._add_video(encoder, codec, crf, preset, pix_fmt, threads)
            self._audio_in = audio_from.audio if audio_from is not None else None
            self._audio_out: "av.stream.Stream | None" = None
            self._audio_copy = True
            if self._audio_in is not None:
                self._add_audio()
        except BaseException:
            self.abort()
            raise

    # -- opening -------------------------------------------------------------------------

    def _open_output(self, target: str | Path | BinaryIO, fmt: str | None) -> "av.container.OutputContainer":
        import av

        options: dict[str, str] = {}
        if isinstance(target, (str, Path)) and str(target) != STDIO:
            final = Path(target)
            if final.is_dir():
                raise VideoError(f"{final}: is a folder; give an output file name")
            if not final.parent.is_dir():
                raise VideoError(f"{final}: the folder {final.parent} does not exist")
            temp = reserve_temp_path(final, suffix=f".tmp{final.suffix}", folder=False)
            self._final, self._temp = final, temp
            sink: str | BinaryIO = str(temp)
        else:
            sink = sys.stdout.buffer if target == STDIO else target  # type: ignore[assignment]
            fmt = fmt or STREAM_FORMAT
            if fmt in ("mp4", "mov", "ipod", "ismv"):
                # MP4 normally seeks back to write its index; fragments need no seeking.
                options["movflags"] = "frag_keyframe+empty_moov"
        try:
            return av.open(sink, mode="w", format=fmt, options=options)
        except (av.FFmpegError, ValueError) as exc:
            self._remove_temp()
            what = f"format {fmt!r}" if fmt else f"a format for the suffix {Path(str(self._final)).suffix!r}"
            raise VideoError(
                f"{self.name}: cannot write {what} ({exc}); use .mp4, .mkv or .mov"
            ) from exc

    def _add_video(
        self, encoder: "av.codec.Codec", codec: str, crf: int, preset: str, pix_fmt: str, threads: int
    ) -> "av.video.stream.VideoStream":
        import av

        if encoder.name not in self._container.supported_codecs:
            raise VideoError(
                f"{self.name}: the {self._container.format.name} container cannot hold {codec} video"
            )
        options: dict[str, str] = {}
        if codec in CRF_CODECS:
            options["crf"] = str(crf)
            if codec.startswith("libvpx"):
                options["b"] = "0"  # vpx is constant-quality only with a zero bitrate
        if codec in PRESET_CODECS:
            options["preset"] = preset
        if threads:
            options["threads"] = str(threads)
        stream = self._container.add_stream(codec, rate=self.info.fps, options=options)
        stream.width, stream.height = self.size
        stream.pix_fmt = pix_fmt
        stream.codec_context.time_base = 1 / self.info.fps
        self._yuv = not av.VideoFormat(pix_fmt).is_rgb
        if self._yuv:
            # Tag the matrix write() converts with, so decoders invert the same one.
            stream.codec_context.colorspace = av.video.reformatter.Colorspace.ITU709
            stream.codec_context.color_range = av.video.reformatter.ColorRange.MPEG
        if self.info.rotation % 360:
            stream.set_display_rotation(self.info.rotation % 360)
        self._pix_fmt = pix_fmt
        return stream

    def _add_audio(self) -> None:
        assert self._audio_in is not None
        src = self._audio_in.stream
        fmt = self._container.format.name.split(",")[0]
        if src.codec_context.name in self._container.supported_codecs:
            self._audio_out = self._container.add_stream_from_template(src)
            return
        fallback = FALLBACK_AUDIO.get(fmt, DEFAULT_FALLBACK_AUDIO)
        self._audio_copy = False
        rate = src.codec_context.sample_rate or 48000
        if fallback == "libopus" and rate not in (8000, 12000, 16000, 24000, 48000):
            rate = 48000
        stream = self._container.add_stream(fallback, rate=rate)
        stream.codec_context.layout = src.codec_context.layout
        self._audio_out = stream
        self.notes.append(
            f"audio re-encoded from {src.codec_context.name} to {fallback} "
            f"({fmt} cannot hold {src.codec_context.name})"
        )

    # -- writing -------------------------------------------------------------------------

    def write(self, frame: np.ndarray) -> None:
        """Encode one frame: np.ndarray [H, W, 3] uint8 RGB with H, W = info.height, width."""
        import av

        if self._closed:
            raise VideoError(f"{self.name}: write() after close")
        expected = (self.info.height, self.info.width, 3)
        if frame.shape != expected or frame.dtype != np.uint8:
            raise VideoError(
                f"{self.name}: frame {self.frames_written} is {frame.shape} {frame.dtype}, "
                f"expected {expected} uint8 RGB"
            )
        rgb = av.VideoFrame.from_ndarray(
            np.ascontiguousarray(pad_to_even(frame, self._even_w, self._even_h)), format="rgb24"
        )
        if self._yuv:
            yuv = rgb.reformat(format=self._pix_fmt, dst_colorspace="ITU709", dst_color_range="MPEG")
        else:
            yuv = rgb.reformat(format=self._pix_fmt)
        yuv.pts = self.frames_written
        yuv.time_base = self._video.codec_context.time_base
        self._mux(self._video.encode(yuv))
        self.frames_written += 1
        self._write_audio(until=self.frames_written / self.info.fps)

    def _mux(self, packets: list["av.Packet"]) -> None:
        import av

        try:
            self._container.mux(packets)
        except av.FFmpegError as exc:
            raise VideoError(f"{self.name}: writing failed ({exc})") from exc
        # A BrokenPipeError (the reader of a stream target went away) propagates as it is:
        # the command line ends quietly on it, like other Unix filters.

    def _write_audio(self, until: Fraction | None) -> None:
        """Mux the queued input audio that starts before ``until`` seconds (all if None)."""
        if self._audio_in is None or self._audio_out is None:
            return
        shift = self._audio_in.video_start
        for packet in self._audio_in.pop_until(None if until is None else float(until)):
            if packet.pts is None or packet.time_base is None:
                continue
            start = packet.pts * packet.time_base - shift
            end = start + (packet.duration or 0) * packet.time_base
            if end < 0:
                continue  # audio wholly before the first video frame has nothing to go with
            if self._audio_copy:
                offset = round(shift / packet.time_base)
                packet.pts -= offset
                if packet.dts is not None:
                    packet.dts -= offset
                packet.stream = self._audio_out
                self._mux([packet])
            else:
                self._reencode(packet)

    def _reencode(self, packet: "av.Packet") -> None:
        import av

        assert self._audio_out is not None
        try:
            frames = packet.decode()
        except av.FFmpegError:
            return  # a damaged audio packet: skip it rather than lose the video
        for frame in frames:
            frame.pts = None  # let the encoder number samples continuously from 0
            self._mux(self._audio_out.encode(frame))

    # -- finishing -----------------------------------------------------------------------

    def close(self) -> None:
        """Flush, close, verify the output decodes, then rename it over the target.

        Raises :class:`VideoError` (and removes the temporary file) when no frame was
        written or the result does not decode.
        """
        if self._closed:
            return
        try:
            if self.frames_written == 0:
                raise VideoError(f"{self.name}: no frames to write; nothing was written")
            self._mux(self._video.encode(None))
            self._write_audio(until=None)
            if self._audio_out is not None and not self._audio_copy:
                self._mux(self._audio_out.encode(None))
            self._closed = True
            self._container.close()
            if self._temp is not None:
                rotation = _verify(self._temp, self.name)
                if rotation != self.info.rotation % 360:
                    self.notes.append(
                        f"the {self._container.format.name} container did not keep the "
                        f"{self.info.rotation} degree rotation; players will show the frames unrotated"
                    )
                os.replace(self._temp, self._final)  # atomic on one file system
                self._temp = None
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Stop writing and remove the temporary file (idempotent; never raises on cleanup)."""
        import av

        if not self._closed:
            self._closed = True
            try:
                self._container.close()
            except (av.FFmpegError, OSError, ValueError):
                pass  # the output is being thrown away; its close error does not matter
        self._remove_temp()

    def _remove_temp(self) -> None:
        if self._temp is not None:
            self._temp.unlink(missing_ok=True)
            self._temp = None



def _check_codec(codec: str, pix_fmt: str) -> "av.codec.Codec":
    """The encoder named ``codec``; VideoError if unknown or if it cannot take ``pix_fmt``."""
    import av

    try:
        encoder = av.codec.Codec(codec, "w")
    except (av.codec.codec.UnknownCodecError, ValueError) as exc:
        raise VideoError(f"unknown video encoder {codec!r} (try libx264, libx265 or libvpx-vp9)") from exc
    if encoder.type != "video":
        raise VideoError(f"{codec!r} is not a video encoder")
    formats = [f.name for f in encoder.video_formats or ()]
    if formats and pix_fmt not in formats:
        raise VideoError(f"{codec} cannot encode pix_fmt {pix_fmt!r}; it takes {', '.join(formats[:8])}")
    return encoder


def _verify(path: Path, name: str) -> int:
    """Cheap check that ``path`` is non-empty and its first video frame decodes.

    Returns that frame's rotation (counter-clockwise degrees, 0/90/180/270).
    """
    import av

    if path.stat().st_size == 0:
        raise VideoError(f"{name}: the encoder produced an empty file; nothing was written")
    try:
        with av.open(str(path)) as container:
            frame = next(container.decode(video=0), None)
    except av.FFmpegError as exc:
        raise VideoError(f"{name}: the written video does not decode ({exc}); nothing was written") from exc
    if frame is None:
        raise VideoError(f"{name}: the written video holds no frame; nothing was written")
    return int(round(frame.rotation / 90.0)) % 4 * 90


__all__ = ["VideoWriter", "needs_even_size", "pad_to_even"]
