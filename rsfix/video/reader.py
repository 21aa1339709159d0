"""Decode videos (files, file objects, stdin) into HxWx3 uint8 RGB frames with PyAV.

Frames come out in *sensor* orientation: PyAV never applies the display matrix to decoded
frames (the PyAV equivalent of ffmpeg ``-noautorotate``), which is what rolling-shutter
correction needs because the shutter sweeps the sensor rows, not the displayed rows. The
rotation is reported in :attr:`VideoInfo.rotation` so the writer can store it back.

Audio, subtitles and data tracks are never decoded here: the reader demuxes them alongside
the video and queues their *packets* (compressed, a few kB per second) in a
:class:`PacketFeed`, which a :class:`rsfix.video.writer.VideoWriter` built with
``streams_from=reader`` drains as it writes (``-map 0``: every track is kept). This works for
stdin too, where the input cannot be opened a second time.

Timing: every decoded frame's presentation timestamp is queued in a :class:`FrameClock`, so
the writer gives output frame i exactly input frame i's time: a variable-frame-rate phone clip
keeps its timing, and its audio stays in sync.
"""

from __future__ import annotations

import collections
import os
import re
import secrets
import sys
import threading
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO, Generator, Iterator

import numpy as np

from rsfix.video.threads import prefetch

if TYPE_CHECKING:
    import av
    import av.container

DEFAULT_FPS = Fraction(30)
STDIO = "-"


class VideoError(Exception):
    """A video problem caused by the user's input, as one user-facing line (printed as is)."""


class TruncatedVideoError(VideoError):
    """The input ended or broke before its declared end; ``frames_read`` frames were good.

    Raised by :meth:`VideoReader.__iter__` *after* the last good frame was yielded, so a
    caller that already wrote those frames can keep or discard them and say so.
    """

    def __init__(self, message: str, frames_read: int) -> None:
        super().__init__(message)
        self.frames_read = frames_read


@dataclass(frozen=True)
class VideoInfo:
    """What a video stream declares, as read by :func:`probe` / :class:`VideoReader`.

    ``width``/``height`` are the coded (sensor-orientation) size in pixels. ``fps`` is the
    exact frame rate (e.g. ``Fraction(30000, 1001)``). ``frames`` is the container's frame
    count or an estimate from duration x fps (``None`` when unknown, e.g. on a pipe).
    ``rotation`` is the counter-clockwise angle in degrees (0, 90, 180 or 270) a player
    turns the decoded picture by to display it -- the convention of ffmpeg's
    ``-display_rotation`` and of PyAV's ``VideoFrame.rotation``; a portrait phone clip
    tagged with the legacy ``rotate=90`` reads 270. ``codec`` is the video codec name,
    ``duration`` seconds (``None`` if unknown), ``audio_codec`` the audio codec name or
    ``None``. ``sample_aspect_ratio`` is the pixel shape (``Fraction(4, 3)`` for an
    anamorphic clip; None when square or unknown); ``pix_fmt`` the decoded pixel format
    (``yuv420p10le`` for 10-bit) and ``bit_depth`` its bits per component; ``color`` the
    stream's colour tags (:class:`ColorTags`).
    """

    width: int
    height: int
    fps: Fraction
    frames: int | None = None
    rotation: int = 0
    has_audio: bool = False
    codec: str = "rawvideo"
    duration: float | None = None
    audio_codec: str | None = None
    sample_aspect_ratio: Fraction | None = None
    pix_fmt: str | None = None
    bit_depth: int = 8
    color: "ColorTags | None" = None


@dataclass(frozen=True)
class ColorTags:
    """A video stream's colour description, as FFmpeg's enum values (0 or 2: unspecified).

    ``primaries`` (1 BT.709, 9 BT.2020, ...), ``transfer`` (1 BT.709, 16 PQ, 18 HLG, ...),
    ``matrix`` (1 BT.709, 5/6 BT.601, 9/10 BT.2020), ``full_range`` (JPEG range, else
    limited/"TV"). RGB frames are made with ``matrix`` and written back with it, so a clip's
    colours survive the round trip; ``primaries`` and ``transfer`` are passed through as tags
    (the pixel values are not transformed, so HDR stays HDR).
    """

    primaries: int = 2
    transfer: int = 2
    matrix: int = 2
    full_range: bool = False

    @property
    def specified(self) -> bool:
        return any(v not in (0, 2) for v in (self.primaries, self.transfer, self.matrix))


