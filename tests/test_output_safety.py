"""rsfix never deletes or overwrites what it was not asked to write: inputs, the user's other
files, folders that hold inputs. Every case here lost data before the fix."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from media import make_clip
from typer.testing import CliRunner

from rsfix.cli.main import app
from rsfix.video.folder import MANIFEST, StagedFolder

runner = CliRunner()
FLOW = ("--method", "flow", "-q")


def invoke(*args: str):
    return runner.invoke(app, list(args))


def refused(r) -> str:
    """The single stderr line of a refused command (exit 1, no traceback)."""
    assert r.exit_code == 1, r.output
    assert "Traceback" not in r.output
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("rsfix: error:"), r.stderr
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def visible(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_clip(tmp_path_factory.mktemp("src") / "clip.mp4", size="96x64", frames=6)


@pytest.fixture()
def videos(tmp_path: Path, clip: Path) -> Path:
    """videos/clip.mp4 and videos/keep.txt, the issue's reproduction."""
    d = tmp_path / "videos"
    d.mkdir()
    (d / "clip.mp4").write_bytes(clip.read_bytes())
    (d / "keep.txt").write_text("precious")
    return d


@pytest.fixture()
def shots(tmp_path: Path, clip: Path) -> Path:
    """a/shots/ (6 PNG frames) and a/notes.txt."""
    shots = tmp_path / "a" / "shots"
    shots.parent.mkdir()
    assert invoke("correct", str(clip), "-o", str(shots / "f%02d.png"), *FLOW).exit_code == 0
    (shots / MANIFEST).unlink()  # the user's own frames now, not rsfix's
    (tmp_path / "a" / "notes.txt").write_text("notes")
    return shots


def test_force_into_the_folder_that_holds_the_input_deletes_nothing(videos: Path) -> None:
    before = snapshot(videos)
    line = refused(invoke("correct", str(videos / "clip.mp4"), "-o", f"{videos}/", "--force", *FLOW))
    assert "overwrite the input" in line and "--name" in line
    assert snapshot(videos) == before
    # A name template gives the output its own name next to the input.
    r = invoke("correct", str(videos / "clip.mp4"), "-o", f"{videos}/", "--name", "{stem}_rsfix{ext}", "--force", *FLOW)
    assert r.exit_code == 0, r.output
    assert visible(videos) == ["clip.mp4", "clip_rsfix.mp4", "keep.txt"]
    assert {k: v for k, v in snapshot(videos).items() if k != "clip_rsfix.mp4"} == before


def test_frames_into_a_parent_or_child_of_the_input_folder_is_refused(shots: Path) -> None:
    a = shots.parent
    before = snapshot(a)
    assert "contains the input folder" in refused(invoke("frames", str(shots), "-o", str(a), "--force", *FLOW))
    assert "lies inside the input folder" in refused(
        invoke("frames", str(shots), "-o", str(shots / "out"), "--force", *FLOW)
    )
    assert "is the input folder" in refused(invoke("frames", str(shots), "-o", str(shots), "--force", *FLOW))
    assert snapshot(a) == before


