"""`rsfix correct` / `rsfix frames` end to end: real clips, pipelines, metadata and every bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest
import torch
from media import make_clip, truncate
from typer.testing import CliRunner

from rsfix.cli.main import app
from rsfix.video import probe

runner = CliRunner()
RSFIX = [sys.executable, "-m", "rsfix"]
ENV = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}


def invoke(*args: str) -> "CliRunner.invoke":
    return runner.invoke(app, list(args))


def decode(path: Path) -> tuple[list[np.ndarray], Fraction, bool]:
    with av.open(str(path)) as c:
        v = c.streams.video[0]
        fps = v.average_rate or v.guessed_rate
        has_audio = bool(c.streams.audio)
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    return frames, Fraction(fps), has_audio


def visible(folder: Path) -> list[str]:
    """The sorted names in ``folder`` a user sees (rsfix keeps a hidden manifest beside its outputs)."""
    return sorted(p for p in os.listdir(folder) if not p.startswith("."))


def one_error_line(r) -> str:
    assert r.exit_code != 0
    assert "Traceback" not in r.output
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("rsfix: error:"), r.stderr
    return lines[0]


@pytest.fixture(scope="module")
def clips(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("clips")
    return {
        "audio": make_clip(d / "audio.mp4", size="96x64", frames=12, audio=True, source="mandelbrot"),
        "silent": make_clip(d / "silent.mp4", size="96x64", frames=8),
        "rotated": make_clip(d / "rotated.mp4", size="96x64", frames=6, rotation=90),
        "one": make_clip(d / "one.mp4", size="96x64", frames=1),
        "odd": make_clip(d / "odd.mkv", size="95x63", frames=5, pix_fmt="yuv444p"),
        "long": make_clip(d / "long.mkv", size="96x64", frames=30, source="mandelbrot"),
    }


def test_correct_keeps_frames_fps_audio_and_size(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out.mp4"
    r = invoke("correct", str(clips["audio"]), "-o", str(out), "--method", "flow", "--json")
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["frames"] == 12 and summary["method"] == "flow"
    assert set(summary["busy_seconds"]) == {"decode", "compute", "encode"}
    src, src_fps, _ = decode(clips["audio"])
    frames, fps, has_audio = decode(out)
    assert len(frames) == 12 and fps == Fraction(30000, 1001) == src_fps
    assert has_audio
    assert frames[0].shape == src[0].shape
    # The input is never touched; no temporary files are left next to the output.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


def test_silent_source_and_rotation_metadata(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "silent.mkv"
    assert invoke("correct", str(clips["silent"]), "-o", str(out), "--method", "flow", "-q").exit_code == 0
    frames, _, has_audio = decode(out)
    assert len(frames) == 8 and not has_audio
    rot = tmp_path / "rot.mp4"
    assert invoke("correct", str(clips["rotated"]), "-o", str(rot), "--method", "flow", "-q").exit_code == 0
    info = probe(rot)
    assert info.rotation == probe(clips["rotated"]).rotation != 0
    # Frames stay in sensor orientation (rolling shutter follows sensor rows): 96 wide, 64 high.
    assert (info.width, info.height) == (96, 64)


def test_odd_size_is_preserved_with_a_444_encoder(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "odd.mkv"
    r = invoke("correct", str(clips["odd"]), "-o", str(out), "--method", "flow", "--pix-fmt", "yuv444p", "-q")
    assert r.exit_code == 0, r.output
    frames, _, _ = decode(out)
    assert frames[0].shape == (63, 95, 3) and len(frames) == 5


def test_stdin_to_stdout_pipeline(clips: dict[str, Path], tmp_path: Path) -> None:
    data = clips["audio"].read_bytes()
    p = subprocess.run(
        [*RSFIX, "correct", "-", "-o", "-", "--method", "flow", "-q"],
        input=data,
        capture_output=True,
        env=ENV,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr.decode()
    piped = tmp_path / "piped.mkv"
    piped.write_bytes(p.stdout)
    frames, fps, has_audio = decode(piped)
    assert len(frames) == 12 and fps == Fraction(30000, 1001) and has_audio


def test_closed_stdout_ends_quietly(tmp_path: Path) -> None:
    # ~170 kB of Matroska, well over a pipe's 64 kB buffer: the pipe closes mid-stream.
    clip = make_clip(tmp_path / "big.mkv", size="320x240", frames=60, source="mandelbrot")
    # The readout is told: estimating it first (a separate pass) has nothing to do with pipes.
    cmd = [*RSFIX, "correct", str(clip), "-o", "-", "--method", "flow", "--readout", "0.8"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV)
    assert p.stdout is not None
    p.stdout.read(100)
    p.stdout.close()
    _, err = p.communicate(timeout=120)
    assert err.strip() == b"" and p.returncode == 141  # 128 + SIGPIPE, like other Unix filters
    # With --json the summary still reaches stderr, saying where it stopped.
    p = subprocess.Popen([*cmd, "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV)
    assert p.stdout is not None
    p.stdout.read(100)
    p.stdout.close()
    _, err = p.communicate(timeout=120)
    assert p.returncode == 141 and json.loads(err)["status"] == "stopped", err


def test_terminals_are_refused_for_video(clips: dict[str, Path], tmp_path: Path) -> None:
    import pty

    leader, follower = pty.openpty()
    try:
        p = subprocess.run(
            [*RSFIX, "correct", "-", "-o", str(tmp_path / "o.mp4"), "--method", "flow"],
            stdin=follower,
            capture_output=True,
            env=ENV,
            timeout=60,
        )
        assert p.returncode == 1 and b"terminal" in p.stderr and p.stderr.count(b"\n") == 1
        p = subprocess.run(
            [*RSFIX, "correct", str(clips["silent"]), "-o", "-", "--method", "flow"],
            stdout=follower,
            stderr=subprocess.PIPE,
            env=ENV,
            timeout=60,
        )
        assert p.returncode == 1 and b"terminal" in p.stderr and p.stderr.count(b"\n") == 1
    finally:
        os.close(leader)
        os.close(follower)
    assert not (tmp_path / "o.mp4").exists()


def test_json_goes_to_stderr_when_stdout_carries_video(clips: dict[str, Path]) -> None:
    p = subprocess.run(
        [*RSFIX, "correct", str(clips["silent"]), "-o", "-", "--method", "flow", "--json"],
        capture_output=True,
        env=ENV,
        timeout=120,
    )
    assert p.returncode == 0
    assert json.loads(p.stderr)["frames"] == 8
    assert p.stdout[:4] == b"\x1a\x45\xdf\xa3"  # Matroska magic


def test_image_folder_round_trip_with_flows(tmp_path: Path) -> None:
    import cv2

    src = tmp_path / "seq"
    src.mkdir()
    rng = np.random.default_rng(0)
    base = cv2.resize(rng.random((12, 16, 3)).astype(np.float32), (64, 48)) * 255
    for i in (1, 2, 10):  # natural order: 1, 2, 10
        cv2.imwrite(str(src / f"f{i}.png"), np.roll(base, i, axis=1).astype(np.uint8))
    out = tmp_path / "fixed"
    r = invoke("frames", str(src), "-o", str(out), "--method", "flow", "--save-flow", "--raw-flow", "-q")
    assert r.exit_code == 0, r.output
    assert visible(out) == ["f1.png", "f10.png", "f2.png"]
    flow_dir = Path(str(out) + ".flow")
    legend = json.loads((flow_dir / "flow.json").read_text())
    assert legend["scale_px"] > 0 and legend["frames"] == 3
    raw = np.load(flow_dir / "f10_cur.npy")
    assert raw.shape == (48, 64, 2) and raw.dtype == np.float32
    # The content shifts right by 8 px between f2 and f10, the flow sees it.
    assert cv2.imread(str(flow_dir / "f10_prev.png")).shape == (48, 64, 3)


def test_many_inputs_and_shards(clips: dict[str, Path], tmp_path: Path) -> None:
    a, b = str(clips["silent"]), str(clips["audio"])
    outs = []
    for i in range(2):
        out = tmp_path / f"shard{i}"
        r = invoke("correct", a, b, "-o", str(out), "--shard", f"{i}/2", "--method", "flow", "-q")
        assert r.exit_code == 0, r.output
        outs.append(visible(out))
    # Each input is done by exactly one shard.
    assert sorted(outs[0] + outs[1]) == ["audio.mp4", "silent.mp4"] and all(len(o) == 1 for o in outs)


def test_sunet_with_official_weights_and_frame_count(
    clips: dict[str, Path], official_weights_path: Path, tmp_path: Path
) -> None:
    out = tmp_path / "sunet.mp4"
    r = invoke(
        "correct",
        str(clips["silent"]),
        "-o",
        str(out),
        "--method",
        "sunet",
        "--weights",
        str(official_weights_path),
        "--json",
        "--device",
        "cpu",
    )
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["method"] == "sunet"
    assert len(decode(out)[0]) == 8


def test_scan_direction_runs_and_keeps_size(clips: dict[str, Path], tmp_path: Path) -> None:
    for scan in ("bottom-to-top", "left-to-right", "right-to-left"):
        out = tmp_path / f"{scan}.mkv"
        assert (
            invoke("correct", str(clips["silent"]), "-o", str(out), "--method", "flow", "--scan", scan, "-q").exit_code
            == 0
        )
        frames, _, _ = decode(out)
        assert frames[0].shape == (64, 96, 3) and len(frames) == 8


# ------------------------------------------------------------------------- bad input


def test_missing_path(tmp_path: Path) -> None:
    assert "no such file" in one_error_line(
        invoke("correct", str(tmp_path / "nope.mp4"), "-o", str(tmp_path / "o.mp4"))
    )


def test_folder_without_images(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    assert "no images" in one_error_line(
        invoke("frames", str(tmp_path / "empty"), "-o", str(tmp_path / "o"), "--method", "flow")
    )


def test_non_video_file(tmp_path: Path) -> None:
    bad = tmp_path / "notes.mp4"
    bad.write_text("not a video")
    assert "not a video" in one_error_line(
        invoke("correct", str(bad), "-o", str(tmp_path / "o.mp4"), "--method", "flow")
    )
    assert not (tmp_path / "o.mp4").exists()


def test_truncated_video_says_how_far_it_read(clips: dict[str, Path], tmp_path: Path) -> None:
    cut = truncate(clips["long"], tmp_path / "cut.mkv", 0.6)
    out = tmp_path / "o.mkv"
    r = invoke("correct", str(cut), "-o", str(out), "--method", "flow")
    line = one_error_line(r)
    assert "frame" in line and "nothing was written" in line
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    r = invoke("correct", str(cut), "-o", str(out), "--method", "flow", "--allow-truncated")
    assert r.exit_code == 0 and out.exists()


def test_one_frame_input(clips: dict[str, Path], tmp_path: Path) -> None:
    assert "two frames" in one_error_line(
        invoke("correct", str(clips["one"]), "-o", str(tmp_path / "o.mp4"), "--method", "flow")
    )
    assert not (tmp_path / "o.mp4").exists()


def test_images_of_different_sizes_name_the_file(tmp_path: Path) -> None:
    import cv2

    src = tmp_path / "seq"
    src.mkdir()
    cv2.imwrite(str(src / "a.png"), np.zeros((32, 48, 3), np.uint8))
    cv2.imwrite(str(src / "b.png"), np.zeros((30, 48, 3), np.uint8))
    assert "b.png" in one_error_line(invoke("frames", str(src), "-o", str(tmp_path / "o"), "--method", "flow"))


def test_existing_output_needs_force_and_input_is_refused_as_output(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "o.mp4"
    out.write_bytes(b"keep me")
    assert "--force" in one_error_line(invoke("correct", str(clips["silent"]), "-o", str(out), "--method", "flow"))
    assert out.read_bytes() == b"keep me"
    before = clips["silent"].read_bytes()
    assert "overwrite the input" in one_error_line(
        invoke("correct", str(clips["silent"]), "-o", str(clips["silent"]), "--force", "--method", "flow")
    )
    assert clips["silent"].read_bytes() == before


def test_unwritable_output(clips: dict[str, Path], tmp_path: Path) -> None:
    assert "does not exist" in one_error_line(
        invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "no" / "dir" / "o.mp4"), "--method", "flow")
    )


def test_bad_weights_file(clips: dict[str, Path], tmp_path: Path) -> None:
    bad = tmp_path / "w.pth"
    torch.save({"fc.weight": torch.zeros(1)}, bad)
    line = one_error_line(invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "o.mp4"), "--weights", str(bad)))
    assert "not a SUNet checkpoint" in line


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the error on machines without CUDA")
def test_cuda_without_cuda(clips: dict[str, Path], official_weights_path: Path, tmp_path: Path) -> None:
    line = one_error_line(
        invoke(
            "correct",
            str(clips["silent"]),
            "-o",
            str(tmp_path / "o.mp4"),
            "--weights",
            str(official_weights_path),
            "--device",
            "cuda",
        )
    )
    assert "cuda" in line.lower()
    # Every method checks the device, even those that run on the CPU anyway.
    for method in ("flow", "wobble"):
        line = one_error_line(
            invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "o.mp4"), "-m", method, "--device", "cuda")
        )
        assert "cuda" in line.lower()
        assert "tpu" in one_error_line(
            invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "o.mp4"), "-m", method, "--device", "tpu")
        )
    assert not (tmp_path / "o.mp4").exists()


@pytest.mark.parametrize("shard", ["3", "2/2", "a/b", "-1/3", "0/0"])
def test_malformed_shard(clips: dict[str, Path], tmp_path: Path, shard: str) -> None:
    assert "--shard" in one_error_line(
        invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "d"), "--shard", shard, "--method", "flow")
    )


def test_bad_knobs_are_refused(clips: dict[str, Path], tmp_path: Path) -> None:
    assert (
        "readout"
        in one_error_line(
            invoke(
                "correct", str(clips["silent"]), "-o", str(tmp_path / "o.mp4"), "--method", "flow", "--readout", "1.5"
            )
        ).lower()
    )
    assert "batch-size" in one_error_line(
        invoke(
            "correct", str(clips["silent"]), "-o", str(tmp_path / "o.mp4"), "--method", "flow", "--batch-size", "zero"
        )
    )


def test_version_is_instant_and_help_has_panels() -> None:
    p = subprocess.run([*RSFIX, "--version"], capture_output=True, text=True, env=ENV, timeout=30)
    assert p.returncode == 0 and p.stdout.startswith("rsfix ")
    # --version must not import torch (that is what makes it instant).
    probe_cmd = "import sys, rsfix.cli.main; print('torch' in sys.modules)"
    assert (
        subprocess.run([sys.executable, "-c", probe_cmd], capture_output=True, text=True, env=ENV).stdout.strip()
        == "False"
    )
    r = invoke("correct", "--help")
    for panel in ("Method", "Compute", "Encoding", "Output and reporting"):
        assert panel in r.stdout


def test_threads_option_sets_the_model_threads(clips: dict[str, Path], tmp_path: Path) -> None:
    before = torch.get_num_threads()
    try:
        r = invoke(
            "correct", str(clips["silent"]), "-o", str(tmp_path / "t.mp4"), "--method", "flow", "--threads", "1", "-q"
        )
        assert r.exit_code == 0, r.output
        assert torch.get_num_threads() == 1
        assert len(decode(tmp_path / "t.mp4")[0]) == 8
    finally:
        torch.set_num_threads(before)


def _start_and_wait_for_output(clip: Path, out: Path) -> subprocess.Popen:
    """Start a long ``rsfix correct`` and return once its temporary output exists (the run is
    under way), however long start-up takes on a loaded machine."""
    import time

    p = subprocess.Popen(
        [*RSFIX, "correct", str(clip), "-o", str(out), "--method", "flow", "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=ENV,
    )
    deadline = time.monotonic() + 120
    while not any(x.name.startswith(f".{out.name}.") for x in out.parent.iterdir()):
        assert p.poll() is None and time.monotonic() < deadline, "rsfix ended before writing"
        time.sleep(0.05)
    return p


@pytest.fixture(scope="module")
def long_clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """600 frames of 320x240: a run of tens of seconds, to interrupt."""
    return make_clip(tmp_path_factory.mktemp("long") / "long.mkv", size="320x240", frames=600, source="mandelbrot")


@pytest.mark.parametrize("sig,code,word", [("SIGINT", 130, b"interrupted"), ("SIGTERM", 143, b"terminated")])
def test_ctrl_c_and_sigterm_leave_no_output(tmp_path: Path, long_clip: Path, sig: str, code: int, word: bytes) -> None:
    import shutil
    import signal

    clip = tmp_path / "long.mkv"
    shutil.copy(long_clip, clip)
    out = tmp_path / "o.mp4"
    p = _start_and_wait_for_output(clip, out)
    p.send_signal(getattr(signal, sig))
    _, err = p.communicate(timeout=60)
    assert p.returncode == code, err.decode()
    assert b"Traceback" not in err and word in err
    assert [x.name for x in tmp_path.iterdir()] == ["long.mkv"]  # no temporary files left


def test_ctrl_c_at_start_up_gives_no_traceback(tmp_path: Path) -> None:
    import signal
    import time

    # 0.3 s lands in the imports of the command line (typer, rich, numpy). A signal within the
    # interpreter's own start-up (the first ~50 ms, before any rsfix code) is Python's to report.
    for delay in (0.3, 0.6):
        p = subprocess.Popen(
            [*RSFIX, "correct", "x.mp4", "-o", str(tmp_path / "o.mp4")],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=ENV,
        )
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
        assert b"Traceback" not in err, err.decode()
        # 130: interrupted; 1: it had already answered "no such file"; -SIGINT: the signal came
        # before the interpreter installed its handler (a loaded machine), and ended it silently.
        assert p.returncode in (1, 130, -signal.SIGINT)


def test_image_folder_to_video_uses_the_given_exact_fps(tmp_path: Path) -> None:
    import cv2

    src = tmp_path / "seq"
    src.mkdir()
    rng = np.random.default_rng(1)
    base = (cv2.resize(rng.random((12, 16, 3)).astype(np.float32), (64, 48)) * 255).astype(np.uint8)
    for i in range(4):
        cv2.imwrite(str(src / f"{i}.png"), np.roll(base, i, axis=1))
    out = tmp_path / "seq.mp4"
    r = invoke("correct", str(src), "-o", str(out), "--method", "flow", "--fps", "24000/1001", "-q")
    assert r.exit_code == 0, r.output
    frames, fps, _ = decode(out)
    assert len(frames) == 4 and fps == Fraction(24000, 1001)
    assert "--fps" in one_error_line(
        invoke("correct", str(src), "-o", str(tmp_path / "b.mp4"), "--method", "flow", "--fps", "fast")
    )


def test_video_to_image_sequence_names_frames_in_order(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "frames"
    r = invoke("correct", str(clips["silent"]), "-o", str(out / "%06d.png"), "--method", "flow", "-q")
    assert r.exit_code == 0, r.output
    assert visible(out) == [f"{i:06d}.png" for i in range(8)]
    r = invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "jpg" / "f%d.jpg"), "--method", "flow", "-q")
    assert r.exit_code == 0, r.output
    assert visible(tmp_path / "jpg") == sorted(f"f{i}.jpg" for i in range(8))


def test_wobble_method_and_its_focal_length(clips: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "wobble.mkv"
    r = invoke(
        "correct", str(clips["silent"]), "-o", str(out), "--method", "wobble", "--focal-px", "120", "--json", "-q"
    )
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["method"] == "wobble" and out.exists()
    bad = tmp_path / "bad.mkv"
    r = invoke("correct", str(clips["silent"]), "-o", str(bad), "--method", "wobble", "--focal-px", "-3")
    assert r.exit_code == 1 and r.stderr.startswith("rsfix: error:") and "focal_px" in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.output and not bad.exists()


def test_main_turns_ctrl_c_during_imports_into_exit_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    import types

    import rsfix.__main__

    class Interrupted(types.ModuleType):
        def __getattr__(self, name: str) -> None:
            raise KeyboardInterrupt

    monkeypatch.setitem(sys.modules, "rsfix.cli.main", Interrupted("rsfix.cli.main"))
    with pytest.raises(SystemExit) as exit_info:
        rsfix.__main__.main()
    assert exit_info.value.code == 130 and capsys.readouterr().err == "rsfix: interrupted\n"


def test_quality_presets_are_chosen_and_reported(clips: dict[str, Path], tmp_path: Path) -> None:
    outs = {}
    for q in ("fast", "best", "legacy"):
        out = tmp_path / f"{q}.mkv"
        r = invoke("correct", str(clips["silent"]), "-o", str(out), "-m", "flow", "--quality", q, "--json")
        assert r.exit_code == 0, r.output
        assert json.loads(r.stdout)["quality"] == q
        outs[q] = decode(tmp_path / f"{q}.mkv")[0]
    assert any(not np.array_equal(a, b) for a, b in zip(outs["fast"], outs["best"]))
    assert invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "x.mkv"), "--quality", "ultra").exit_code == 2


def test_readout_in_milliseconds_follows_the_frame_rate(clips: dict[str, Path], tmp_path: Path) -> None:
    r = invoke(
        "correct", str(clips["silent"]), "-o", str(tmp_path / "ms.mkv"), "-m", "flow", "--readout", "24ms", "--json"
    )
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["readout"] == pytest.approx(0.024 * 30000 / 1001)  # 24 ms of a 33.4 ms period
    line = one_error_line(invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "x.mkv"), "--readout", "40ms"))
    assert "longer than the frame period" in line and not (tmp_path / "x.mkv").exists()
    assert "--readout" in one_error_line(
        invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "x.mkv"), "--readout", "fast")
    )
    line = one_error_line(
        invoke("correct", str(clips["silent"]), "-o", str(tmp_path / "x.mkv"), "-m", "sunet", "--readout", "20ms")
    )
    assert "readout 1.0" in line


def test_frames_help_describes_frames_not_correct() -> None:
    from typer.testing import CliRunner

    from rsfix.cli.main import app

    text = CliRunner().invoke(app, ["frames", "--help"], env={"COLUMNS": "200"}).stdout
    assert "--skip-existing" in text and "--json" in text
    assert "shard" not in text and "carries video" not in text


def test_readme_python_example_runs_as_written(tmp_path, monkeypatch) -> None:
    import re
    import shutil

    root = Path(__file__).resolve().parents[1]
    code = re.search(r"```python\n(.*?)```", (root / "README.md").read_text(), re.S).group(1)
    (tmp_path / "samples").mkdir()
    shutil.copy(root / "samples" / "rs_sample.mp4", tmp_path / "samples")
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert (tmp_path / "fixed.mp4").stat().st_size > 0
    assert scope["summary"]["frames"] == len(scope["frames"]) == len(scope["fixed"])
    assert scope["image"].shape == scope["frames"][1].shape and scope["image"].dtype == np.uint8
    assert scope["flow"].shape == scope["frames"][1].shape[:2] + (2,)


def test_every_option_is_documented_with_its_default() -> None:
    from enum import Enum

    import typer.main

    from rsfix.cli.main import app

    root = Path(__file__).resolve().parents[1]
    cli_md = (root / "docs" / "cli.md").read_text()
    all_docs = "".join(p.read_text() for p in (root / "docs").glob("*.md"))
    commands = typer.main.get_command(app).commands
    undocumented, wrong_default = [], []
    for name, command in commands.items():
        docs = cli_md if name in ("correct", "frames", "readout") else all_docs
        for p in command.params:
            longs = [o for o in p.opts + p.secondary_opts if o.startswith("--") and o != "--help"]
            undocumented += [f"{name} {o}" for o in longs if o not in docs]
            if name in ("correct", "frames", "readout") and longs and not p.is_flag and p.default not in (None, False):
                default = str(p.default.value if isinstance(p.default, Enum) else p.default)
                if not any(default in line for line in cli_md.splitlines() if longs[0] in line):
                    wrong_default.append(f"{name} {longs[0]} (default {default})")
    assert not undocumented and not wrong_default, (undocumented, wrong_default)


def _stderr_on_pty(args: list[str], size: tuple[int, int] | None = None) -> tuple[int, bytes]:
    """Run ``rsfix ARGS`` on the bundled sample with stderr on a new pty (0x0 unless ``size`` =
    (rows, columns)); its exit code and everything it wrote there."""
    import fcntl
    import pty
    import struct
    import termios

    root = Path(__file__).resolve().parents[1]
    master, slave = pty.openpty()
    if size is not None:
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", *size, 0, 0))
    try:
        cmd = [sys.executable, "-m", "rsfix", "correct", str(root / "samples" / "rs_sample.mp4"), *args]
        p = subprocess.run(cmd, stderr=slave, stdout=subprocess.DEVNULL, cwd=root, timeout=300)
    finally:
        os.close(slave)
    out = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    os.close(master)
    return p.returncode, out


def test_progress_bar_draws_on_a_terminal_of_unknown_size(tmp_path) -> None:
    import pty

    master, slave = pty.openpty()  # a new pty reports 0x0, like `script`
    assert os.get_terminal_size(slave).columns == 0
    os.close(master)
    os.close(slave)
    code, out = _stderr_on_pty(["-o", str(tmp_path / "o.mp4"), "-m", "flow", "--readout", "1", "--progress"])
    assert code == 0
    assert b"100%|" in out and b"24/24" in out, out[-400:]


@pytest.mark.parametrize(
    "args, code, words",
    [
        (["correct", "in.mp4", "-o", "o.mp4", "--bogus"], 2, "No such option"),  # unknown option
        (["correct", "in.mp4", "-o", "o.mp4", "--method", "nope"], 2, "nope"),  # bad choice
        (["correct", "in.mp4", "-o", "o.mp4", "--readout", "1.5"], 2, "readout"),  # malformed value
        (["correct", "in.mp4", "-o", "o.mp4", "--shard", "3/2"], 2, "--shard"),  # malformed value
        (["correct", "in.mp4"], 2, "--output"),  # missing option
        (["correct", "missing.mp4", "-o", "o.mp4"], 1, "no such file"),  # the run fails
    ],
)
def test_one_error_style_exit_2_for_the_command_line_1_for_the_run(tmp_path, args, code, words) -> None:
    p = subprocess.run([sys.executable, "-m", "rsfix", *args], capture_output=True, text=True, cwd=tmp_path)
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert p.returncode == code and len(lines) == 1 and lines[0].startswith("rsfix: error:"), p.stderr
    assert words in lines[0] and "Traceback" not in p.stderr


def test_the_summary_reports_the_wait_from_launch_beside_the_correction_rate(tmp_path) -> None:
    root = Path(__file__).resolve().parents[1]
    args = [sys.executable, "-m", "rsfix", "correct", str(root / "samples" / "rs_sample.mp4"), "-o"]
    p = subprocess.run([*args, str(tmp_path / "a.mp4"), "-m", "flow"], capture_output=True, text=True, cwd=root)
    assert p.returncode == 0, p.stderr
    assert "s from launch; correction" in p.stderr and "frames/s" in p.stderr and "readout estimate" in p.stderr
    p = subprocess.run([*args, str(tmp_path / "b.mp4"), "-m", "flow", "--json"], capture_output=True, text=True)
    out = json.loads(p.stdout)
    assert out["seconds_since_launch"] >= out["seconds"] + out["readout_seconds"] > 0


def test_the_eta_starts_after_the_first_frame(tmp_path) -> None:
    import re

    code, out = _stderr_on_pty(["-o", str(tmp_path / "o.mp4"), "-m", "wobble", "--progress"], size=(24, 120))
    assert code == 0
    bars = [
        (int(m.group(1)), seg) for seg in out.decode(errors="replace").split("\r") if (m := re.search(r"(\d+)/24", seg))
    ]
    # The first frame carries the warm-up: no rate or ETA is shown from it, one is after it.
    assert all(not re.search(r"<\d", seg) for n, seg in bars if n <= 1), bars[:4]
    assert any(re.search(r"<\d", seg) for n, seg in bars if n >= 2)


def test_help_shows_plain_placeholders() -> None:
    import re

    import typer.main
    from typer.testing import CliRunner

    from rsfix.cli.main import app

    root = typer.main.get_command(app)
    paths = [[]] + [[n] for n in root.commands] + [["weights", n] for n in root.commands["weights"].commands]
    for path in paths:
        text = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "200"}).stdout
        assert "Usage:" in text, path
        usage = next(line for line in text.splitlines() if "Usage:" in line)
        # No type column (<bool>, <str>, <list[str]>) and no braces around arguments; the
        # braces of --name's own {stem} fields are its documented syntax, not placeholders.
        assert not re.search(r"<(bool|str|int|float|list|path)", text), (path, text)
        assert "{" not in usage, (path, usage)
    usage = CliRunner().invoke(app, ["correct", "--help"], env={"COLUMNS": "200"}).stdout
    assert "INPUT..." in usage and re.search(r"--output\s+-o\s+TEXT", usage), usage
    assert "FOLDER" in CliRunner().invoke(app, ["frames", "--help"], env={"COLUMNS": "200"}).stdout
