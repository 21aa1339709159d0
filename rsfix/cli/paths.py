"""Where each input's output goes, checked before any work starts: rsfix never writes over an
input and never replaces a file it was not asked to write.

``rsfix correct IN... -o OUTPUT``:

- ``-``: standard output (Matroska), one input;
- ``FILE.mp4`` (any video suffix): one input;
- ``DIR/%06d.png`` (a printf pattern with ``d``): one input as an image sequence;
- ``DIR/`` (a trailing slash, an existing folder, or a name without a suffix): a folder of
  per-input outputs, each named by ``--name`` (default ``{stem}{ext}``: the input's name and
  container; an image-folder input gives a folder of images under its own name).

``rsfix frames INDIR -o OUTDIR``: OUTDIR is the image sequence, with INDIR's file names.

Checks (:func:`plan`), with or without ``--force``: no output may be an input; no image
folder written may be, contain or lie inside an input folder, or receive a name that is an
input; no two inputs may share an output. An existing output needs ``--force`` (or is left
alone with ``--skip-existing``).
"""

from __future__ import annotations

import os
import string
from dataclasses import replace
from pathlib import Path

from rsfix.cli.common import EXIT_USAGE, UserError
from rsfix.pipeline.job import Job
from rsfix.pipeline.sinks import frame_name, has_frame_pattern, pattern_regex
from rsfix.video.images import IMAGE_EXTENSIONS as IMAGE_SUFFIXES
from rsfix.video.reader import STDIO

VIDEO_SUFFIXES = frozenset({".mp4", ".mkv", ".mov", ".avi", ".webm", ".m4v", ".y4m", ".ts", ".mxf", ".nut"})
# Suffixes the writer can produce (a y4m cannot hold an encoded stream: its outputs become .mp4).
OUTPUT_SUFFIXES = VIDEO_SUFFIXES - {".y4m"}
DEFAULT_NAME = "{stem}{ext}"


def output_kind(output: str) -> str:
    """``stdout``, ``sequence`` (a ``%d`` pattern), ``folder`` or ``file`` for an ``-o`` value."""
    if output == STDIO:
        return "stdout"
    if has_frame_pattern(Path(output).name):
        return "sequence"
    p = Path(output)
    if output.endswith(("/", os.sep)) or p.is_dir() or (not p.exists() and p.suffix == ""):
        return "folder"
    return "file"


def render_name(template: str, src: str) -> str:
    """``--name`` for one input: ``{stem}``, ``{ext}`` (the output container's suffix; empty for
    an image folder) and ``{name}`` (the input's file name); UserError for a bad template."""
    p = Path(src)
    folder = p.is_dir()
    ext = "" if folder else (p.suffix if p.suffix.lower() in OUTPUT_SUFFIXES else ".mp4")
    fields = {"stem": p.name if folder else p.stem, "ext": ext, "name": p.name}
    try:
        used = {f for _, f, _, _ in string.Formatter().parse(template) if f is not None}
        unknown = used - set(fields)
        if unknown:
            raise KeyError(sorted(unknown)[0])
        name = template.format(**fields)
    except (KeyError, ValueError, IndexError) as e:
        raise UserError(f"--name {template!r}: use the fields {{stem}}, {{ext}} and {{name}} ({e})") from None
    if not name or Path(name).name != name or name in (".", ".."):
        raise UserError(f"--name {template!r} gives {name!r} for {src}: it must be a bare file name")
    if not folder and Path(name).suffix.lower() not in OUTPUT_SUFFIXES:
        raise UserError(
            (
                f"--name {template!r} gives {name!r} for {src}: it needs a video suffix "
                f"({', '.join(sorted(OUTPUT_SUFFIXES))})"
            )
        )
    return name


def _inside(a: Path, b: Path) -> bool:
    """Whether resolved path ``a`` is ``b`` or lies inside it."""
    return a == b or b in a.parents


def _check_writable(dst: Path, make_parents: bool = False) -> None:
    """UserError unless ``dst`` can be created: its folder exists (or, with ``make_parents``,
    its nearest existing ancestor) and is writable."""
    parent = dst.parent if not dst.is_dir() else dst
    if make_parents:
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{dst}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise UserError(f"{dst}: cannot write in {parent} (permission denied)")