Source = str | Path | BinaryIO


def source_name(source: Source) -> str:
    """The name used in messages: the path, ``stdin`` for ``-``, or the file object's name."""
    if isinstance(source, Path):
        return str(source)
    if isinstance(source, str):
        return "stdin" if source == STDIO else source
    return str(getattr(source, "name", "<stream>"))


def reserve_temp_path(final: Path, *, suffix: str, folder: bool) -> Path:
    """Create and return a new hidden file/folder ``.<final name>.<random><suffix>`` beside ``final``.

    Unlike :mod:`tempfile` it keeps the user's umask permissions (mkstemp makes 0600
    files, which the final output would keep after the rename).
    """
    for _ in range(100):
        path = final.parent / f".{final.name}.{secrets.token_hex(4)}{suffix}"
        try:
            if folder:
                os.mkdir(path)
            else:
                with open(path, "xb"):
                    pass
            return path
        except FileExistsError:
            continue
        except OSError as exc:
            raise VideoError(f"{final}: cannot write in {final.parent} ({exc.strerror})") from exc
    raise VideoError(f"{final}: cannot create a temporary name in {final.parent}")


def _open_input(source: Source) -> "av.container.InputContainer":
    """Open ``source`` for demuxing, turning every failure into a one-line VideoError."""
    import av

    name = source_name(source)
    if isinstance(source, (str, Path)) and str(source) != STDIO:
        path = Path(source)
        if not path.exists():
            raise VideoError(f"{name}: no such file")
        if path.is_dir():
            raise VideoError(f"{name}: is a folder, not a video file")
        if path.stat().st_size == 0:
            raise VideoError(f"{name}: empty file (0 bytes)")
        target: str | BinaryIO = str(path)
    else:
        target = sys.stdin.buffer if source == STDIO else source  # type: ignore[assignment]
    try:
        container = av.open(target, mode="r")
    except av.FFmpegError as exc:
        # A text file, an image of unknown type and an MP4 cut before its index all end
        # here; ffmpeg cannot tell them apart, so the message names both causes.
        raise VideoError(f"{name}: not a video file, or truncated/corrupt beyond reading ({_why(exc)})") from exc
    if not container.streams.video:
        kinds = sorted({s.type for s in container.streams}) or ["nothing"]
        container.close()
        raise VideoError(f"{name}: not a video file (no video stream; it holds {', '.join(kinds)})")
    return container


def _seekable(source: Source) -> bool:
    """Whether ``source`` can seek (paths can; stdin and pipes usually cannot)."""
    if isinstance(source, (str, Path)):
        return str(source) != STDIO or sys.stdin.buffer.seekable()
    seekable = getattr(source, "seekable", None)
    return bool(seekable and seekable())


def _why(exc: BaseException) -> str:
    """FFmpeg's reason without the file name PyAV appends (keeps messages one short line)."""
    text = getattr(exc, "strerror", None) or str(exc)
    return " ".join(str(text).split())


def _stream_fps(stream: "av.video.stream.VideoStream") -> Fraction:
    """Exact frame rate: average rate, else the guessed/base rate, else 30."""
    for rate in (stream.average_rate, stream.guessed_rate, stream.base_rate):
        if rate is not None and rate > 0:
            return Fraction(rate)
    return DEFAULT_FPS


def median_frame_rate(path: str | Path) -> Fraction | None:
    """The frame rate of a file's typical frame: 1 / the typical gap between its video frames'
    timestamps (the mean of those within 10 % of the median; demuxed only, no decoding), or
    None if it has fewer than 2 frames or cannot be read.

    For constant-rate video it equals the declared rate. A variable-rate clip's *average* rate
    depends on the container (the same clip reads 25 fps in Matroska and 18.4 in MP4): the
    median does not, and it is the frame period the per-row timing assumes between neighbours.
    """
    import av

    try:
        with av.open(str(path)) as c:
            stream = c.streams.video[0]
            pts = sorted(float(p.pts * p.time_base) for p in c.demux(stream) if p.pts is not None and p.size)
    except (OSError, IndexError, av.FFmpegError):
        return None
    gaps = np.diff(np.asarray(pts))
    gaps = gaps[gaps > 0]
    if len(gaps) == 0:
        return None
    # The mean of the gaps near the median: Matroska stores milliseconds, so a 30 fps clip's
    # gaps read 33, 33, 34 ms, whose median alone would say 30.3 fps.
    typical = gaps[np.abs(gaps - np.median(gaps)) <= 0.1 * np.median(gaps)].mean()
    return Fraction(1.0 / float(typical)).limit_denominator(1001)


