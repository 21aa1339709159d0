"""The readout from whole files: time-varying simulator motion, the whole-clip pass, camera
profiles and ``rsfix readout``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import pytest
from motions import turning_pan
from typer.testing import CliRunner

from rsfix.cli.main import app
from rsfix.data.render import rotation_vector
from rsfix.data.synth import Motion, SynthConfig, render_rs_frames
from rsfix.data.trajectories import KINDS, clip_motion, render_clip

SHAKE = dict(jitter_amp=float(np.deg2rad(0.3)), jitter_freq=0.7, jitter_phase=(0.4, 2.1, 4.0))
PAN = (0.004, -0.012, 0.008)


def _rate(motion: Motion, n: int) -> np.ndarray:
    """Rotation rate [n - 1, 3] (rad per frame) between consecutive frame times 0..n-1."""
    r = rotation_vector(motion, np.arange(n, dtype=np.float64), (n - 1) / 2.0)
    return np.diff(r, axis=0)


def test_pan_turn_slows_stops_and_turns_back() -> None:
    yaw = _rate(clip_motion(7, "pan_turn", 40), 40)[:, 1]
    assert np.abs(yaw).max() > np.deg2rad(1.5)
    assert yaw[0] * yaw[-1] < 0  # it turned back inside the clip
    assert np.abs(np.diff(yaw)).max() > np.deg2rad(0.1)  # and accelerated doing so


def test_car_pitches_in_damped_bumps_and_drone_vibrates_faster_than_the_frames() -> None:
    pitch = _rate(clip_motion(3, "car", 60), 60)[:, 0]
    assert (np.diff(np.sign(pitch[np.abs(pitch) > 1e-4])) != 0).sum() >= 2
    drone = clip_motion(3, "drone", 32)
    freqs = np.asarray(drone.shake_freq)
    assert ((freqs > 1.3) & (freqs < 3.7)).sum() >= 6  # 40-110 Hz at 30 fps, several per axis


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_renders_a_clip_with_truth(kind: str) -> None:
    clip = render_clip(11, kind, 3, width=64, height=48, gamma=0.6)
    assert clip["rs"].shape == (3, 48, 64, 3) and clip["gs_f"].shape == (3, 48, 64, 3)
    assert clip["meta"]["trajectory"] == kind and clip["meta"]["gamma"] == 0.6
    assert not np.array_equal(clip["rs"][0], clip["rs"][2])  # the camera moved


def _write(path: Path, frames: list[np.ndarray], tags: dict[str, str] | None = None) -> Path:
    opts = {"movflags": "use_metadata_tags"} if path.suffix == ".mov" else {}
    c = av.open(str(path), "w", options=opts)
    for k, v in (tags or {}).items():
        c.metadata[k] = v
    s = c.add_stream("libx264", rate=30)
    s.width, s.height, s.pix_fmt = frames[0].shape[1], frames[0].shape[0], "yuv420p"
    s.options = {"crf": "10", "preset": "ultrafast"}
    for f in frames:
        for p in s.encode(av.VideoFrame.from_ndarray(f, format="rgb24")):
            c.mux(p)
    for p in s.encode():
        c.mux(p)
    c.close()
    return path


@pytest.fixture(scope="module")
def steady_then_shaky(tmp_path_factory) -> Path:
    """90 steady frames, then 40 shaking ones, readout 0.62."""
    cfg = SynthConfig(width=320, height=240, gamma=0.62, scene="planes", textures="val")
    steady = render_rs_frames(5, cfg, 90, Motion(omega=PAN, velocity=(0.01, -0.005, 0.0)))
    shaky = render_rs_frames(5, cfg, 40, Motion(omega=PAN, velocity=(0.01, -0.005, 0.0), **SHAKE))
    return _write(tmp_path_factory.mktemp("clip") / "clip.mkv", steady + shaky)  # Matroska: readable from a pipe


def test_a_file_is_estimated_from_all_of_it_a_pipe_from_its_first_frames(steady_then_shaky: Path) -> None:
    runner = CliRunner()
    r = runner.invoke(app, ["readout", str(steady_then_shaky), "--json"])
    assert r.exit_code == 0, r.output
    (out,) = json.loads(r.stdout)
    # 130 frames: sampled windows spread over the whole clip, the last one in the shaky end.
    assert out["frames"] >= 96 and out["segments"][0][0] == 0 and out["segments"][-1][1] == 129, out
    best = out["readout"] if out["readout"] is not None else max(out["alternatives"])
    assert abs(best - 0.62) <= 0.05, out
    assert out["interval"][0] <= 0.62 <= out["interval"][1]
    # From stdin only the bounded look-ahead (60 frames, all steady) is seen.
    data = steady_then_shaky.read_bytes()
    p = subprocess.run(
        [sys.executable, "-m", "rsfix", "correct", "-", "-o", "-", "-m", "flow", "--json", "--quiet"],
        input=data,
        capture_output=True,
    )
    assert p.returncode == 0, p.stderr.decode()
    text = p.stderr.decode()  # the --json summary goes to stderr when stdout carries video
    assert "cannot tell" in text and "a file is estimated from the whole clip" in text, text
    assert '"readout_source": "fallback"' in text


def test_smooth_motion_after_a_steady_opening_is_read_from_a_file_not_from_a_pipe(tmp_path) -> None:
    """90 frames of a steady pan, then 40 of a pan that slows and turns back (no shake: the shake
    fit cannot tell), readout 0.6: a file is read whole, a pipe only in its steady opening."""
    cfg = SynthConfig(width=320, height=240, gamma=0.6, scene="planes", textures="val")
    steady = render_rs_frames(3, cfg, 90, Motion(omega=PAN, velocity=(0.01, -0.005, 0.0)))
    clip = _write(tmp_path / "clip.mkv", steady + turning_pan(0.6, accelerating=True, n_frames=40))
    r = CliRunner().invoke(app, ["readout", str(clip), "--json"])
    assert r.exit_code == 0, r.output
    (out,) = json.loads(r.stdout)
    assert out["readout"] is not None and abs(out["readout"] - 0.6) <= 0.05, out
    assert out["interval"][0] <= 0.6 <= out["interval"][1] and out["approximate"] is True
    # The text says it is approximate and why (what the value rests on).
    text = CliRunner().invoke(app, ["readout", str(clip)]).stdout
    assert "readout about" in text and "approximate" in text and "  why: " + out["reason"] in text, text
    p = subprocess.run(
        [sys.executable, "-m", "rsfix", "readout", "-", "--json"], input=clip.read_bytes(), capture_output=True
    )
    assert p.returncode == 0, p.stderr.decode()
    (piped,) = json.loads(p.stdout)
    assert piped["readout"] is None and "cannot tell" in piped["reason"], piped


def _shaky_frames(gamma: float, n: int = 30) -> list[np.ndarray]:
    cfg = SynthConfig(width=160, height=120, gamma=gamma, scene="planes", textures="val")
    return render_rs_frames(9, cfg, n, Motion(omega=PAN, velocity=(0.0, 0.0, 0.0), **SHAKE))


def test_a_global_shutter_zoom_and_scroll_cannot_tell(tmp_path) -> None:
    """ffmpeg's mandelbrot zoom with a horizontal scroll is global-shutter footage whose motion no
    camera rotation makes: the point tracks alone read 0.50 (0.10-0.60) on it, so they are only
    asked where the second differences show an acceleration, and the file says "cannot tell"."""
    import imageio_ffmpeg

    from rsfix.pipeline.readout_pass import estimate_file_readout

    clip = tmp_path / "zoom.mp4"
    lavfi = ["-f", "lavfi", "-i", "mandelbrot=size=640x480:rate=30", "-vf", "scroll=horizontal=0.004"]
    codec = ["-frames:v", "64", "-c:v", "libx264", "-crf", "18", "-pix_fmt", "yuv420p", str(clip)]
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-y", *lavfi, *codec], check=True)
    est = estimate_file_readout(clip).estimate
    assert est.value is None, est


def test_saved_profile_is_used_only_for_its_camera_mode_and_readout_beats_it(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("RSFIX_CONFIG_DIR", str(tmp_path / "cfg"))
    runner = CliRunner()
    frames = _shaky_frames(0.62)
    iphone = {"com.apple.quicktime.make": "Apple", "com.apple.quicktime.model": "iPhone 12"}
    src = _write(tmp_path / "a.mov", frames, iphone)
    r = runner.invoke(app, ["readout", str(src), "--save", "--json"])
    assert r.exit_code == 0, r.output
    (out,) = json.loads(r.stdout)
    assert out["camera"]["model"] == "iPhone 12" and out["saved"], out
    saved = json.loads((tmp_path / "cfg" / "readout-profiles.json").read_text())["profiles"]
    assert saved[0]["model"] == "iPhone 12" and saved[0]["width"] == 160
    # Edit the profile by hand, as a user may: the edited value must be the one used.
    saved[0]["readout"] = 0.5
    (tmp_path / "cfg" / "readout-profiles.json").write_text(json.dumps({"profiles": saved}))

    def correct(path: Path, *extra: str) -> dict:
        r = runner.invoke(
            app,
            [
                "correct",
                str(path),
                "-o",
                str(tmp_path / f"o_{path.stem}.mp4"),
                "-m",
                "flow",
                "--json",
                "--force",
                *extra,
            ],
        )
        assert r.exit_code == 0, r.output
        return json.loads(r.stdout)

    same = correct(_write(tmp_path / "b.mov", frames[:12], iphone))
    assert same["readout"] == 0.5 and same["readout_source"] == "profile"
    other = correct(_write(tmp_path / "c.mov", frames[:12], {**iphone, "com.apple.quicktime.model": "iPhone 15"}))
    assert other["readout_source"] != "profile"
    untagged = correct(_write(tmp_path / "d.mp4", frames[:12]))
    assert untagged["readout_source"] != "profile" and untagged["camera"]["make"] is None
    told = correct(tmp_path / "b.mov", "--readout", "0.8")
    assert told["readout"] == 0.8 and told["readout_source"] == "user"


def test_readout_command_text_and_errors(tmp_path) -> None:
    runner = CliRunner()
    one = _write(tmp_path / "one.mp4", _shaky_frames(0.6, n=1))
    r = runner.invoke(app, ["readout", str(one)])
    assert r.exit_code == 1
    assert r.stderr.count("\n") == 1 and "at least 2 frames" in r.stderr and "Traceback" not in r.stderr
    steady = render_rs_frames(
        2, SynthConfig(width=160, height=120, gamma=0.7), 12, Motion(omega=PAN, velocity=(0.0, 0.0, 0.0))
    )
    r = runner.invoke(app, ["readout", str(_write(tmp_path / "pan.mp4", steady))])
    assert r.exit_code == 0, r.output
    assert "cannot tell" in r.stdout and "what would tell" in r.stdout
    r = runner.invoke(app, ["readout", str(tmp_path / "missing.mp4")])
    assert r.exit_code == 1 and "no such file" in r.stderr


def test_python_api_resolves_the_readout_as_the_cli_does(steady_then_shaky: Path, tmp_path) -> None:
    import rsfix

    out = tmp_path / "fixed.mkv"
    summary = rsfix.correct_video(steady_then_shaky, out, method="flow")
    assert summary["frames"] == 130 and out.stat().st_size > 0
    assert summary["readout_source"] == "estimate" and abs(summary["readout"] - 0.62) <= 0.05, summary
    assert any("across the clip" in n or "whole clip" in n for n in summary["notes"]), summary["notes"]
    told = rsfix.correct_video(steady_then_shaky, out, method="flow", readout="20ms", overwrite=True)
    assert told["readout_source"] == "user" and abs(told["readout"] - 0.6) < 1e-6
    with pytest.raises(ValueError, match="exists"):
        rsfix.correct_video(steady_then_shaky, out, method="flow", readout=0.5)
    with pytest.raises(ValueError, match="is the input"):
        rsfix.correct_video(steady_then_shaky, steady_then_shaky, method="flow", overwrite=True)
    assert "correct_video" in dir(rsfix)


def test_a_walks_tremor_is_not_read_as_a_readout_near_zero_from_a_file(tmp_path) -> None:
    """A realistic walk at 0.69 (sway, tremor at several frequencies, bob; parallax), read from a
    file: the shake fit's best readout in a wide run was 0.07, and its profile excluded other
    readouts strongly enough (STRONG_T) that 0.07 was reported and the video corrected with it.
    Near 0 a shake cannot be told from a faster one (LOW_ALIASES), so that is no answer: smooth
    motion then reads 0.68-0.70."""
    from rsfix.methods.readout import correction_readout
    from rsfix.pipeline.readout_pass import estimate_file_readout

    frames = list(render_clip(9520, "walk", 32, width=640, height=480, gamma=0.69, textures="val", truth=False)["rs"])
    est = estimate_file_readout(_write(tmp_path / "walk.mkv", frames)).estimate
    used, _ = correction_readout(est, video=True)
    assert used >= 0.3 and est.interval[0] <= 0.69 <= est.interval[1], est