def _image_folder_conflict(folder: Path, names: list[str] | None, pattern: str | None, force: bool) -> str | None:
    """Why writing these frame names into ``folder`` needs --force (an existing name), or None."""
    if not folder.is_dir():
        return None
    # A pattern's frame count is not known before decoding: its first frame stands for an
    # earlier run here (the writer refuses any later name that exists, before replacing anything).
    names = names if names is not None else [frame_name(pattern or "", 0)]
    hit = next((n for n in names if (folder / n).exists()), None)
    return None if hit is None or force else f"{folder / hit}: exists (use --force to overwrite, or --skip-existing)"


def _input_names(src: str) -> list[str] | None:
    """The image names of a folder input (what an image output of it is named), else None."""
    if src == STDIO or not Path(src).is_dir():
        return None
    from rsfix.video.images import list_images

    return [p.name for p in list_images(Path(src))]


def plan(
    inputs: list[str],
    output: str,
    *,
    command: str = "correct",
    name: str = DEFAULT_NAME,
    shard: tuple[int, int] | None = None,
    flow_dir: Path | None = None,
    save_flow: bool = False,
    force: bool = False,
    skip_existing: bool = False,
) -> list[Job]:
    """The jobs of one command line, after every check (UserError with one line on the first problem).

    ``command`` ``frames`` makes OUTPUT the image folder itself. Inputs are sorted and
    sharded (``(i, n)``: every n-th from the i-th). A missing input becomes a job with
    ``error`` set (the batch goes on without it); an existing output with ``skip_existing``
    a job with ``skip`` set.
    """
    if not inputs:
        raise UserError("no INPUT given")
    if force and skip_existing:
        raise UserError("--force and --skip-existing contradict each other; choose one", EXIT_USAGE)
    if STDIO in inputs and len(inputs) > 1:
        raise UserError("'-' (stdin) can only be the single INPUT")
    if len(set(inputs)) != len(inputs):
        raise UserError("an INPUT is given twice")
    kind = "folder" if command == "frames" else output_kind(output)
    several = len(inputs) > 1 or shard is not None
    if several and kind != "folder":
        what = {"stdout": "standard output", "sequence": "one image sequence", "file": "one file"}[kind]
        raise UserError(
            f"{output}: {len(inputs)} inputs (or --shard) cannot go to {what}; give a folder, e.g. -o fixed/"
        )
    if name != DEFAULT_NAME and kind != "folder":
        raise UserError(
            f"--name applies to -o DIR/ (one output per input); -o {output} names the output itself", EXIT_USAGE
        )
    if kind == "folder" and STDIO in inputs and command == "correct":
        raise UserError("stdin has no name to put in an output folder; give an output file (-o out.mkv) or -o -")
    ordered = sorted(inputs)
    mine = ordered if shard is None else ordered[shard[0] :: shard[1]]
    jobs = [_job(src, output, kind, command, name) for src in mine]
    jobs = [_with_flow_dir(j, flow_dir, save_flow, several) for j in jobs]
    _check_safety(jobs, inputs, batch_folder=kind == "folder" and command == "correct")
    jobs = [_existing(j, force, skip_existing) for j in jobs]
    if kind == "folder" and command == "correct":
        _make_folder(Path(output))
    return jobs


