"""Encode HxWx3 uint8 RGB frames into a video file or stream with PyAV, atomically.

A file target is written to a hidden temporary file in the same folder
(``.<name>.<random>.tmp<suffix>``) and renamed over the target by a successful
:meth:`VideoWriter.close`, after a cheap check that the result opens and decodes. On an
exception, :meth:`VideoWriter.abort` (or leaving the ``with`` block by an exception)
removes the temporary file, so a failed run never leaves a file under the final name.
A stream target (``'-'`` = ``sys.stdout.buffer``, or a binary file object) cannot be
atomic: bytes already written stay written.

Frame timing: with ``streams_from=reader``, output frame ``i`` gets input frame ``i``'s
presentation time (the reader's :class:`~rsfix.video.reader.FrameClock`, in the input's time
base), so a variable-frame-rate clip keeps its timing exactly; otherwise frame ``i`` gets
``pts = i`` in a ``1/fps`` time base, so the frame rate equals ``info.fps`` exactly (e.g.
30000/1001). Every other track of the input is copied (:mod:`rsfix.video.tracks`), and the
container's tags (creation time, location, ...) with it.

Rotation: ``info.rotation`` is stored as a display matrix (PyAV 18
``VideoStream.set_display_rotation``; verified to survive in MP4, MOV and Matroska), so
players show the output turned like the input. The sample aspect ratio is kept.

Colour: RGB is converted to YUV with the input's matrix and range (``info.color``) and the
stream is tagged with the input's matrix, range, primaries and transfer, so decoders invert
the same conversion and HDR stays HDR; an untagged input gets BT.709, limited range.
``codec="auto"`` / ``pix_fmt="auto"``: a 10-bit (or deeper) input gets 10-bit HEVC
(libx265, yuv420p10le), anything else H.264 (libx264, yuv420p). The frames themselves are
8-bit RGB between decoder and encoder: a 10-bit output keeps the depth, tags and players'
behaviour, not more than 8 bits of precision.
"""

from __future__ import annotations

import os
import sys
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import numpy as np

from rsfix.video.reader import (
    HDR10,
    STDIO,
    ColorTags,
    VideoError,
    VideoInfo,
    VideoReader,
    matrix_name,
    reserve_temp_path,
    source_name,
)
from rsfix.video.signals import held_signals
from rsfix.video.threads import CloseOrAbort
from rsfix.video.tracks import TrackCopier, copy_tags

if TYPE_CHECKING:
    import av
    import av.container

# Codecs whose encoders take a ``crf`` option, and those that also take a named ``preset``.
CRF_CODECS = frozenset({"libx264", "libx264rgb", "libx265", "libvpx", "libvpx-vp9", "libaom-av1", "libsvtav1"})
PRESET_CODECS = frozenset({"libx264", "libx264rgb", "libx265"})
# Container format for a stream target when none is given: Matroska needs no seeking.
STREAM_FORMAT = "matroska"
# What a deep (10-bit+) input is written as by default: HEVC, which players decode in 10 bits.
DEEP_CODEC, DEEP_PIX_FMT = "libx265", "yuv420p10le"
# WebM holds only VP8/VP9/AV1: VP9 for 8-bit input; AV1 for deeper (this PyAV build's
# libvpx-vp9 has no 10-bit formats, libsvtav1 has yuv420p10le), as ffmpeg's own webm default.
WEBM_CODEC, WEBM_DEEP_CODEC = "libvpx-vp9", "libsvtav1"
# Video stream tags worth keeping (the muxers write encoder and handler names themselves;
# the rotation travels as a display matrix).
VIDEO_TAGS = ("language", "title", "timecode")


