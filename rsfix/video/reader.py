"""Decode videos (files, file objects, stdin) into HxWx3 uint8 RGB frames with PyAV.

Frames come out in *sensor* orientation: PyAV never applies the display matrix to decoded
frames (the PyAV equivalent of ffmpeg ``-noautorotate``), which is what rolling-shutter
correction needs because the shutter sweeps the sensor rows, not the displayed rows. The
rotation is reported in :attr:`VideoInfo.rotation` so the writer can store it back.

Audio is never decoded here: the reader demuxes the audio stream alongside the video and
queues its *packets* (compressed, a few kB per second) in an :class:`AudioFeed`, which a
:class:`rsfix.video.writer.VideoWriter` built with ``audio_from=reader`` drains as it
writes. This works for stdin too, where the input cannot be opened a second time.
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
    ``None``.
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
        target: str | BinaryIO = str(path)
    else:
        target = sys.stdin.buffer if source == STDIO else source  # type: ignore[assignment]
    try:
        container = av.open(target, mode="r")
    except av.FFmpegError as exc:
        # A text file, an image of unknown type and an MP4 cut before its index all end
        # here; ffmpeg cannot tell them apart, so the message names both causes.
        raise VideoError(
            f"{name}: not a video file, or truncated/corrupt beyond reading ({_why(exc)})"
        ) from exc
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
    return VideoInfo(
        width=stream.codec_context.width,
        height=stream.codec_context.height,
        fps=fps,
        frames=frames,
        rotation=rotation,
        has_audio=bool(audio),
        codec=stream.codec_context.name,
        duration=duration,
        audio_codec=audio[0].codec_context.name if audio else None,
    )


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


def av_errors() -> tuple[type[BaseException], ...]:
    """The exceptions PyAV raises for broken media (imported lazily)."""
    import av

    return (av.FFmpegError,)


class AudioFeed:
    """Thread-safe queue of the input's compressed audio packets, in demux order.

    The reader appends while it demuxes (possibly in its prefetch thread); the writer pops.
    ``stream`` is the input audio stream (the writer copies its codec parameters or
    decodes its packets with it); ``video_start`` (seconds) is the input video's start
    time, which the writer subtracts so audio stays in sync with video written from t=0.
    Memory stays small because the writer drains the queue on every frame.
    """

    def __init__(self, stream: "av.audio.stream.AudioStream", video_start: Fraction) -> None:
        self.stream = stream
        self.video_start = video_start
        self._packets: collections.deque["av.Packet"] = collections.deque()
        self._lock = threading.Lock()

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


class VideoReader:
    """Iterate a video's frames as HxWx3 uint8 RGB arrays, in sensor orientation.

    ``source`` is a path, ``'-'`` for ``sys.stdin.buffer``, or a readable binary file
    object (seekable or not; an MP4 whose index sits at the end may not be readable from
    a pipe). ``threads=True`` decodes in a background thread a few frames ahead and lets
    the codec use its own threads; ``threads=False`` keeps everything in the caller's
    thread with one codec thread (for timing or debugging). ``audio=True`` queues the
    input's audio packets in ``reader.audio`` for a writer built with ``audio_from=reader``,
    which drains them; pass ``audio=False`` when no writer will (e.g. video -> images),
    or the queue keeps the whole compressed audio track (about 1 MB a minute).

    Usage::

        with VideoReader("in.mp4") as reader:
            for frame in reader:        # np.ndarray [H, W, 3] uint8 RGB
                ...

    Attributes: ``info`` (:class:`VideoInfo`; the rotation comes from the first frame),
    ``frames_read`` (frames yielded so far), ``audio`` (:class:`AudioFeed` or None),
    ``name`` (for messages).

    Iteration ends normally at the end of the stream. Packets that fail to decode are
    skipped, as the ffmpeg CLI does; if reading the container fails, or the stream ends
    clearly (more than max(2, 1%) frames) before the container's declared frame count,
    iteration raises :class:`TruncatedVideoError` (with ``frames_read``) after yielding
    every good frame. Only one iteration per reader. Opening raises :class:`VideoError`
    for a missing path, a non-video file, an MP4 piped with its index at the end, or a
    stream whose first frame does not decode.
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
        audio_streams = self._container.streams.audio
        self.audio: AudioFeed | None = None
        if audio and audio_streams:
            start = self._stream.start_time
            video_start = Fraction(start * self._stream.time_base) if start is not None else Fraction(0)
            self.audio = AudioFeed(audio_streams[0], video_start)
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

        streams = [self._stream] + ([self.audio.stream] if self.audio else [])
        packets = self._container.demux(streams)
        decoded = 0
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
                if packet.stream.type == "audio":
                    if packet.dts is not None and self.audio is not None:  # skip flush packets
                        self.audio.push(packet)
                    continue
                try:
                    frames = packet.decode()  # the final empty packet flushes the decoder
                except av.FFmpegError as exc:
                    error = error or exc
                    continue
                for frame in frames:
                    if decoded == 0:
                        self._first_rotation = frame.rotation
                    decoded += 1
                    yield frame.to_ndarray(format="rgb24")
        finally:
            packets.close()
        # Slack for edit lists / rounding: a cut file misses far more than 1% of its frames.
        declared = _declared_frames(self._stream, _stream_fps(self._stream)) or 0
        short = declared and decoded + max(2, declared // 100) < declared
        if short or (error is not None and not declared):
            why = _why(error) if error is not None else "the stream ends early"
            raise TruncatedVideoError(self._truncated_message(decoded, why), decoded)

    def _truncated_message(self, decoded: int, why: str) -> str:
        declared = _declared_frames(self._stream, _stream_fps(self._stream)) or 0
        of = f" of {declared}" if declared else ""
        return (
            f"{self.name}: readable up to frame {decoded}{of}; "
            f"the file is truncated or corrupt after it ({why})"
        )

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