def _make_folder(folder: Path) -> None:
    """Create the output folder of a batch (and missing parents), as ``mkdir -p`` would."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"{folder}: cannot create the output folder ({e.strerror})") from None


def _job(src: str, output: str, kind: str, command: str, name: str) -> Job:
    missing = src != STDIO and not Path(src).exists()
    if kind == "stdout":
        job = Job(src, STDIO, "stdout")
    elif kind == "file":
        if Path(output).suffix.lower() in IMAGE_SUFFIXES:
            raise UserError(
                f"{output}: an image sequence is named with a frame number pattern, e.g. -o frames/%06d.png"
            )
        if Path(output).suffix.lower() not in OUTPUT_SUFFIXES:
            raise UserError(
                f"{output}: unknown video suffix {Path(output).suffix!r}; use .mp4, .mkv or .mov (or DIR/ for a folder)"
            )
        job = Job(src, output, "video")
    elif kind == "sequence":
        pattern = Path(output).name
        if Path(frame_name(pattern, 0)).suffix.lower() not in IMAGE_SUFFIXES:
            raise UserError(f"{output}: an image sequence needs an image suffix ({', '.join(sorted(IMAGE_SUFFIXES))})")
        job = Job(src, str(Path(output).parent), "images", pattern=pattern)
    elif command == "frames":
        job = Job(src, output, "images")
    else:
        folder = Path(output)
        if missing:  # no name to render; the batch reports it and goes on
            return Job(src, str(folder / Path(src).name), "video", error=f"{src}: no such file or folder")
        job = Job(src, str(folder / render_name(name, src)), "images" if Path(src).is_dir() else "video")
    return replace(job, error=f"{src}: no such file or folder") if missing else job


def _with_flow_dir(job: Job, flow_dir: Path | None, save_flow: bool, several: bool) -> Job:
    if flow_dir is None and not save_flow:
        return job
    if flow_dir is None:
        if job.kind == "stdout":
            raise UserError("--save-flow needs --flow-dir DIR when OUTPUT is stdout")
        target = Path(job.dst.rstrip("/" + os.sep) + ".flow")
    else:
        target = flow_dir / (Path(job.dst).name + ".flow") if several else flow_dir
    return replace(job, flow_dir=target)


def _check_safety(jobs: list[Job], inputs: list[str], batch_folder: bool) -> None:
    """Refuse outputs that are, contain or sit inside inputs, and outputs shared by two jobs."""
    ins = [Path(s).resolve() for s in inputs if s != STDIO and Path(s).exists()]
    in_dirs = [p for p in ins if p.is_dir()]
    seen: dict[Path, str] = {}
    for job in jobs:
        targets: list[tuple[Path, str]] = []
        if job.kind == "video":
            targets.append((Path(job.dst), "file"))
        elif job.kind == "images":
            targets.append((Path(job.dst), "folder"))
        if job.flow_dir is not None:
            targets.append((job.flow_dir, "folder"))
        for target, what in targets:
            t = target.resolve()
            if t in ins and what == "file":
                raise UserError(
                    f"{target}: the output would overwrite the input {target}; rsfix never writes over its "
                    "input (choose another output, e.g. -o fixed/, or -o DIR/ --name '{stem}_rsfix{ext}')"
                )
            if what == "folder":
                for d in in_dirs:
                    if _inside(t, d) or _inside(d, t):
                        rel = "is" if t == d else ("lies inside" if _inside(t, d) else "contains")
                        raise UserError(
                            f"{target}: the output folder {rel} the input folder {d}; choose a folder apart from it"
                        )
                if t in ins:
                    raise UserError(f"{target}: is an input file, not a folder to write frames into")
                names = [frame_name(job.pattern, 0)] if job.pattern else (_input_names(job.src) or [])
                hit = next((t / n for n in names if (t / n).resolve() in ins), None)
                if hit is not None:
                    raise UserError(f"{hit}: the output would overwrite an input; write the frames elsewhere")
                if job.pattern:
                    rx = pattern_regex(job.pattern)
                    hit = next((p for p in ins if p.parent == t and rx.fullmatch(p.name)), None)
                    if hit is not None:
                        raise UserError(
                            f"{hit}: the image sequence would overwrite this input; write the frames elsewhere"
                        )
            if t in seen:
                raise UserError(
                    f"{target}: both {seen[t]} and {job.src} would be written there; use --name with {{name}}"
                )
            seen[t] = job.src
        if job.error is None and job.kind in ("video", "images"):
            _check_writable(Path(job.dst), make_parents=batch_folder)
        if job.flow_dir is not None and job.error is None and not job.flow_dir.is_dir():
            _check_writable(job.flow_dir)
        if job.kind == "images" and job.flow_dir is not None and job.flow_dir.resolve() == Path(job.dst).resolve():
            raise UserError(f"{job.flow_dir}: --flow-dir must differ from the output folder")


def _existing(job: Job, force: bool, skip_existing: bool) -> Job:
    """The job, marked skipped when its output exists and ``skip_existing``; UserError when it
    exists and neither that nor ``force`` was given."""
    if job.error is not None or job.kind == "stdout":
        return job
    conflict: str | None = None
    if job.kind == "video" and Path(job.dst).exists():
        if Path(job.dst).is_dir():
            raise UserError(f"{job.dst}: is a folder; give an output file name, or end the folder with /")
        conflict = f"{job.dst}: exists (use --force to overwrite, or --skip-existing)"
    elif job.kind == "images":
        conflict = _image_folder_conflict(Path(job.dst), _input_names(job.src), job.pattern, force)
    if conflict is None and job.flow_dir is not None and job.flow_dir.is_dir() and any(job.flow_dir.iterdir()):
        conflict = (
            f"{job.flow_dir}: the flow folder exists and is not empty (use --force to overwrite, or --skip-existing)"
        )
    if conflict is None or force:
        return job
    if skip_existing:
        return replace(job, skip=f"{job.dst} exists")
    raise UserError(conflict)