def resolve_encoding(
    info: VideoInfo, codec: str = "auto", pix_fmt: str = "auto", container: str | None = None
) -> tuple[str, str, str | None]:
    """(codec, pix_fmt, note) for an output of ``info``'s video; ``auto`` picks what the module doc says.

    ``container``: the output's format name (``webm`` takes VP9 / AV1 by default). The note (or
    None) says why a deep input comes out 8-bit (an explicit 8-bit codec or format).
    """
    import av

    deep = info.bit_depth > 8
    webm = container == "webm"
    if codec == "auto" and webm:
        codec = WEBM_DEEP_CODEC if deep and WEBM_DEEP_CODEC in av.codecs_available else WEBM_CODEC
    elif codec == "auto":
        codec = DEEP_CODEC if deep and DEEP_CODEC in av.codecs_available else "libx264"
    note = None
    if pix_fmt == "auto":
        pix_fmt = "yuv420p"
        if deep and codec in ("libx264", "h264"):
            # 10-bit H.264 exists but few players decode it: stay 8-bit unless asked.
            note = (
                f"{info.bit_depth}-bit input written as 8-bit H.264 (few players decode 10-bit H.264; "
                f"--codec auto writes 10-bit HEVC, --pix-fmt yuv420p10le keeps 10 bits in H.264)"
            )
        elif deep:
            try:
                formats = [f.name for f in av.codec.Codec(codec, "w").video_formats or ()]
            except (av.codec.codec.UnknownCodecError, ValueError):
                formats = []
            ten = next((f for f in (DEEP_PIX_FMT, "yuv420p10", "p010le") if f in formats), None)
            if ten is not None:
                pix_fmt = ten
            else:
                better = WEBM_DEEP_CODEC if webm else DEEP_CODEC
                note = (
                    f"{info.bit_depth}-bit input written as 8-bit ({codec} has no 10-bit 4:2:0 format; "
                    f"try --codec {better})"
                )
        pix_fmt, chroma_note = _keep_chroma(info, codec, pix_fmt)
        note = "; ".join(n for n in (note, chroma_note) if n) or None
    elif deep and _bit_depth_of(pix_fmt) <= 8:
        note = f"{info.bit_depth}-bit input written as 8-bit (--pix-fmt {pix_fmt})"
    return codec, pix_fmt, note


def _keep_chroma(info: VideoInfo, codec: str, pix_fmt: str) -> tuple[str, str | None]:
    """A 4:2:2 or 4:4:4 input keeps its chroma where the encoder has that format at the chosen
    depth (HEVC, ProRes; not H.264, whose 4:2:2 few players decode); else 4:2:0 with a note."""
    import av

    src = info.pix_fmt or ""
    chroma = next((c for c in ("422", "444") if c in src), None)
    if chroma is None or "420" not in pix_fmt:
        return pix_fmt, None
    wanted = pix_fmt.replace("420", chroma)
    try:
        formats = {f.name for f in av.codec.Codec(codec, "w").video_formats or ()}
    except (av.codec.codec.UnknownCodecError, ValueError):
        formats = set()
    if wanted in formats and codec not in ("libx264", "h264"):
        return wanted, None
    return pix_fmt, (
        f"4:{chroma[1]}:{chroma[2]} input written as 4:2:0 ({pix_fmt}; {codec} keeps it only with --pix-fmt "
        f"{wanted}, which few players decode)"
        if codec in ("libx264", "h264") and wanted in formats
        else f"4:{chroma[1]}:{chroma[2]} input written as 4:2:0 ({codec} has no {wanted})"
    )


def _bit_depth_of(pix_fmt: str) -> int:
    import av

    return max(c.bits for c in av.VideoFormat(pix_fmt).components)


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


QUICKTIME_FORMATS = ("mp4", "mov", "ipod", "ismv")
QUICKTIME_SUFFIXES = (".mp4", ".mov", ".m4v")


