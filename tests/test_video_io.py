"""rsfix.video: decode/encode round trips, metadata, pipes, atomicity, damage, image folders."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import threading
import time
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from media import make_clip, truncate
from skimage.metrics import peak_signal_noise_ratio

from rsfix.video import (
    BackgroundWriter,
    ImageFolderReader,
    ImageFolderWriter,
    TruncatedVideoError,
    VideoError,
    VideoInfo,
    VideoReader,
    VideoWriter,
    open_source,
    prefetch,
    probe,
)

NTSC = Fraction(30000, 1001)
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def clips(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Small clips shared by the tests (64x48, 30000/1001 fps)."""
    root = tmp_path_factory.mktemp("clips")
    return {
        "plain": make_clip(root / "plain.mp4", frames=12),
        "audio": make_clip(root / "audio.mp4", frames=15, source="mandelbrot", audio=True),
        "rotated": make_clip(root / "rotated.mp4", frames=10, rotation=90, audio=True),
        "mkv": make_clip(root / "plain.mkv", frames=20),
    }


def read_all(source: object, **kwargs: object) -> list[np.ndarray]:
    with VideoReader(source, **kwargs) as reader:  # type: ignore[arg-type]
        return list(reader)


def copy_video(src: Path | io.BytesIO, dst: object, **kwargs: object) -> VideoWriter:
    """Decode ``src`` and re-encode every frame (audio copied) into ``dst``."""
    with VideoReader(src) as reader, VideoWriter(dst, reader.info, streams_from=reader, **kwargs) as writer:  # type: ignore[arg-type]
        for frame in reader:
            writer.write(frame)
    return writer


def test_probe_reports_exact_rate_size_frames_audio(clips: dict[str, Path]) -> None:
    info = probe(clips["audio"])
    assert (info.width, info.height) == (64, 48)
    assert info.fps == NTSC and isinstance(info.fps, Fraction)
    assert info.frames == 15 and info.has_audio and info.audio_codec == "aac"
    assert info.rotation == 0 and info.codec == "h264"
    assert probe(clips["plain"]).has_audio is False


def test_frames_are_rgb_uint8_in_sensor_orientation(clips: dict[str, Path]) -> None:
    frames = read_all(clips["rotated"])
    # A 90-degree display matrix must not turn the decoded 64x48 frames into 48x64.
    assert len(frames) == 10 and all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)
    assert probe(clips["rotated"]).rotation == 90


def test_testsrc_colours_come_out_rgb(clips: dict[str, Path]) -> None:
    frame = read_all(clips["plain"], threads=False)[0]
    # testsrc's left colour bars at mid height start white-ish, then yellow (R+G, no B).
    bars = frame[24, :, :].astype(int)
    yellowish = (bars[:, 0] > 150) & (bars[:, 1] > 150) & (bars[:, 2] < 90)
    assert yellowish.any(), "no yellow bar: channels swapped (BGR?)"


def test_round_trip_keeps_count_size_rate_and_pixels(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out.mp4"
    copy_video(clips["audio"], out, crf=18)
    info = probe(out)
    assert info.fps == NTSC and (info.width, info.height) == (64, 48) and info.frames == 15
    src, dst = read_all(clips["audio"]), read_all(out)
    assert len(dst) == len(src) == 15
    psnr = min(peak_signal_noise_ratio(a, b, data_range=255) for a, b in zip(src, dst))
    assert psnr > 30, f"crf 18 round trip too lossy: {psnr:.1f} dB"


def test_lossless_rgb_round_trip_is_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(4)]
    out = tmp_path / "lossless.mkv"
    with VideoWriter(out, VideoInfo(64, 48, NTSC), codec="libx264rgb", crf=0, pix_fmt="rgb24") as writer:
        for frame in frames:
            writer.write(frame)
    back = read_all(out)
    assert len(back) == 4 and all(np.array_equal(a, b) for a, b in zip(frames, back))


