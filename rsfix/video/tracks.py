"""Every audio, subtitle and data track of an input, into the output (``ffmpeg -map 0`` semantics).

Each input track gets one plan, chosen when the writer opens:

- **copy** the packets unchanged when the output container can hold the codec (the usual case:
  AAC into MP4/MOV/MKV, any subtitle into its own family of containers), keeping the track's
  language, title and other tags;
- **re-encode** audio the container cannot hold (to AAC, or Opus/Vorbis for WebM/Ogg);
- **convert** text subtitles between MP4's ``mov_text`` and Matroska's ``subrip`` (the text is
  kept, styling is not): both carry UTF-8 text, ``mov_text`` behind a 2-byte length;
- **drop**, with a note, what the container cannot hold at all (bitmap subtitles in MP4, data
  tracks other than a timecode or GoPro telemetry). A QuickTime timecode track (``tmcd``) is not copied
  as packets: the video stream's ``timecode`` tag carries it, and the MP4/MOV muxer writes the
  track again from it.

Timing: packet times are shifted by the input video's start time, so every track stays in sync
with video written from t = 0.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import av
    import av.container

    from rsfix.video.reader import PacketFeed

# Audio codec to re-encode to when the output container cannot hold the input's codec.
FALLBACK_AUDIO = {"webm": "libopus", "ogg": "libvorbis"}
DEFAULT_FALLBACK_AUDIO = "aac"
# Text subtitle codec of each container family when the input's cannot go in.
TEXT_SUBTITLES = {"mp4": "mov_text", "mov": "mov_text", "ipod": "mov_text", "matroska": "subrip", "webm": "webvtt"}
TEXT_CODECS = frozenset({"mov_text", "subrip", "srt", "webvtt", "text"})
# The handler name of GoPro's GPMF telemetry track (gpmd), which MP4/MOV carry as packets.
GOPRO_HANDLER = "GoPro MET"
# Tags the muxers write themselves; copying them would state something false.
OWN_TAGS = frozenset({"encoder", "duration", "major_brand", "minor_version", "compatible_brands", "handler_name"})


def copy_tags(src: dict[str, str], dst: Any) -> None:
    """Copy a stream's or container's tags into ``dst.metadata`` (language, title, creation time, ...).

    MP4's demuxer reads a track title as ``name`` while every muxer writes ``title``: it is
    copied as ``title``.
    """
    for key, value in src.items():
        if key.lower() not in OWN_TAGS:
            dst.metadata["title" if key == "name" and "title" not in src else key] = value


def _format(container: "av.container.OutputContainer") -> str:
    return container.format.name.split(",")[0]


class _Track:
    """One output track fed from one input track."""

    def __init__(self, out: "av.stream.Stream", shift: Fraction, convert: Any = None, encoder: bool = False) -> None:
        self.out, self.shift, self.convert, self.encoder = out, shift, convert, encoder

    def packets(self, packet: "av.Packet") -> list["av.Packet"]:
        """The output packets for one input packet (time-shifted; re-encoded or converted if planned)."""
        import av

        if self.encoder:
            try:
                frames = packet.decode()
            except av.FFmpegError:
                return []  # a damaged audio packet: skip it rather than lose the video
            out: list[av.Packet] = []
            for frame in frames:
                frame.pts = None  # let the encoder number samples continuously from 0
                out.extend(self.out.encode(frame))
            return out
        offset = round(self.shift / packet.time_base)
        if self.convert is not None:
            new = av.Packet(self.convert(bytes(packet)))
            new.pts, new.dts, new.duration, new.time_base = packet.pts, packet.dts, packet.duration, packet.time_base
            packet = new
        packet.pts -= offset
        if packet.dts is not None:
            packet.dts -= offset
        packet.stream = self.out
        return [packet]

    def flush(self) -> list["av.Packet"]:
        return list(self.out.encode(None)) if self.encoder else []


def mov_text_to_text(data: bytes) -> bytes:
    """An MP4 ``mov_text`` sample -> its UTF-8 text (a 2-byte length, the text, then style boxes)."""
    n = int.from_bytes(data[:2], "big") if len(data) >= 2 else 0
    return data[2 : 2 + n]


def text_to_mov_text(data: bytes) -> bytes:
    """UTF-8 subtitle text -> an MP4 ``mov_text`` sample."""
    return len(data).to_bytes(2, "big") + data


class TrackCopier:
    """Plans and writes every non-video track of ``feed`` into ``container`` (see the module doc).

    ``notes`` receives one user-facing line per re-encoded, converted or dropped track.
    """

    def __init__(self, container: "av.container.OutputContainer", feed: "PacketFeed", notes: list[str]) -> None:
        self.container, self.feed, self.notes = container, feed, notes
        self._edit_lists = _format(container) in ("mp4", "mov", "ipod", "ismv")
        self.tracks: dict[int, _Track] = {}
        for stream in feed.streams:
            track = self._plan(stream)
            if track is not None:
                copy_tags(dict(stream.metadata), track.out)
                self.tracks[stream.index] = track

    def _describe(self, stream: "av.stream.Stream") -> str:
        lang = stream.metadata.get("language")
        name = (
            stream.codec_context.name
            if stream.codec_context is not None
            else stream.metadata.get("handler_name", "data")
        )
        return f"{stream.type} track {stream.index} ({name}{', ' + lang if lang and lang != 'und' else ''})"

    def _plan(self, stream: "av.stream.Stream") -> _Track | None:
        fmt = _format(self.container)
        shift = self.feed.video_start
        supported = self.container.supported_codecs
        codec = stream.codec_context.name if stream.codec_context is not None else None
        if stream.type == "data":
            # PyAV shows no codec tag for data tracks; their tags tell them apart.
            if "timecode" in stream.metadata:
                return None  # a tmcd track: carried by the video stream's "timecode" tag
            if fmt in ("mp4", "mov") and GOPRO_HANDLER in stream.metadata.get("handler_name", ""):
                return _Track(self.container.add_stream_from_template(stream), shift)
            self.notes.append(f"dropped {self._describe(stream)}: the {fmt} container cannot hold it")
            return None
        if codec in supported:
            return _Track(self.container.add_stream_from_template(stream), shift)
        if stream.type == "audio":
            return self._reencode_audio(stream, fmt, shift)
        if stream.type == "subtitle" and codec in TEXT_CODECS | {"ass", "ssa"} and fmt in TEXT_SUBTITLES:
            return self._convert_text(stream, codec, TEXT_SUBTITLES[fmt], shift)
        self.notes.append(f"dropped {self._describe(stream)}: the {fmt} container cannot hold it")
        return None

    def _reencode_audio(self, stream: "av.stream.Stream", fmt: str, shift: Fraction) -> _Track:
        fallback = FALLBACK_AUDIO.get(fmt, DEFAULT_FALLBACK_AUDIO)
        src = stream.codec_context
        rate = src.sample_rate or 48000
        if fallback == "libopus" and rate not in (8000, 12000, 16000, 24000, 48000):
            rate = 48000
        out = self.container.add_stream(fallback, rate=rate)
        out.codec_context.layout = src.layout
        self.notes.append(f"{self._describe(stream)} re-encoded to {fallback} ({fmt} cannot hold {src.name})")
        return _Track(out, shift, encoder=True)

    def _convert_text(self, stream: "av.stream.Stream", codec: str, target: str, shift: Fraction) -> _Track | None:
        if target not in self.container.supported_codecs or codec in ("ass", "ssa"):
            self.notes.append(
                f"dropped {self._describe(stream)}: the {_format(self.container)} container cannot hold it"
            )
            return None
        out = self.container.add_stream(target)
        # Text subtitle encoders need an ASS header to open; the packets are converted here, not encoded.
        header = stream.codec_context.subtitle_header or _MINIMAL_ASS_HEADER
        out.codec_context.subtitle_header = header
        convert = mov_text_to_text if codec == "mov_text" else (text_to_mov_text if target == "mov_text" else None)
        self.notes.append(f"{self._describe(stream)} converted to {target} (the text is kept, its styling is not)")
        return _Track(out, shift, convert=convert)

    def write_until(self, seconds: float | None, mux: Any) -> None:
        """Mux the queued packets that start before ``seconds`` of output time (all if None)."""
        for packet in self.feed.pop_until(seconds):
            track = self.tracks.get(packet.stream.index)
            if track is None or packet.pts is None or packet.time_base is None:
                continue
            start = packet.pts * packet.time_base - self.feed.video_start
            end = start + (packet.duration or 0) * packet.time_base
            if end <= 0 and not (self._edit_lists and not track.encoder and track.convert is None):
                # Wholly before the first video frame (e.g. AAC's priming packet at -23 ms):
                # Matroska would shift every track to fit it at 0, so it is left out there. MP4
                # and MOV keep a copied one with its negative time (an edit list, as ffmpeg -c
                # copy writes): the decoder needs it to decode the first samples right.
                continue
            mux(track.packets(packet))

    def flush(self, mux: Any) -> None:
        """Flush re-encoders at the end."""
        for track in self.tracks.values():
            mux(track.flush())


_MINIMAL_ASS_HEADER = (
    b"[Script Info]\r\nScriptType: v4.00+\r\nPlayResX: 384\r\nPlayResY: 288\r\n\r\n[V4+ Styles]\r\n"
    b"Format: Name, Fontname, Fontsize, PrimaryColour, SecondaryColour, OutlineColour, BackColour, Bold, Italic, "
    b"Underline, StrikeOut, ScaleX, ScaleY, Spacing, Angle, BorderStyle, Outline, Shadow, Alignment, MarginL, "
    b"MarginR, MarginV, Encoding\r\nStyle: Default,Arial,16,&Hffffff,&Hffffff,&H0,&H0,0,0,0,0,100,100,0,0,1,1,0,2,"
    b"10,10,10,0\r\n\r\n[Events]\r\nFormat: Layer, Start, End, Style, Name, MarginL, MarginR, MarginV, Effect, Text\r\n"
)
