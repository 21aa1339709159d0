"""What phones and cameras put in a file survives rsfix: variable frame rate, every audio and
subtitle track with its tags, timecode, creation time and location, pixel aspect ratio, colour
tags and bit depth. Media are made with the bundled ffmpeg; ``--readout 0`` passes frames
through unchanged, so colours can be compared with the input's."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest
from media import make_clip, run_ffmpeg
from typer.testing import CliRunner

from rsfix.cli.main import app

runner = CliRunner()


def correct(src: Path, dst: Path, *extra: str) -> dict:
    # A fixed readout: these clips are about tracks and tags, not about estimating it.
    readout = [] if "--readout" in extra else ["--readout", "1"]
    r = runner.invoke(app, ["correct", str(src), "-o", str(dst), "--method", "flow", "--json", *readout, *extra])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def video_times(path: Path) -> list[float]:
    with av.open(str(path)) as c:
        v = c.streams.video[0]
        return [float(f.pts * v.time_base) for f in c.decode(video=0)]


def streams(path: Path) -> list[tuple[str, str, dict[str, str]]]:
    with av.open(str(path)) as c:
        return [(s.type, s.codec_context.name if s.codec_context else "", dict(s.metadata)) for s in c.streams]


@pytest.fixture(scope="module")
def vfr(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """36 frames 0.04 s apart for the first 20, then 0.08 s apart (the last at 2.0 s), with 1.92 s of audio."""
    d = tmp_path_factory.mktemp("vfr")
    setpts = "setpts='if(lt(N,20),N*0.04,0.8+(N-20)*0.08)/TB'"
    out = {}
    for ext in ("mkv", "mp4"):
        out[ext] = d / f"vfr.{ext}"
        run_ffmpeg(
            [
                "-f",
                "lavfi",
                "-i",
                "testsrc=size=96x64:rate=25",
                "-f",
                "lavfi",
                "-i",
                "sine=duration=1.92",
                "-frames:v",
                "36",
                "-vf",
                setpts,
                "-fps_mode",
                "vfr",
                "-c:v",
                "libx264",
                "-c:a",
                "aac",
                str(out[ext]),
            ]
        )
    return out


@pytest.mark.parametrize("ext", ["mkv", "mp4"])
@pytest.mark.parametrize("out_ext", ["mkv", "mp4"])
def test_variable_frame_rate_keeps_every_frame_time(
    vfr: dict[str, Path], tmp_path: Path, ext: str, out_ext: str
) -> None:
    src = vfr[ext]
    summary = correct(src, tmp_path / f"o.{out_ext}")
    assert summary["frames"] == 36 and not any("truncated" in n for n in summary["notes"])
    times_in, times_out = video_times(src), video_times(tmp_path / f"o.{out_ext}")
    assert len(times_in) == len(times_out) == 36
    assert max(abs(a - b) for a, b in zip(times_in, times_out)) < 0.001
    assert times_out[-1] == pytest.approx(2.0, abs=0.001)
    with av.open(str(tmp_path / f"o.{out_ext}")) as c:  # the audio still lasts as long as the video
        a = c.streams.audio[0]
        audio_end = max(float((p.pts + p.duration) * a.time_base) for p in c.demux(a) if p.pts is not None)
    assert audio_end == pytest.approx(1.92, abs=0.08)


@pytest.fixture(scope="module")
def tracks(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """MP4 with two audio tracks (eng; fra titled Commentary), a German mov_text subtitle, a
    timecode, creation time, location and a 4:3 sample aspect ratio."""
    d = tmp_path_factory.mktemp("tracks")
    srt = d / "s.srt"
    srt.write_text("1\n00:00:00,000 --> 00:00:00,500\nHallo\n\n2\n00:00:00,600 --> 00:00:00,900\nWelt\n")
    out = d / "tracks.mp4"
    run_ffmpeg(
        [
            "-f",
            "lavfi",
            "-i",
            "testsrc=size=96x64:rate=25",
            "-f",
            "lavfi",
            "-i",
            "sine=frequency=440:duration=1",
            "-f",
            "lavfi",
            "-i",
            "sine=frequency=660:duration=1",
            "-i",
            str(srt),
            "-frames:v",
            "25",
            "-map",
            "0:v",
            "-map",
            "1:a",
            "-map",
            "2:a",
            "-map",
            "3:s",
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",  # as phones write it (testsrc alone gives 4:4:4, which the output would note)
            "-vf",
            "setsar=4/3",
            "-c:a",
            "aac",
            "-c:s",
            "mov_text",
            "-metadata:s:a:0",
            "language=eng",
            "-metadata:s:a:1",
            "language=fra",
            "-metadata:s:a:1",
            "title=Commentary",
            "-metadata:s:s:0",
            "language=deu",
            "-metadata",
            "creation_time=2024-05-01T10:00:00Z",
            "-metadata",
            "location=+48.8584+002.2945/",
            "-timecode",
            "01:00:00:00",
            str(out),
        ]
    )
    return out


def test_every_track_and_tag_survives_into_mp4(tracks: Path, tmp_path: Path) -> None:
    out = tmp_path / "o.mp4"
    summary = correct(tracks, out)
    assert summary["notes"] == []  # nothing re-encoded, converted or dropped
    got = streams(out)
    audio = [m for t, _, m in got if t == "audio"]
    assert [m.get("language") for m in audio] == ["eng", "fra"]
    assert (audio[1].get("title") or audio[1].get("name")) == "Commentary"
    assert [c for t, c, _ in got if t == "subtitle"] == ["mov_text"]
    assert [m.get("language") for t, _, m in got if t == "subtitle"] == ["deu"]
    with av.open(str(out)) as c:
        assert c.metadata.get("location") == "+48.8584+002.2945/"
        assert c.metadata.get("creation_time", "").startswith("2024-05-01T10:00:00")
        assert c.streams.video[0].metadata.get("timecode") == "01:00:00:00"
        assert c.streams.video[0].sample_aspect_ratio == Fraction(4, 3)
        text = [bytes(p) for p in c.demux(c.streams.subtitles[0]) if p.size]
    assert text and b"Hallo" in text[0]


def test_matroska_gets_the_tracks_with_the_subtitle_converted(tracks: Path, tmp_path: Path) -> None:
    out = tmp_path / "o.mkv"
    summary = correct(tracks, out)
    assert len(summary["notes"]) == 1 and "converted to subrip" in summary["notes"][0]
    got = streams(out)
    assert [c for t, c, _ in got if t == "audio"] == ["aac", "aac"]
    subs = [(c, m) for t, c, m in got if t == "subtitle"]
    assert subs[0][0] in ("subrip", "srt") and subs[0][1].get("language") == "deu"
    with av.open(str(out)) as c:
        text = [bytes(p) for p in c.demux(c.streams.subtitles[0]) if p.size]
        assert c.streams.video[0].sample_aspect_ratio == Fraction(4, 3)
    assert text[:2] == [b"Hallo", b"Welt"]


def _colour_errors(src: Path, out: Path) -> tuple[float, float]:
    """Mean absolute RGB difference (8-bit levels) between the first frames of ``src`` and ``out``
    as rsfix decodes them, and the same if ``out`` were decoded as untagged BT.709 video: a
    right round trip is far closer than a wrong matrix or range."""
    from rsfix.video import VideoReader

    with VideoReader(src) as r:
        x = next(iter(r)).astype(float)
    with VideoReader(out) as r:
        y = next(iter(r)).astype(float)
    with av.open(str(out)) as c:
        frame = next(c.decode(video=0))
        wrong = frame.to_ndarray(format="rgb24", src_colorspace="ITU709", src_color_range="MPEG").astype(float)
    return float(np.abs(x - y).mean()), float(np.abs(x - wrong).mean())


def test_ten_bit_hdr_comes_out_ten_bit_hevc_with_its_colour_tags(tmp_path: Path) -> None:
    src = tmp_path / "hdr.mkv"
    run_ffmpeg(
        [
            "-f",
            "lavfi",
            "-i",
            "smptebars=size=256x192:rate=25",
            "-frames:v",
            "3",
            "-c:v",
            "libx265",
            "-x265-params",
            "log-level=error:colorprim=bt2020:transfer=smpte2084:colormatrix=bt2020nc",
            "-pix_fmt",
            "yuv420p10le",
            "-color_primaries",
            "bt2020",
            "-color_trc",
            "smpte2084",
            "-colorspace",
            "bt2020nc",
            str(src),
        ]
    )
    out = tmp_path / "o.mp4"
    summary = correct(src, out, "--readout", "0")
    assert summary["notes"] == []
    with av.open(str(out)) as c:
        cc = c.streams.video[0].codec_context
        assert cc.name == "hevc" and cc.pix_fmt == "yuv420p10le"
        assert cc.codec_tag == "hvc1"  # what Apple's players need (the muxer's default is hev1)
        assert (int(cc.color_primaries), int(cc.color_trc), int(cc.colorspace)) == (9, 16, 9)
    # Converted back with the same BT.2020 matrix: the colours are the input's.
    right, wrong = _colour_errors(src, out)
    assert right < 0.7 * wrong, (right, wrong)
    # An explicit 8-bit encoder is obeyed, and the note says what was lost.
    summary = correct(src, tmp_path / "o8.mp4", "--readout", "0", "--codec", "libx264")
    assert any("written as 8-bit" in n for n in summary["notes"])


def test_full_range_bt601_input_keeps_its_colours(tmp_path: Path) -> None:
    src = tmp_path / "jpeg.mp4"
    run_ffmpeg(
        [
            "-f",
            "lavfi",
            "-i",
            "smptebars=size=256x192:rate=25",
            "-frames:v",
            "3",
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuvj420p",
            "-colorspace",
            "bt470bg",
            "-color_range",
            "pc",
            str(src),
        ]
    )
    out = tmp_path / "o.mp4"
    correct(src, out, "--readout", "0")
    with av.open(str(out)) as c:
        cc = c.streams.video[0].codec_context
        assert int(cc.colorspace) == 5 and int(cc.color_range) == 2
    right, wrong = _colour_errors(src, out)
    assert right < 0.3 * wrong, (right, wrong)


def test_phone_make_and_model_survive_into_mov_and_mp4(tmp_path: Path) -> None:
    from rsfix.video.camera import read_camera_mode

    src = tmp_path / "phone.mov"
    make_clip(
        src,
        extra=[
            "-movflags",
            "use_metadata_tags",
            "-metadata",
            "com.apple.quicktime.make=Apple",
            "-metadata",
            "com.apple.quicktime.model=iPhone 12",
        ],
    )
    assert read_camera_mode(str(src)).model == "iPhone 12"
    for name in ("o.mov", "o.mp4"):
        correct(src, tmp_path / name, "--readout", "0")
        mode = read_camera_mode(str(tmp_path / name))
        assert (mode.make, mode.model) == ("Apple", "iPhone 12"), name


def test_an_empty_file_says_so(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from rsfix.cli.main import app

    (tmp_path / "empty.mp4").write_bytes(b"")
    r = CliRunner().invoke(app, ["correct", str(tmp_path / "empty.mp4"), "-o", str(tmp_path / "o.mp4")])
    assert r.exit_code == 1 and "empty file" in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_webm_output_takes_a_codec_webm_can_hold(tmp_path: Path) -> None:
    src = make_clip(tmp_path / "in.mp4", audio=True)
    summary = correct(src, tmp_path / "o.webm")
    with av.open(str(tmp_path / "o.webm")) as c:
        assert c.streams.video[0].codec_context.name == "vp9"
        assert c.streams.audio[0].codec_context.name == "opus"
    assert not any("libx265" in n for n in summary["notes"])
    deep = make_clip(
        tmp_path / "deep.mkv", codec="libx265", pix_fmt="yuv420p10le", extra=["-x265-params", "log-level=error"]
    )
    correct(deep, tmp_path / "deep.webm")
    with av.open(str(tmp_path / "deep.webm")) as c:
        cc = c.streams.video[0].codec_context
        assert cc.codec.id == av.Codec("libsvtav1", "w").id and cc.pix_fmt == "yuv420p10le"  # AV1, whatever decodes it


def test_422_stays_422_where_the_encoder_can_and_a_note_says_when_not(tmp_path: Path) -> None:
    prores = make_clip(tmp_path / "hq.mov", codec="prores_ks", pix_fmt="yuv422p10le", extra=["-profile:v", "3"])
    summary = correct(prores, tmp_path / "o.mp4")
    with av.open(str(tmp_path / "o.mp4")) as c:
        cc = c.streams.video[0].codec_context
        assert cc.name == "hevc" and cc.pix_fmt == "yuv422p10le"
    assert not any("4:2:0" in n for n in summary["notes"])
    h264_422 = make_clip(tmp_path / "422.mkv", pix_fmt="yuv422p")
    summary = correct(h264_422, tmp_path / "o8.mp4")
    with av.open(str(tmp_path / "o8.mp4")) as c:
        assert c.streams.video[0].codec_context.pix_fmt == "yuv420p"
    assert any("4:2:2 input written as 4:2:0" in n for n in summary["notes"]), summary["notes"]


def test_progress_on_vfr_matroska_ends_at_the_frames_done(vfr: dict[str, Path], tmp_path: Path) -> None:
    import re

    r = runner.invoke(
        app, ["correct", str(vfr["mkv"]), "-o", str(tmp_path / "o.mkv"), "-m", "flow", "--readout", "1", "--progress"]
    )
    assert r.exit_code == 0, r.output
    counts = re.findall(r"(\d+)/(\d+) \[", r.stderr)
    assert counts, r.stderr
    done, total = counts[-1]
    assert done == total  # an estimated count neither ends short of 100 % nor runs past it
    assert all(int(n) <= int(t) for n, t in counts)


def test_readout_in_ms_converts_with_the_typical_frame_of_a_vfr_clip(vfr: dict[str, Path], tmp_path: Path) -> None:
    # The same VFR content averages 25 fps in Matroska and 18.4 in MP4; its typical frame is 40 ms in both.
    got = {ext: correct(vfr[ext], tmp_path / f"o.{ext}", "--readout", "20ms")["readout"] for ext in ("mkv", "mp4")}
    assert got["mkv"] == pytest.approx(0.5) and got["mp4"] == pytest.approx(0.5), got


def _pcm(path: Path) -> np.ndarray:
    with av.open(str(path)) as c:
        return np.concatenate([f.to_ndarray().reshape(-1) for f in c.decode(c.streams.audio[0])])


def test_copied_aac_decodes_as_the_input_from_its_first_sample_in_mp4(tmp_path: Path) -> None:
    src = make_clip(tmp_path / "a.mp4", audio=True, frames=30)
    correct(src, tmp_path / "o.mp4")
    a, b = _pcm(src), _pcm(tmp_path / "o.mp4")
    # The priming packet (pts -1024, the encoder delay) is kept: without it the first ~13 ms
    # decoded up to 0.13 off against a peak of 0.13.
    assert len(a) == len(b) and np.abs(a - b).max() < 1e-6


def test_hdr10_mastering_display_and_light_level_survive(tmp_path: Path) -> None:
    from rsfix.video.reader import hdr10_of

    master = "G(13250,34500)B(7500,3000)R(34000,16000)WP(15635,16450)L(10000000,1)"
    src = make_clip(
        tmp_path / "hdr10.mkv",
        codec="libx265",
        pix_fmt="yuv420p10le",
        extra=[
            "-x265-params",
            f"log-level=error:colorprim=bt2020:transfer=smpte2084:colormatrix=bt2020nc:master-display={master}"
            ":max-cll=1000,400",
        ],
    )

    def first_frame_hdr(path: Path):
        with av.open(str(path)) as c:
            return hdr10_of(next(c.decode(video=0)))

    assert first_frame_hdr(src) is not None and first_frame_hdr(src).master_display == master
    summary = correct(src, tmp_path / "o.mp4", "--readout", "0")
    assert summary["notes"] == []
    out = first_frame_hdr(tmp_path / "o.mp4")
    assert out is not None and (out.master_display, out.max_cll) == (master, "1000,400")