@dataclass(frozen=True)
class HDR10:
    """HDR10 static metadata of a stream, in the SMPTE ST 2086 / x265 notation.

    ``master_display``: ``G(x,y)B(x,y)R(x,y)WP(x,y)L(max,min)``, chromaticities in units of
    1/50000, luminance in 1/10000 cd/m^2 (None if absent); ``max_cll``: ``MaxCLL,MaxFALL`` in
    cd/m^2 (None if absent).
    """

    master_display: str | None
    max_cll: str | None


def hdr10_of(frame: "av.VideoFrame") -> HDR10 | None:
    """The mastering-display and content-light-level side data of a decoded frame, or None."""
    import struct

    try:
        data = {str(k).rsplit(".", 1)[-1]: bytes(frame.side_data[k]) for k in frame.side_data.keys()}
    except (AttributeError, TypeError, ValueError):
        return None
    master = cll = None
    raw = data.get("MASTERING_DISPLAY_METADATA")
    if raw is not None and len(raw) >= 88:
        # AVMasteringDisplayMetadata: display_primaries[3][2] (r, g, b), white_point[2],
        # min_luminance, max_luminance as AVRationals (num, den int32), has_primaries, has_luminance.
        v = struct.unpack("<22i", raw[:88])
        q = [v[i] / v[i + 1] if v[i + 1] else 0.0 for i in range(0, 20, 2)]
        if v[20] and v[21]:
            c = [round(x * 50000) for x in q[:8]]
            master = (
                f"G({c[2]},{c[3]})B({c[4]},{c[5]})R({c[0]},{c[1]})WP({c[6]},{c[7]})"
                f"L({round(q[9] * 10000)},{round(q[8] * 10000)})"
            )
    raw = data.get("CONTENT_LIGHT_LEVEL")
    if raw is not None and len(raw) >= 8:
        cll = "{},{}".format(*struct.unpack("<2I", raw[:8]))
    return HDR10(master, cll) if master or cll else None


def _normalise_rotation(degrees: float) -> int:
    """Counter-clockwise degrees in [-180, 180] (PyAV) -> nearest of 0, 90, 180, 270."""
    return int(round(degrees / 90.0)) % 4 * 90


def _info_from(container: "av.container.InputContainer", rotation: int) -> VideoInfo:
    """Build :class:`VideoInfo` from an open container and an already known rotation."""
    stream = container.streams.video[0]
    fps = _stream_fps(stream)
    duration = _video_duration(stream)
    if duration is None and container.duration is not None:
        duration = container.duration / 1_000_000  # AV_TIME_BASE is microseconds; may include audio
    frames = _declared_frames(stream, fps)
    if frames is None and duration:
        frames = round(duration * fps)
    audio = container.streams.audio
    cc = stream.codec_context
    sar = stream.sample_aspect_ratio or cc.sample_aspect_ratio
    sar = Fraction(sar) if sar and Fraction(sar) not in (0, 1) else None
    return VideoInfo(
        width=cc.width,
        height=cc.height,
        fps=fps,
        frames=frames,
        rotation=rotation,
        has_audio=bool(audio),
        codec=cc.name,
        duration=duration,
        audio_codec=audio[0].codec_context.name if audio else None,
        sample_aspect_ratio=sar,
        pix_fmt=cc.pix_fmt,
        bit_depth=_bit_depth(cc.pix_fmt),
        color=ColorTags(
            int(cc.color_primaries or 2), int(cc.color_trc or 2), int(cc.colorspace or 2), int(cc.color_range or 0) == 2
        ),
    )


def _bit_depth(pix_fmt: str | None) -> int:
    """Bits per component of a pixel format (8 when unknown)."""
    import av

    if not pix_fmt:
        return 8
    try:
        return max(c.bits for c in av.VideoFormat(pix_fmt).components)
    except (ValueError, AttributeError):
        return 8