def test_output_dot(shots: Path, clip: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    a = shots.parent
    monkeypatch.chdir(a)
    before = snapshot(a)
    assert "contains the input folder" in refused(invoke("frames", "shots", "-o", ".", "--force", *FLOW))
    # A video from elsewhere into '.': written next to the user's files, nothing else touched.
    r = invoke("correct", str(clip), "-o", ".", "--force", *FLOW)
    assert r.exit_code == 0, r.output
    assert visible(a) == ["clip.mp4", "notes.txt", "shots"]
    assert "overwrite the input" in refused(invoke("correct", "clip.mp4", "-o", ".", "--force", *FLOW))
    # Frames from elsewhere into '.': beside the user's files, no traceback, no leftovers.
    monkeypatch.chdir(shots)
    other = a.parent / "other"
    r = invoke("frames", str(shots), "-o", str(other), *FLOW)
    assert r.exit_code == 0, r.output
    monkeypatch.chdir(a)
    r = invoke("frames", str(other), "-o", ".", "--force", *FLOW)
    assert r.exit_code == 0, r.output
    assert {k: v for k, v in snapshot(a).items() if not k.startswith("f0") and k != MANIFEST and k != "clip.mp4"} == {
        k: v for k, v in before.items()
    }
    assert not [p for p in a.iterdir() if p.name.startswith(".") and p.name != MANIFEST]


def test_force_overwrites_only_this_runs_frames_and_stale_frames_only_if_rsfix_wrote_them(
    clip: Path, tmp_path: Path
) -> None:
    out = tmp_path / "seq"
    out.mkdir()
    (out / "f99.png").write_bytes(b"the user's own frame-like file")
    (out / "readme.txt").write_text("mine")
    long_clip = make_clip(tmp_path / "long.mp4", size="96x64", frames=9)
    assert invoke("correct", str(long_clip), "-o", str(out / "f%02d.png"), *FLOW).exit_code == 0
    assert visible(out) == [f"f{i:02d}.png" for i in range(9)] + ["f99.png", "readme.txt"]
    # Without --force nothing is replaced.
    assert "--force" in refused(invoke("correct", str(clip), "-o", str(out / "f%02d.png"), *FLOW))
    # A shorter run with --force: frames 6-8 of the earlier run go, the user's files stay.
    (out / "f07.png").write_bytes(b"edited by the user since")
    assert invoke("correct", str(clip), "-o", str(out / "f%02d.png"), "--force", *FLOW).exit_code == 0
    assert visible(out) == [f"f{i:02d}.png" for i in range(6)] + ["f07.png", "f99.png", "readme.txt"]
    assert (out / "f07.png").read_bytes() == b"edited by the user since"
    assert (out / "f99.png").read_bytes() == b"the user's own frame-like file"
    assert sorted(json.loads((out / MANIFEST).read_text())["files"]) == [f"f{i:02d}.png" for i in range(6)]


def test_output_kinds(clip: Path, shots: Path, tmp_path: Path) -> None:
    # -o DIR/ with one input: DIR/<name> in the input's container (not a PNG sequence).
    r = invoke("correct", str(clip), "-o", f"{tmp_path}/one/", *FLOW)
    assert r.exit_code == 0, r.output
    assert visible(tmp_path / "one") == ["clip.mp4"]
    # A folder input into DIR/: a folder of images under its own name.
    assert invoke("correct", str(shots), "-o", f"{tmp_path}/imgs/", *FLOW).exit_code == 0
    assert visible(tmp_path / "imgs" / "shots") == visible(shots)
    # One file for several inputs, or stdout for several, is an error.
    other = make_clip(tmp_path / "b.mp4", size="96x64", frames=4)
    assert "cannot go to one file" in refused(
        invoke("correct", str(clip), str(other), "-o", str(tmp_path / "o.mp4"), *FLOW)
    )
    assert not (tmp_path / "o.mp4").exists()
    assert "standard output" in refused(invoke("correct", str(clip), str(other), "-o", "-", *FLOW))
    # Two inputs with the same name would land on one output.
    twin = tmp_path / "twin"
    twin.mkdir()
    (twin / "clip.mp4").write_bytes(clip.read_bytes())
    assert "both" in refused(invoke("correct", str(clip), str(twin / "clip.mp4"), "-o", f"{tmp_path}/out/", *FLOW))
    assert "a frame number pattern" in refused(invoke("correct", str(clip), "-o", str(tmp_path / "x.png"), *FLOW))


def test_skip_existing_resumes_a_batch(clip: Path, tmp_path: Path) -> None:
    other = make_clip(tmp_path / "b.mp4", size="96x64", frames=4)
    out = tmp_path / "fixed"
    assert invoke("correct", str(clip), "-o", f"{out}/", *FLOW).exit_code == 0
    first = (out / "clip.mp4").read_bytes()
    assert "--skip-existing" in refused(invoke("correct", str(clip), str(other), "-o", f"{out}/", *FLOW))
    r = invoke("correct", str(clip), str(other), "-o", f"{out}/", "--skip-existing", "--json", "--method", "flow")
    assert r.exit_code == 0, r.output
    status = {Path(m["input"]).name: m["status"] for m in json.loads(r.stdout)}
    assert status == {"clip.mp4": "skipped", "b.mp4": "ok"}
    assert (out / "clip.mp4").read_bytes() == first and (out / "b.mp4").exists()


def test_flow_folder_is_checked_like_an_output(shots: Path, clip: Path, tmp_path: Path) -> None:
    before = snapshot(shots.parent)
    assert "input folder" in refused(
        invoke("frames", str(shots), "-o", str(tmp_path / "o"), "--flow-dir", str(shots), "--force", *FLOW)
    )
    mine = tmp_path / "flows"
    mine.mkdir()
    (mine / "keep.txt").write_text("mine")
    assert "flow folder" in refused(
        invoke("correct", str(clip), "-o", str(tmp_path / "o.mp4"), "--flow-dir", str(mine), *FLOW)
    )
    r = invoke("correct", str(clip), "-o", str(tmp_path / "o.mp4"), "--flow-dir", str(mine), "--force", *FLOW)
    assert r.exit_code == 0, r.output
    assert (mine / "keep.txt").read_text() == "mine" and (mine / "flow.json").exists()
    assert snapshot(shots.parent) == before


def test_staged_folder_abort_and_commit(tmp_path: Path) -> None:
    d = tmp_path / "d"
    d.mkdir()
    (d / "a.txt").write_text("user")
    staged = StagedFolder(d)
    staged.path("b.txt").write_text("new")
    assert not (d / "b.txt").exists()  # nothing appears before commit
    staged.abort()
    assert sorted(os.listdir(d)) == ["a.txt"]
    staged = StagedFolder(d)
    staged.path("b.txt").write_text("new")
    staged.commit()
    assert sorted(os.listdir(d)) == [MANIFEST, "a.txt", "b.txt"]
    with pytest.raises(Exception, match="exists"):
        StagedFolder(d).path("a.txt")
    fresh = StagedFolder(tmp_path / "new")
    fresh.path("x.txt").write_text("x")
    assert not (tmp_path / "new").exists()
    fresh.commit()
    assert sorted(os.listdir(tmp_path / "new")) == [MANIFEST, "x.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d", "new"]


def test_a_batch_keeps_going_past_bad_inputs_and_reports_every_one(clip: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.mp4"
    bad.write_text("not a video")
    good = tmp_path / "good.mp4"
    good.write_bytes(clip.read_bytes())
    out = tmp_path / "fixed"
    r = invoke(
        "correct", str(bad), str(good), str(tmp_path / "missing.mp4"), "-o", f"{out}/", "--json", "--method", "flow"
    )
    assert r.exit_code == 1 and "Traceback" not in r.output
    errors = [x for x in r.stderr.splitlines() if x.startswith("rsfix: error:")]
    assert len(errors) == 2 and "bad.mp4" in errors[0] and "missing.mp4" in errors[1]
    status = {Path(m["input"]).name: m["status"] for m in json.loads(r.stdout)}
    assert status == {"bad.mp4": "failed", "good.mp4": "ok", "missing.mp4": "failed"}
    assert visible(out) == ["good.mp4"]
    # --fail-fast stops at the first failure (bad.mp4 sorts first): good.mp4 is not done.
    r = invoke("correct", str(bad), str(good), "-o", f"{tmp_path}/ff/", "--fail-fast", "--method", "flow")
    assert r.exit_code == 1 and visible(tmp_path / "ff") == []
    assert "1 of 2 inputs failed; --fail-fast left 1 untried" in r.stderr, r.stderr


def test_the_overwrite_hint_works_and_options_that_would_be_ignored_are_refused(videos: Path, tmp_path: Path) -> None:
    clip = videos / "clip.mp4"
    line = refused(invoke("correct", str(clip), "-o", str(clip), *FLOW))
    assert "-o DIR/ --name" in line  # --name alone would not apply to a file output
    # A wrong command line: one line and exit 2 (docs/cli.md, "Errors").
    r = invoke("correct", str(clip), "-o", str(tmp_path / "o.mp4"), "--name", "{stem}_x{ext}", *FLOW)
    assert r.exit_code == 2 and "--name applies to -o DIR/" in r.stderr and r.stderr.count("\n") == 1
    r = invoke("correct", str(clip), "-o", str(tmp_path / "o.mp4"), "--fps", "25", *FLOW)
    assert r.exit_code == 2 and "image-folder" in r.stderr and r.stderr.count("\n") == 1
    assert not (tmp_path / "o.mp4").exists()


def _signal_after(real, signum: int):
    """``real`` wrapped so that ``signum`` arrives the moment it returns: the window between a
    temporary file's creation and its owner recording it, where CI once left a file behind."""

    def call(*args, **kwargs):
        result = real(*args, **kwargs)
        os.kill(os.getpid(), signum)
        return result

    return call


@pytest.mark.parametrize("signame,code", [("SIGINT", 130), ("SIGTERM", 143)])
@pytest.mark.parametrize(
    "where",
    ["rsfix.video.writer.reserve_temp_path", "rsfix.video.folder.reserve_temp_path", "rsfix.pipeline.job.open_sink"],
)
def test_a_signal_just_after_a_temporary_file_is_made_leaves_nothing(
    clip: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, where: str, signame: str, code: int
) -> None:
    import importlib
    import signal
    import threading

    assert threading.current_thread() is threading.main_thread()  # where handlers run
    module, name = where.rsplit(".", 1)
    monkeypatch.setattr(
        importlib.import_module(module),
        name,
        _signal_after(getattr(importlib.import_module(module), name), getattr(signal, signame)),
    )
    out = tmp_path / "out"
    out.mkdir()
    r = invoke("correct", str(clip), "-o", str(out / "o.mp4"), "--flow-dir", str(out / "flows"), *FLOW)
    assert r.exit_code == code, r.output
    assert "Traceback" not in r.output
    assert list(out.iterdir()) == []  # neither the temporary video nor the staged flow folder