class VideoWriter(CloseOrAbort):
    """Write frames (np.ndarray [H, W, 3] uint8 RGB, H x W = ``info`` size) to a video.

    ``target``: a path (atomic, see module doc), ``'-'`` for stdout, or a writable binary
    file object. ``info``: size, exact ``fps`` and ``rotation`` to write (usually the
    reader's info; ``frames``/``codec``/audio fields are ignored). ``codec``, ``crf``,
    ``preset`` and ``pix_fmt`` go to the encoder (``crf`` only to CRF codecs: x264/x265/
    vpx/aom/svtav1; ``preset`` only to x264/x265; ``auto`` codec and format: see the module
    doc). ``container_format`` overrides the format guessed from the suffix (stream targets
    default to Matroska; ``'mp4'`` to a stream is written fragmented). ``streams_from``: a
    :class:`VideoReader` whose frame times, tags and other tracks are kept: every audio,
    subtitle and data track is copied, re-encoded or converted where the container needs it,
    or dropped with a note (:mod:`rsfix.video.tracks`); the writer drains the reader's queued
    packets up to the time of each frame it writes, and the rest on close. ``odd_size``: with a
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
        streams_from: VideoReader | None = None,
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
        is_webm = container_format == "webm" or (
            container_format is None and isinstance(target, (str, Path)) and str(target).lower().endswith(".webm")
        )
        codec, pix_fmt, depth_note = resolve_encoding(info, codec, pix_fmt, "webm" if is_webm else None)
        if depth_note:
            self.notes.append(depth_note)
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
            self.notes.append(f"padded {info.width}x{info.height} to {width}x{height} ({pix_fmt} needs an even size)")
        self.size = (width, height)
        self.codec, self.pix_fmt = codec, pix_fmt
        # Output frame i takes input frame i's time (VFR kept), else i / fps.
        self._clock = streams_from.clock if streams_from is not None else None
        self._first_pts: int | None = None
        self._last_pts = -1
        # Phones' QuickTime keys (com.apple.quicktime.make, com.android.model, ...) are written by
        # the MP4/MOV muxer only as mdta keys, with movflags=use_metadata_tags.
        keys = any(str(k).lower().startswith("com.") for k in getattr(streams_from, "metadata", {}) or {})
        try:
            self._container = self._open_output(target, container_format, metadata_keys=keys)
            hdr = getattr(streams_from, "hdr10", None)
            if hdr is not None and codec != "libx265":
                self.notes.append(
                    f"HDR10 metadata (mastering display, light level) not written: {codec} does not take it"
                )
            self._video = self._add_video(encoder, codec, crf, preset, pix_fmt, threads, hdr)
            if streams_from is not None:
                copy_tags(getattr(streams_from, "metadata", {}), self._container)
                for key in VIDEO_TAGS:
                    if key in getattr(streams_from, "video_metadata", {}):
                        self._video.metadata[key] = streams_from.video_metadata[key]
            feed = streams_from.packets if streams_from is not None else None
            self._tracks = TrackCopier(self._container, feed, self.notes) if feed is not None else None
        except BaseException:
            self.abort()
            raise

    # -- opening -------------------------------------------------------------------------

    def _open_output(
        self, target: str | Path | BinaryIO, fmt: str | None, metadata_keys: bool = False
    ) -> "av.container.OutputContainer":
        import av

        options: dict[str, str] = {}
        flags: list[str] = []
        if isinstance(target, (str, Path)) and str(target) != STDIO:
            final = Path(target)
            if final.is_dir():
                raise VideoError(f"{final}: is a folder; give an output file name")
            if not final.parent.is_dir():
                raise VideoError(f"{final}: the folder {final.parent} does not exist")
            # Held: an interrupt between creating the file and recording it would orphan it.
            with held_signals():
                temp = reserve_temp_path(final, suffix=f".tmp{final.suffix}", folder=False)
                self._final, self._temp = final, temp
            sink: str | BinaryIO = str(temp)
            if metadata_keys and (fmt in QUICKTIME_FORMATS or final.suffix.lower() in QUICKTIME_SUFFIXES):
                flags.append("use_metadata_tags")
        else:
            sink = sys.stdout.buffer if target == STDIO else target  # type: ignore[assignment]
            fmt = fmt or STREAM_FORMAT
            if fmt in QUICKTIME_FORMATS:
                # MP4 normally seeks back to write its index; fragments need no seeking.
                flags += ["frag_keyframe", "empty_moov"] + (["use_metadata_tags"] if metadata_keys else [])
        if flags:
            options["movflags"] = "+".join(flags)
        try:
            return av.open(sink, mode="w", format=fmt, options=options)
        except (av.FFmpegError, ValueError) as exc:
            self._remove_temp()
            what = f"format {fmt!r}" if fmt else f"a format for the suffix {Path(str(self._final)).suffix!r}"
            raise VideoError(f"{self.name}: cannot write {what} ({exc}); use .mp4, .mkv or .mov") from exc
        except BaseException:
            # Ctrl-C or SIGTERM between creating the temporary file and opening it: the
            # constructor never returns, so nobody else could remove it.
            self._remove_temp()
            raise

    def _add_video(
        self,
        encoder: "av.codec.Codec",
        codec: str,
        crf: int,
        preset: str,
        pix_fmt: str,
        threads: int,
        hdr: "HDR10 | None" = None,
    ) -> "av.video.stream.VideoStream":
        import av

        if encoder.name not in self._container.supported_codecs:
            raise VideoError(f"{self.name}: the {self._container.format.name} container cannot hold {codec} video")
        options: dict[str, str] = {}
        if codec in CRF_CODECS:
            options["crf"] = str(crf)
            if codec.startswith("libvpx"):
                options["b"] = "0"  # vpx is constant-quality only with a zero bitrate
        if codec in PRESET_CODECS:
            options["preset"] = preset
        if threads:
            options["threads"] = str(threads)
        if codec == "libx265":
            params = ["log-level=error"]  # x265 prints its settings to stderr otherwise
            if hdr is not None:
                # HDR10 static metadata, as x265 writes it into the stream (SEI), so HDR stays HDR.
                params += [f"master-display={hdr.master_display}"] if hdr.master_display else []
                params += [f"max-cll={hdr.max_cll}"] if hdr.max_cll else []
            options["x265-params"] = ":".join(params)
        if codec == "libsvtav1":
            # SVT-AV1 prints its whole configuration to stderr unless its own log level says
            # otherwise (an environment variable only; the user's own setting wins).
            os.environ.setdefault("SVT_LOG", "1")
        stream = self._container.add_stream(codec, rate=self.info.fps, options=options)
        if encoder.name in ("libx265", "hevc") and self._container.format.name.split(",")[0] in QUICKTIME_FORMATS:
            # Apple's players (QuickTime, Photos, iOS) play HEVC in MP4/MOV only when tagged hvc1;
            # the muxer's default hev1 is what ffmpeg writes without -tag:v hvc1.
            stream.codec_context.codec_tag = "hvc1"
        stream.width, stream.height = self.size
        stream.pix_fmt = pix_fmt
        self._time_base = Fraction(self._clock.time_base) if self._clock is not None else 1 / Fraction(self.info.fps)
        stream.codec_context.time_base = self._time_base
        if self._clock is not None:
            stream.time_base = self._time_base
        if self.info.sample_aspect_ratio:
            stream.codec_context.sample_aspect_ratio = self.info.sample_aspect_ratio
        self._yuv = not av.VideoFormat(pix_fmt).is_rgb
        tags = self.info.color or ColorTags()
        # The matrix and range write() converts with, tagged so decoders invert the same ones;
        # an untagged input gets BT.709 limited range, what players assume for HD.
        self._matrix = matrix_name(tags.matrix) if tags.specified and matrix_name(tags.matrix) else "ITU709"
        self._range = "JPEG" if tags.full_range else "MPEG"
        if self._yuv:
            cc = stream.codec_context
            cc.colorspace = getattr(av.video.reformatter.Colorspace, self._matrix)
            cc.color_range = getattr(av.video.reformatter.ColorRange, self._range)
            if tags.specified:
                cc.colorspace = tags.matrix if tags.matrix not in (0, 2) else cc.colorspace
                cc.color_primaries = tags.primaries
                cc.color_trc = tags.transfer
        if self.info.rotation % 360:
            stream.set_display_rotation(self.info.rotation % 360)
        self._pix_fmt = pix_fmt
        return stream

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
            yuv = rgb.reformat(format=self._pix_fmt, dst_colorspace=self._matrix, dst_color_range=self._range)
        else:
            yuv = rgb.reformat(format=self._pix_fmt)
        yuv.pts = self._next_pts()
        yuv.time_base = self._time_base
        self._mux(self._video.encode(yuv))
        self.frames_written += 1
        # The other tracks up to the end of this frame (its time plus one nominal frame period).
        self._write_tracks(until=float(yuv.pts * self._time_base + 1 / Fraction(self.info.fps)))

    def _next_pts(self) -> int:
        """This frame's time in ``self._time_base``: the input frame's (from the first one on),
        or i / fps; always increasing, as encoders require."""
        pts = self._clock.pop() if self._clock is not None else None
        if pts is None:
            pts = round(self.frames_written / Fraction(self.info.fps) / self._time_base)
            if self._first_pts is not None:
                pts += self._first_pts
        if self._first_pts is None:
            self._first_pts = pts
        pts = max(pts - self._first_pts, self._last_pts + 1)
        self._last_pts = pts
        return pts

    def _mux(self, packets: list["av.Packet"]) -> None:
        import av

        try:
            self._container.mux(packets)
        except av.FFmpegError as exc:
            raise VideoError(f"{self.name}: writing failed ({exc})") from exc
        # A BrokenPipeError (the reader of a stream target went away) propagates as it is:
        # the command line ends quietly on it, like other Unix filters.

    def _write_tracks(self, until: float | None) -> None:
        """Mux the queued packets of the other tracks that start before ``until`` seconds (all if None)."""
        if self._tracks is not None:
            self._tracks.write_until(until, self._mux)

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
            self._write_tracks(until=None)
            if self._tracks is not None:
                self._tracks.flush(self._mux)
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

        # No container yet when the constructor failed (or was interrupted) while opening it.
        if not self._closed and getattr(self, "_container", None) is not None:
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