def _video_duration(stream: "av.video.stream.VideoStream") -> float | None:
    """The video stream's own duration in seconds: its header field or Matroska's tag."""
    if stream.duration is not None and stream.time_base is not None:
        return float(stream.duration * stream.time_base)
    tag = stream.metadata.get("DURATION")  # ffmpeg's Matroska muxer: "HH:MM:SS.nnnnnnnnn"
    match = re.fullmatch(r"(\d+):(\d+):(\d+(?:\.\d*)?)", tag or "")
    if match is None:
        return None
    hours, minutes, seconds = match.groups()
    return int(hours) * 3600 + int(minutes) * 60 + float(seconds)


def _declared_frames(stream: "av.video.stream.VideoStream", fps: Fraction) -> int | None:
    """Frames the container promises for this stream: its count, else duration x fps."""
    if stream.frames:
        return stream.frames
    duration = _video_duration(stream)
    return round(duration * fps) if duration else None


def _legacy_rotate_tag(stream: "av.video.stream.VideoStream") -> int | None:
    """The old ``rotate`` metadata tag (clockwise degrees) as counter-clockwise degrees."""
    tag = stream.metadata.get("rotate")
    if tag is None:
        return None
    try:
        return _normalise_rotation(-float(tag))
    except ValueError:
        return None


def probe(path: str | Path) -> VideoInfo:
    """Read a video file's :class:`VideoInfo` (decodes the first frame for the rotation).

    Raises :class:`VideoError` for a missing path, a folder, a non-video file or a file
    with no decodable frame.
    """
    container = _open_input(path)
    try:
        stream = container.streams.video[0]
        rotation = _legacy_rotate_tag(stream)
        try:
            first = next(container.decode(stream), None)
        except av_errors() as exc:
            raise VideoError(f"{source_name(path)}: no decodable video frame ({_why(exc)})") from exc
        if first is None:
            raise VideoError(f"{source_name(path)}: the video stream holds no frame")
        if first.rotation:
            rotation = _normalise_rotation(first.rotation)
        return _info_from(container, rotation or 0)
    finally:
        container.close()


# FFmpeg's matrix (AVColorSpace) -> swscale's name for it; anything else converts as BT.601,
# swscale's default, which is also what players assume for untagged standard-definition video.
_MATRIX_NAMES = {1: "ITU709", 4: "FCC", 5: "ITU601", 6: "ITU601", 7: "SMPTE240M", 9: "BT2020", 10: "BT2020"}


def matrix_name(matrix: int) -> str | None:
    """swscale's name of an FFmpeg colour matrix, or None to use swscale's default (BT.601)."""
    return _MATRIX_NAMES.get(int(matrix))


def _to_rgb(frame: "av.VideoFrame") -> np.ndarray:
    """A decoded frame as HxWx3 uint8 RGB, converted with the frame's own matrix and range."""
    matrix = matrix_name(int(frame.colorspace or 2))
    full = int(frame.color_range or 0) == 2
    return frame.to_ndarray(format="rgb24", src_colorspace=matrix, src_color_range="JPEG" if full else "MPEG")


def av_errors() -> tuple[type[BaseException], ...]:
    """The exceptions PyAV raises for broken media (imported lazily)."""
    import av

    return (av.FFmpegError,)


class PacketFeed:
    """Thread-safe queue of the input's non-video packets (audio, subtitles, data), in demux order.

    The reader appends while it demuxes (possibly in its prefetch thread); the writer pops.
    ``streams`` are the input streams whose packets are queued (the writer copies their codec
    parameters, or re-encodes); ``video_start`` (seconds) is the input video's start time,
    which the writer subtracts so every track stays in sync with video written from t = 0.
    Memory stays small because the writer drains the queue on every frame.
    """

    def __init__(self, streams: list["av.stream.Stream"], video_start: Fraction) -> None:
        self.streams = streams
        self.video_start = video_start
        self._packets: collections.deque["av.Packet"] = collections.deque()
        self._lock = threading.Lock()

    @property
    def stream(self) -> "av.stream.Stream | None":
        """The first audio stream (or None)."""
        return next((s for s in self.streams if s.type == "audio"), None)

    def push(self, packet: "av.Packet") -> None:
        """Queue one demuxed packet (called by the reader)."""
        with self._lock:
            self._packets.append(packet)

    def pop_until(self, seconds: float | None) -> list["av.Packet"]:
        """Remove and return the queued packets whose start time < ``seconds`` (all if None)."""
        out: list["av.Packet"] = []
        with self._lock:
            while self._packets:
                packet = self._packets[0]
                if seconds is not None and packet.pts is not None and packet.time_base is not None:
                    if float(packet.pts * packet.time_base - self.video_start) >= seconds:
                        break
                out.append(self._packets.popleft())
        return out