@pytest.mark.parametrize("suffix", [".mp4", ".mkv", ".mov"])
@pytest.mark.parametrize("key", ["audio", "plain"])
def test_audio_in_output_iff_in_input(clips: dict[str, Path], tmp_path: Path, suffix: str, key: str) -> None:
    out = tmp_path / f"out{suffix}"
    writer = copy_video(clips[key], out)
    info = probe(out)
    assert info.has_audio == probe(clips[key]).has_audio
    if info.has_audio:
        assert info.audio_codec == "aac" and writer.notes == []  # stream copy, no re-encode
        import av

        def audio_seconds(path: Path) -> float:
            with av.open(str(path)) as container:
                return sum(f.samples for f in container.decode(audio=0)) / 48000

        seconds, source = audio_seconds(out), audio_seconds(clips[key])
        # Stream copy keeps the whole track, and the fixture's track is as long as its video.
        assert abs(seconds - source) < 0.05, f"audio length {seconds:.3f}s, input {source:.3f}s"
        assert abs(seconds - 15 / NTSC) < 0.1, f"audio length {seconds:.3f}s does not match the video"


def test_audio_reencoded_when_container_cannot_hold_it(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out.webm"
    writer = copy_video(clips["audio"], out, codec="libvpx-vp9", crf=40)
    info = probe(out)
    assert info.has_audio and info.audio_codec == "opus" and info.fps == NTSC
    assert any("re-encoded" in note for note in writer.notes)


@pytest.mark.parametrize("suffix", [".mp4", ".mkv"])
def test_rotation_written_back(clips: dict[str, Path], tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"rot{suffix}"
    copy_video(clips["rotated"], out)
    assert probe(out).rotation == 90
    assert read_all(out)[0].shape == (48, 64, 3)


def test_read_from_file_object_and_non_seekable_pipe(clips: dict[str, Path]) -> None:
    with open(clips["mkv"], "rb") as handle:
        assert len(read_all(handle)) == 20
    read_fd, write_fd = os.pipe()
    data = clips["mkv"].read_bytes()

    def feed() -> None:
        with os.fdopen(write_fd, "wb") as sink:
            sink.write(data)

    feeder = threading.Thread(target=feed)
    feeder.start()
    with os.fdopen(read_fd, "rb") as pipe:
        frames = read_all(pipe)
    feeder.join()
    assert len(frames) == 20


@pytest.mark.parametrize("fmt", [None, "mp4"])
def test_write_to_stream_and_decode_back(clips: dict[str, Path], fmt: str | None) -> None:
    sink = io.BytesIO()
    copy_video(clips["rotated"], sink, container_format=fmt)
    assert sink.tell() > 0
    sink.seek(0)
    with VideoReader(sink) as reader:
        assert reader.info.fps == NTSC and reader.info.rotation == 90 and reader.info.has_audio
        assert sum(1 for _ in reader) == 10


def test_stdin_to_stdout_pipeline(clips: dict[str, Path]) -> None:
    code = (
        "from rsfix.video import VideoReader, VideoWriter\n"
        "with VideoReader('-') as r, VideoWriter('-', r.info, streams_from=r) as w:\n"
        "    for f in r: w.write(f)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    result = subprocess.run(
        [sys.executable, "-c", code], input=clips["audio"].read_bytes(), capture_output=True, env=env, timeout=60
    )
    assert result.returncode == 0, result.stderr.decode()
    with VideoReader(io.BytesIO(result.stdout)) as reader:
        assert reader.info.has_audio and reader.info.fps == NTSC
        assert sum(1 for _ in reader) == 15


def test_failed_write_leaves_nothing(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out.mp4"
    with pytest.raises(RuntimeError, match="boom"):
        with VideoReader(clips["plain"]) as reader, VideoWriter(out, reader.info) as writer:
            for index, frame in enumerate(reader):
                writer.write(frame)
                if index == 5:
                    raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_previous_file(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out.mp4"
    out.write_bytes(b"previous")
    writer = VideoWriter(out, probe(clips["plain"]))
    writer.write(np.zeros((48, 64, 3), np.uint8))
    assert out.read_bytes() == b"previous"  # nothing under the final name until close()
    writer.abort()
    assert out.read_bytes() == b"previous" and sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


def test_ctrl_c_stops_threads_and_leaves_no_output(tmp_path: Path) -> None:
    src = make_clip(tmp_path / "long.mkv", frames=300)
    out = tmp_path / "out.mp4"
    code = (
        "import sys, time\n"
        "from rsfix.video import BackgroundWriter, VideoReader, VideoWriter\n"
        f"with VideoReader({str(src)!r}) as r, BackgroundWriter(VideoWriter({str(out)!r}, r.info)) as w:\n"
        "    for i, f in enumerate(r):\n"
        "        if i == 2: print('ready', flush=True)\n"
        "        time.sleep(0.02)\n"
        "        w.write(f)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    assert child.stdout is not None and child.stdout.readline() == b"ready\n"
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=20)
    assert child.returncode != 0 and b"KeyboardInterrupt" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.mkv"]


def test_close_without_frames_is_an_error_and_leaves_nothing(tmp_path: Path) -> None:
    with pytest.raises(VideoError, match="no frames"):
        with VideoWriter(tmp_path / "empty.mp4", VideoInfo(64, 48, NTSC)):
            pass
    assert list(tmp_path.iterdir()) == []


def test_output_file_has_normal_permissions(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out.mkv"
    copy_video(clips["plain"], out)
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


def test_wrong_frame_shape_is_rejected(tmp_path: Path) -> None:
    with VideoWriter(tmp_path / "x.mp4", VideoInfo(64, 48, NTSC)) as writer:
        writer.write(np.zeros((48, 64, 3), np.uint8))
        with pytest.raises(VideoError, match="expected"):
            writer.write(np.zeros((64, 48, 3), np.uint8))


def test_unknown_codec_and_bad_suffix_fail_at_open(tmp_path: Path) -> None:
    with pytest.raises(VideoError, match="unknown video encoder"):
        VideoWriter(tmp_path / "x.mp4", VideoInfo(64, 48, NTSC), codec="nosuchcodec")
    with pytest.raises(VideoError, match="cannot write"):
        VideoWriter(tmp_path / "x.nosuchformat", VideoInfo(64, 48, NTSC))
    assert list(tmp_path.iterdir()) == []


def test_odd_size_is_padded_or_refused(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    frames = [rng.integers(0, 256, (47, 63, 3), dtype=np.uint8) for _ in range(3)]
    info = VideoInfo(63, 47, NTSC)
    with pytest.raises(VideoError, match="even size"):
        VideoWriter(tmp_path / "refused.mp4", info, odd_size="error")
    assert list(tmp_path.iterdir()) == []
    with VideoWriter(tmp_path / "padded.mp4", info) as writer:
        for frame in frames:
            writer.write(frame)
    assert writer.size == (64, 48) and "padded" in writer.notes[0]
    back = read_all(tmp_path / "padded.mp4")
    assert len(back) == 3 and back[0].shape == (48, 64, 3)
    with VideoWriter(tmp_path / "exact.mp4", info, pix_fmt="yuv444p") as writer:
        for frame in frames:
            writer.write(frame)
    assert (probe(tmp_path / "exact.mp4").width, probe(tmp_path / "exact.mp4").height) == (63, 47)


@pytest.mark.parametrize("suffix", [".mp4", ".mkv"])
def test_truncated_input_reports_readable_frames(tmp_path: Path, suffix: str) -> None:
    # An MP4 cut before its index cannot be opened at all (tested below): index first.
    extra = ["-movflags", "+faststart"] if suffix == ".mp4" else []
    src = make_clip(tmp_path / f"full{suffix}", frames=40, source="mandelbrot", extra=extra)
    cut = truncate(src, tmp_path / f"cut{suffix}", 0.6)
    got = 0
    with pytest.raises(TruncatedVideoError) as caught:
        with VideoReader(cut) as reader:
            for _ in reader:
                got += 1
    assert 0 < got < 40 and caught.value.frames_read == got
    message = str(caught.value)
    assert f"readable up to frame {got}" in message and "\n" not in message


def test_truncated_mp4_without_index_and_non_video_fail_at_open(clips: dict[str, Path], tmp_path: Path) -> None:
    cut = truncate(clips["plain"], tmp_path / "cut.mp4", 0.5)
    text = tmp_path / "notes.mp4"
    text.write_text("this is not a video\n")
    for bad in (cut, text):
        with pytest.raises(VideoError, match="not a video file") as caught:
            VideoReader(bad)
        assert "\n" not in str(caught.value) and str(bad) in str(caught.value)
    with pytest.raises(VideoError, match="no such file"):
        probe(tmp_path / "missing.mp4")
    with pytest.raises(VideoError, match="no such file"):
        open_source(tmp_path / "missing.mp4")


def write_png(path: Path, frame: np.ndarray) -> None:
    import imageio.v3 as iio

    iio.imwrite(path, frame)


def test_image_folder_natural_order_and_round_trip(tmp_path: Path) -> None:
    src, out = tmp_path / "frames", tmp_path / "out"
    src.mkdir()
    for index in (10, 2, 1):
        write_png(src / f"frame{index}.png", np.full((6, 8, 3), index * 20, np.uint8))
    (src / "notes.txt").write_text("ignored")
    reader = open_source(src, fps=25)
    assert isinstance(reader, ImageFolderReader)
    assert reader.names == ["frame1.png", "frame2.png", "frame10.png"]
    assert reader.info.fps == 25 and reader.info.frames == 3 and (reader.info.width, reader.info.height) == (8, 6)
    with reader, ImageFolderWriter(out) as writer:
        for name, frame in reader.items():
            writer.write(255 - frame, name)
    assert sorted(p.name for p in out.iterdir()) == [".rsfix-manifest.json", "frame1.png", "frame10.png", "frame2.png"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    back = ImageFolderReader(out)
    assert [int(f[0, 0, 0]) for f in back] == [255 - 20, 255 - 40, 255 - 200]


def test_image_folder_errors(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(VideoError, match="no images"):
        ImageFolderReader(empty)
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    write_png(mixed / "a1.png", np.zeros((6, 8, 3), np.uint8))
    write_png(mixed / "a2.png", np.zeros((7, 8, 3), np.uint8))
    with pytest.raises(VideoError, match="a2.png") as caught:
        ImageFolderReader(mixed)
    assert "8x7" in str(caught.value)
    writer = ImageFolderWriter(mixed)  # an existing folder takes new names beside its files...
    with pytest.raises(VideoError, match="exists"):
        writer.write(np.ones((6, 8, 3), np.uint8), "a1.png")  # ...but replaces none without overwrite
    writer.abort()
    assert sorted(p.name for p in mixed.iterdir()) == ["a1.png", "a2.png"]


def test_image_folder_writer_is_atomic(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with ImageFolderWriter(out) as writer:
            writer.write(np.zeros((6, 8, 3), np.uint8), "f1.jpg")
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_prefetch_yields_in_order_then_reraises() -> None:
    def produce() -> object:
        yield from range(5)
        raise ValueError("decoder broke")

    got: list[int] = []
    with pytest.raises(ValueError, match="decoder broke"):
        for item in prefetch(produce(), depth=2):
            got.append(item)  # type: ignore[arg-type]
    assert got == [0, 1, 2, 3, 4]


def test_prefetch_stops_its_thread_when_consumer_stops() -> None:
    closed = threading.Event()

    def produce() -> object:
        try:
            for i in range(1_000_000):
                yield i
        finally:
            closed.set()

    before = threading.active_count()
    stream = prefetch(produce(), depth=2)
    for item in stream:
        if item == 3:
            break
    stream.close()
    assert closed.wait(2) and threading.active_count() == before


def test_background_writer_writes_all_and_surfaces_errors() -> None:
    class Sink:
        def __init__(self, fail_at: int | None = None) -> None:
            self.items: list[int] = []
            self.fail_at, self.closed, self.aborted = fail_at, False, False

        def write(self, item: int) -> None:
            if item == self.fail_at:
                raise OSError("disk full")
            self.items.append(item)

        def close(self) -> None:
            self.closed = True

        def abort(self) -> None:
            self.aborted = True

    ok = Sink()
    with BackgroundWriter(ok, depth=2) as writer:
        for i in range(10):
            writer.write(i)
    assert ok.items == list(range(10)) and ok.closed

    bad = Sink(fail_at=3)
    with pytest.raises(OSError, match="disk full"):
        with BackgroundWriter(bad, depth=2) as writer:
            for i in range(100):
                writer.write(i)
                time.sleep(0.001)
    assert bad.items == [0, 1, 2] and bad.aborted and not bad.closed

    # Ctrl-C while close() waits for the queue to drain: the caller's abort() must still
    # reach the wrapped writer, or its temporary file stays behind.
    cut = Sink()
    writer = BackgroundWriter(cut, depth=2)
    writer.write(0)
    real_join = writer._thread.join

    def interrupted_join(*args: object) -> None:
        raise KeyboardInterrupt

    writer._thread.join = interrupted_join  # type: ignore[method-assign]
    with pytest.raises(KeyboardInterrupt):
        writer.close()
    writer._thread.join = real_join  # type: ignore[method-assign]
    writer.abort()
    assert cut.aborted and not cut.closed and not writer._thread.is_alive()