class FrameClock:
    """Presentation times of the decoded frames, in order: the reader pushes, the writer pops.

    ``time_base`` is the input stream's (e.g. 1/90000 for MP4, 1/1000 for Matroska); times are
    integers in it. Output frame i takes input frame i's time, so variable frame rates survive.
    """

    def __init__(self, time_base: Fraction) -> None:
        self.time_base = time_base
        self._times: collections.deque[int] = collections.deque()
        self._lock = threading.Lock()

    def push(self, pts: int) -> None:
        with self._lock:
            self._times.append(pts)

    def pop(self) -> int | None:
        """The next frame's time, or None when the reader has not decoded it (or none is known)."""
        with self._lock:
            return self._times.popleft() if self._times else None


class VideoReader:
    """Iterate a video's frames as HxWx3 uint8 RGB arrays, in sensor orientation.

    ``source`` is a path, ``'-'`` for ``sys.stdin.buffer``, or a readable binary file
    object (seekable or not; an MP4 whose index sits at the end may not be readable from
    a pipe). ``threads=True`` decodes in a background thread a few frames ahead and lets
    the codec use its own threads; ``threads=False`` keeps everything in the caller's
    thread with one codec thread (for timing or debugging). ``audio=True`` queues the
    input's audio, subtitle and data packets in ``reader.packets`` for a writer built with
    ``streams_from=reader``, which drains them; pass ``audio=False`` when no writer will (e.g.
    video -> images), or the queue keeps the whole compressed audio track (about 1 MB a
    minute). ``reader.clock`` holds the decoded frames' presentation times for the writer.

    Usage::

        with VideoReader("in.mp4") as reader:
            for frame in reader:        # np.ndarray [H, W, 3] uint8 RGB
                ...

    Attributes: ``info`` (:class:`VideoInfo`; the rotation comes from the first frame),
    ``frames_read`` (frames yielded so far), ``packets`` (:class:`PacketFeed` or None),
    ``clock`` (:class:`FrameClock`), ``metadata`` (the container's tags: creation time,
    location, ...), ``video_metadata`` (the video stream's tags), ``name`` (for messages).

    Iteration ends normally at the end of the stream. Packets that fail to decode are
    skipped, as the ffmpeg CLI does; if reading the container fails, or the stream ends
    clearly before its declared end (more than max(2, 1%) frames short of a declared frame
    count, or, in containers that declare only a duration, more than max(2 frames, 1%) short
    of it in time, so a variable frame rate is no error), iteration raises
    :class:`TruncatedVideoError` (with ``frames_read``) after yielding every good frame. Only
    one iteration per reader. Opening raises :class:`VideoError` for a missing path, a
    non-video file, an MP4 piped with its index at the end, or a stream whose first frame
    does not decode.
    """

    def __init__(self, source: Source, *, threads: bool = True, audio: bool = True) -> None:
        self.name = source_name(source)
        self.threads = threads
        self.frames_read = 0
        self._container = _open_input(source)
        self._stream = self._container.streams.video[0]
        if threads:
            self._stream.codec_context.thread_type = "AUTO"
        else:
            self._stream.codec_context.thread_count = 1
        self._iterated = False
        self._source: Generator[np.ndarray, None, None] | None = None
        self._first: np.ndarray | None = None
        self._first_rotation = 0  # set by _decode from the first frame's display matrix
        self.hdr10: HDR10 | None = None  # set by _decode from the first frame's side data
        others = [s for s in self._container.streams if s.type in ("audio", "subtitle", "data")]
        self.packets: PacketFeed | None = None
        start = self._stream.start_time
        video_start = Fraction(start * self._stream.time_base) if start is not None else Fraction(0)
        if audio and others:
            self.packets = PacketFeed(others, video_start)
        self.clock = FrameClock(Fraction(self._stream.time_base or Fraction(1, 90000)))
        self.metadata = dict(self._container.metadata)
        self.video_metadata = dict(self._stream.metadata)
        self._frames = self._decode()
        rotation = _legacy_rotate_tag(self._stream) or 0
        # Decode the first frame now: it carries the display matrix, and a file with no
        # decodable frame should fail at open, not halfway through a pipeline.
        try:
            self._first = next(self._frames)
        except (StopIteration, TruncatedVideoError) as exc:
            pipe_mp4 = not _seekable(source) and "mp4" in self._container.format.name
            self.close()
            if pipe_mp4:
                raise VideoError(
                    f"{self.name}: cannot read this MP4/MOV from a pipe (its index is at the end "
                    f"of the file); pass the file path, or remux it with -movflags +faststart"
                ) from None
            raise VideoError(f"{self.name}: no decodable video frame; the file is truncated or corrupt") from (
                exc if isinstance(exc, TruncatedVideoError) else None
            )
        if self._first_rotation:
            rotation = _normalise_rotation(self._first_rotation)
        self.info = _info_from(self._container, rotation)

    def _decode(self) -> Generator[np.ndarray, None, None]:
        """Demux video (+ audio packets into the feed) and decode; see class docstring.

        Like the ffmpeg CLI, a packet that fails to decode is skipped (the decoder
        conceals the damage in later frames); a failure to *read* the container ends the
        stream. Either way, ending clearly short of the declared frame count raises
        :class:`TruncatedVideoError` once the good frames are out.
        """
        import av

        streams = [self._stream] + (list(self.packets.streams) if self.packets else [])
        packets = self._container.demux(streams)
        decoded = 0
        last_end: float | None = None  # end time (s) of the latest decoded frame
        error: av.FFmpegError | None = None
        try:
            while True:
                try:
                    packet = next(packets)
                except StopIteration:
                    break
                except av.FFmpegError as exc:
                    error = error or exc
                    break
                if packet.stream.type != "video":
                    if packet.dts is not None and self.packets is not None:  # skip flush packets
                        self.packets.push(packet)
                    continue
                try:
                    frames = packet.decode()  # the final empty packet flushes the decoder
                except av.FFmpegError as exc:
                    error = error or exc
                    continue
                for frame in frames:
                    if decoded == 0:
                        self._first_rotation = frame.rotation
                        self.hdr10 = hdr10_of(frame)
                    decoded += 1
                    pts = frame.pts if frame.pts is not None else frame.dts
                    if pts is not None:
                        self.clock.push(int(pts))
                        last_end = float((pts - (self._stream.start_time or 0)) * self.clock.time_base)
                    yield _to_rgb(frame)
        finally:
            packets.close()
        # Slack for edit lists / rounding: a cut file misses far more than 1% of its frames.
        fps = _stream_fps(self._stream)
        if self._stream.frames:
            declared = int(self._stream.frames)
            short = decoded + max(2, declared // 100) < declared
        else:
            # Only a duration is declared (Matroska, WebM): compare times, not counts, since
            # duration x average rate overcounts a variable-frame-rate clip.
            duration = _video_duration(self._stream) or (self._container.duration or 0) / 1_000_000
            declared = round(duration * fps) if duration else 0
            reached = (last_end or 0.0) + 1.0 / float(fps)
            short = bool(duration) and duration - reached > max(2.0 / float(fps), 0.01 * duration)
        if short or (error is not None and not declared):
            why = _why(error) if error is not None else "the stream ends early"
            raise TruncatedVideoError(self._truncated_message(decoded, why), decoded)

    def _truncated_message(self, decoded: int, why: str) -> str:
        declared = _declared_frames(self._stream, _stream_fps(self._stream)) or 0
        of = f" of about {declared}" if declared else ""
        return f"{self.name}: readable up to frame {decoded}{of}; the file is truncated or corrupt after it ({why})"

    def _frames_with_first(self) -> Generator[np.ndarray, None, None]:
        first, self._first = self._first, None
        if first is not None:
            yield first
        yield from self._frames

    def __iter__(self) -> Iterator[np.ndarray]:
        """Yield frames (np.ndarray [H, W, 3] uint8 RGB); see the class docstring."""
        if self._iterated:
            raise VideoError(f"{self.name}: a VideoReader can be iterated only once")
        self._iterated = True
        frames = self._frames_with_first()
        self._source = prefetch(frames, depth=4) if self.threads else frames
        for frame in self._source:
            self.frames_read += 1
            yield frame

    def close(self) -> None:
        """Close the input (idempotent). Frames already yielded stay valid."""
        # Stop the prefetch thread first: a generator cannot be closed while another
        # thread is running it.
        if self._source is not None:
            self._source.close()
        self._frames.close()
        self._container.close()

    def __enter__(self) -> "VideoReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
