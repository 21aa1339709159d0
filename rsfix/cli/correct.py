"""``rsfix correct`` (videos, image folders, stdin/stdout) and ``rsfix frames`` (folder to folder).

The commands only parse options, plan and check the outputs (:mod:`rsfix.cli.paths`), build
the method by name (:func:`rsfix.methods.registry.build_corrector`), run each job
(:func:`rsfix.pipeline.job.correct_job`) and report (:mod:`rsfix.cli.report`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer

from rsfix.cli import report
from rsfix.cli.common import EXIT_USAGE, PlainHelp, Precision, UserError, cli_errors, parse_fps
from rsfix.cli.options import (
    P_ENCODE,
    P_OUTPUT,
    BatchOpt,
    DeviceOpt,
    FlowDirOpt,
    FocalOpt,
    ForceOpt,
    FramesJsonOpt,
    FramesSkipOpt,
    JsonOpt,
    KeepGoingOpt,
    Method,
    MethodOpt,
    NameOpt,
    PrecisionOpt,
    ProgressOpt,
    Quality,
    QualityOpt,
    QuietOpt,
    RawFlowOpt,
    ReadoutOpt,
    SaveFlowOpt,
    ScanOpt,
    SkipOpt,
    Target,
    TargetOpt,
    ThreadsOpt,
    WeightsOpt,
)
from rsfix.pipeline.scan import Scan
from rsfix.video.reader import STDIO

if TYPE_CHECKING:
    from rsfix.methods.base import Corrector
    from rsfix.methods.readout import ReadoutSpec
    from rsfix.methods.registry import MethodOptions
    from rsfix.pipeline.job import Job, JobOptions


@dataclass
class Settings:
    """What the commands hand the job loop: the method by name and its options, how to run and
    write each job, and how to report."""

    method: str
    options: "MethodOptions"
    job: "JobOptions"
    readout: "ReadoutSpec | None" = None  # auto or milliseconds: resolved per input (else options.readout)
    batch_size: str = "auto"
    threads: int = 0
    as_json: bool = False
    quiet: bool = False
    progress: bool = False
    keep_going: bool = True


def _settings(
    method: Method,
    weights: Path | None,
    readout: str,
    target: Target,
    focal_px: float | None,
    device: str,
    precision: Precision,
    scan: Scan,
    *,
    quality: Quality = Quality.balanced,
    batch_size: str,
    threads: int,
    raw_flow: bool,
    force: bool,
    as_json: bool,
    quiet: bool,
    progress: bool,
    keep_going: bool = True,
    fps: str | None = None,
    allow_truncated: bool = False,
    encoding: Any = None,
) -> Settings:
    from rsfix.methods.readout import ReadoutSpec, parse_readout
    from rsfix.methods.registry import MethodOptions
    from rsfix.pipeline.job import JobOptions
    from rsfix.pipeline.sinks import Encoding

    try:
        parsed = parse_readout(readout)
    except ValueError as e:
        raise UserError(str(e), EXIT_USAGE) from None
    spec = parsed if isinstance(parsed, ReadoutSpec) else None

    rate = parse_fps(fps)
    options = MethodOptions(
        weights=weights,
        readout=1.0 if spec is not None else parsed,
        target=target.value,
        focal_px=focal_px,
        device=device,
        precision=precision.value,
        quality=quality.value,
    )
    job = JobOptions(
        encoding=encoding or Encoding(),
        overwrite=force,
        fps=rate,
        allow_truncated=allow_truncated,
        raw_flow=raw_flow,
        scan=Scan(scan),
        lookahead=spec.lookahead if spec is not None else 0,
    )
    return Settings(
        method.value,
        options,
        job,
        readout=spec,
        batch_size=batch_size,
        threads=threads,
        as_json=as_json,
        quiet=quiet,
        progress=progress,
        keep_going=keep_going,
    )


def build(s: Settings) -> tuple[Any, int, list[str]]:
    """The corrector (or, for ``--readout auto`` / ``NNms``, a builder that makes one per input
    from its first frames), the batch size and notes for every summary; UserError on failure."""
    batch = _batch_size(s.batch_size)
    # With --readout auto / NNms the readout is resolved per input; a method that cannot run
    # at all still fails here, before any input is read.
    corrector = _build_one(s, 1.0 if s.readout is not None else s.options.readout)
    from rsfix.methods.registry import METHODS

    _set_threads(s.threads, METHODS[corrector.name].learned)
    if s.readout is not None:
        if not METHODS[corrector.name].learned:
            return _per_input(s), batch or 1, []
        if s.readout.ms is not None:
            raise UserError(
                f"{corrector.name} is trained for readout 1.0 only; a readout in ms is for the flow methods"
            )
        notes = [f"{corrector.name} is trained for readout 1.0: --readout auto uses 1.0"]
    else:
        notes = []
    if batch is None:
        # On CPU one pair already keeps both cores busy (measured: larger batches gain nothing).
        batch = 8 if str(corrector.device).startswith(("cuda", "mps")) else 1
    return corrector, batch, notes


def _set_threads(requested: int, learned: bool) -> None:
    """CPU threads of OpenCV and PyTorch: ``--threads N`` sets both; by default OpenCV gets the
    cores other processes leave free, and PyTorch as many for a learned method but one for the
    flow methods, whose small torch steps (the wobble fit) ran 3x slower with two threads
    beside the pipeline's decode, encode and OpenCV threads (docs/performance.md, "Threads")."""
    import cv2
    import torch

    from rsfix.methods.device import free_cores

    free = requested or free_cores()
    cv2.setNumThreads(free)
    torch.set_num_threads(requested or (free if learned else 1))


def _build_one(s: Settings, readout: float) -> "Corrector":
    from dataclasses import replace

    from rsfix.methods.registry import MethodError, build_corrector

    try:
        return build_corrector(s.method, **vars(replace(s.options, readout=readout)))
    except MethodError as e:
        raise UserError(str(e)) from None


def _per_input(s: Settings) -> Any:
    """A :data:`rsfix.pipeline.job.CorrectorFor` that resolves ``--readout`` for each input: a
    file by a pass over the whole clip, a pipe or an image folder from its first frames."""
    from rsfix.pipeline.videos import readout_corrector_for

    make = readout_corrector_for(lambda value: _build_one(s, value), s.readout, s.job.scan, s.options.focal_px)  # type: ignore[arg-type]

    def checked(head: Any, info: Any, src: str) -> Any:
        try:
            return make(head, info, src)
        except ValueError as e:
            raise UserError(str(e)) from None

    return checked


def _batch_size(text: str) -> int | None:
    """``--batch-size``: None for auto, else a positive integer (UserError otherwise)."""
    if text == "auto":
        return None
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise UserError(f"--batch-size must be 'auto' or a positive integer, got {text!r}", EXIT_USAGE)
    return n


def _check_terminals(jobs: list["Job"]) -> None:
    """Refuse to read video from a terminal or to write binary video onto one."""
    if any(j.src == STDIO for j in jobs) and sys.stdin.isatty():
        raise UserError(
            "INPUT is '-' but standard input is a terminal; pipe a video in (cat in.mp4 | rsfix correct - ...)"
        )
    if any(j.kind == "stdout" for j in jobs) and sys.stdout.isatty():
        raise UserError(
            "OUTPUT is '-' but standard output is a terminal; pipe it on (... -o - | ffplay -) or give a file"
        )


def _run_one(job: "Job", corrector: Any, s: Settings, batch: int) -> tuple[Any, "Corrector"]:
    """Correct one job (stats, the corrector that ran); UserError with one line for anything
    wrong with its input or output."""
    from dataclasses import replace

    from rsfix.pipeline.job import correct_job
    from rsfix.pipeline.stream import SequenceTooShortError
    from rsfix.video import TruncatedVideoError, VideoError

    try:
        bar = report.progress_bar(not s.quiet and (s.progress or sys.stderr.isatty()))
        return correct_job(job, corrector, replace(s.job, batch_size=batch), progress=bar)
    except SequenceTooShortError as e:
        raise UserError(f"{job.src}: {e}") from None
    except TruncatedVideoError as e:
        raise UserError(f"{e}; nothing was written (use --allow-truncated to correct the readable part)") from None
    except VideoError as e:
        raise UserError(str(e)) from None


def run_jobs(jobs: list["Job"], s: Settings, single: bool) -> None:
    """Build the method once, then correct every job. A failed input of a batch is reported and
    the rest go on (unless ``s.keep_going`` is off); ``typer.Exit(1)`` at the end if any failed.
    A single input's failure is its one error line."""
    from rsfix.cli.common import EXIT_FAILURE

    _check_terminals(jobs)
    summaries: list[dict[str, Any]] = []
    built: tuple[Any, int, list[str]] | None = None
    for job in jobs:
        if job.skip is not None:
            summaries.append(report.skipped(job))
            continue
        try:
            if job.error is not None:
                raise UserError(job.error)
            built = built or build(s)
            runner, batch, notes = built
            stats, corrector = _run_one(job, runner, s, batch)
            stats.notes[:0] = notes
            if "readout_source" not in stats.details:
                # A number given with --readout, or a learned method's fixed 1.0.
                stats.details["readout_source"] = "user" if s.readout is None else "fallback"
            summaries.append(report.job_summary(job, stats, corrector.describe(), batch))
        except UserError as e:
            if single:
                raise
            summaries.append(report.failed(job, str(e)))
            if not s.keep_going:
                break
        except BrokenPipeError:
            # The reader of stdout went away (`-o - | head`): end quietly with 141 as filters
            # do, but a --json summary still goes to stderr, saying where it stopped.
            if s.as_json:
                stop = {"input": job.src, "output": job.dst, "status": "stopped", "reason": "stdout was closed"}
                report.report([*summaries, stop], as_json=True, quiet=s.quiet, stdout_has_video=True, single=single)
            raise
    if not jobs and not s.quiet:
        typer.echo("no inputs to process in this shard", err=True)
    report.report(
        summaries,
        as_json=s.as_json,
        quiet=s.quiet,
        stdout_has_video=any(j.kind == "stdout" for j in jobs),
        single=single,
    )
    failures = sum(m["status"] == "failed" for m in summaries)
    if failures:
        if not s.quiet:
            untried = len(jobs) - len(summaries)
            left = f"; --fail-fast left {untried} untried" if untried else ""
            typer.echo(f"rsfix: {failures} of {len(jobs)} inputs failed{left}", err=True)
        raise typer.Exit(EXIT_FAILURE)


def parse_shard(text: str | None) -> tuple[int, int] | None:
    """'i/n' (0 <= i < n) -> (i, n); None -> None."""
    if text is None:
        return None
    try:
        i_s, n_s = text.split("/")
        i, n = int(i_s), int(n_s)
    except ValueError:
        raise UserError(f"--shard must look like i/n with 0 <= i < n (e.g. 0/4), got {text!r}", EXIT_USAGE) from None
    if n < 1 or not 0 <= i < n:
        raise UserError(f"--shard must look like i/n with 0 <= i < n (e.g. 0/4), got {text!r}", EXIT_USAGE)
    return i, n


def correct(
    inputs: Annotated[
        list[str], typer.Argument(help="Video file(s), image folder(s), or - for stdin.", show_default=False)
    ],
    output: Annotated[
        str,
        typer.Option(
            "--output",
            "-o",
            help=(
                "FILE.mp4 (container from the suffix), DIR/ (one output per input, see --name), DIR/%06d.png "
                "(an image sequence), or - for stdout (Matroska)."
            ),
            show_default=False,
        ),
    ],
    method: MethodOpt = Method.auto,
    weights: WeightsOpt = None,
    scan: ScanOpt = Scan.top_to_bottom,
    readout: ReadoutOpt = "auto",
    target: TargetOpt = Target.first,
    focal_px: FocalOpt = None,
    quality: QualityOpt = Quality.balanced,
    device: DeviceOpt = "auto",
    precision: PrecisionOpt = Precision.auto,
    batch_size: BatchOpt = "auto",
    threads: ThreadsOpt = 0,
    codec: Annotated[
        str,
        typer.Option(
            help="Video encoder (ffmpeg name); auto: libx265 (10-bit) for 10-bit inputs, else libx264.",
            rich_help_panel=P_ENCODE,
        ),
    ] = "auto",
    crf: Annotated[
        int,
        typer.Option(help="Constant rate factor (lower = better, 18 ~ visually lossless).", rich_help_panel=P_ENCODE),
    ] = 18,
    preset: Annotated[str, typer.Option(help="Encoder speed preset (x264/x265).", rich_help_panel=P_ENCODE)] = "medium",
    pix_fmt: Annotated[
        str,
        typer.Option(
            "--pix-fmt",
            help=(
                "Output pixel format; auto: yuv420p10le for 10-bit inputs, else yuv420p (odd sizes are padded "
                "by one pixel)."
            ),
            rich_help_panel=P_ENCODE,
        ),
    ] = "auto",
    fps: Annotated[
        Optional[str],
        typer.Option(help="Frame rate of image-folder inputs (e.g. 30000/1001; default 30).", rich_help_panel=P_ENCODE),
    ] = None,
    save_flow: SaveFlowOpt = False,
    flow_dir: FlowDirOpt = None,
    raw_flow: RawFlowOpt = False,
    name: NameOpt = "{stem}{ext}",
    shard: Annotated[
        Optional[str],
        typer.Option(
            "--shard",
            help="Process only shard i of n (0-based, e.g. 2/8) of the sorted inputs, for job arrays.",
            rich_help_panel=P_OUTPUT,
        ),
    ] = None,
    skip_existing: SkipOpt = False,
    keep_going: KeepGoingOpt = True,
    allow_truncated: Annotated[
        bool,
        typer.Option(
            "--allow-truncated",
            help="Correct the readable part of a truncated video instead of failing.",
            rich_help_panel=P_OUTPUT,
        ),
    ] = False,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
    progress: ProgressOpt = False,
    force: ForceOpt = False,
) -> None:
    """Correct rolling shutter in videos or image sequences.

    Output frame i is the global-shutter image at the first scanline of input frame i, made from
    frames (i-1, i); frame 0 from the pair (0, 1). Frame times, every audio and subtitle track,
    rotation, colour tags and bit depth are kept. rsfix never writes over an input, and --force
    replaces only the files this run writes.
    """
    from rsfix.cli.paths import plan
    from rsfix.pipeline.sinks import Encoding

    s = _settings(
        method,
        weights,
        readout,
        target,
        focal_px,
        device,
        precision,
        scan,
        quality=quality,
        batch_size=batch_size,
        threads=threads,
        raw_flow=raw_flow,
        force=force,
        as_json=as_json,
        quiet=quiet,
        progress=progress,
        keep_going=keep_going,
        fps=fps,
        allow_truncated=allow_truncated,
        encoding=Encoding(codec=codec, crf=crf, preset=preset, pix_fmt=pix_fmt),
    )
    if fps is not None and inputs and not any(i != STDIO and Path(i).is_dir() for i in inputs):
        raise UserError(
            "--fps sets the frame rate of image-folder inputs; a video keeps its own (drop --fps)", EXIT_USAGE
        )
    jobs = plan(
        inputs,
        output,
        name=name,
        shard=parse_shard(shard),
        flow_dir=flow_dir,
        save_flow=save_flow,
        force=force,
        skip_existing=skip_existing,
    )
    run_jobs(jobs, s, single=len(inputs) == 1 and shard is None)


def frames(
    folder: Annotated[str, typer.Argument(help="Folder of images (natural sort order).", show_default=False)],
    output: Annotated[
        str,
        typer.Option(
            "--output",
            "-o",
            help="Output folder: same file names and formats (other files there are left alone).",
            show_default=False,
        ),
    ],
    method: MethodOpt = Method.auto,
    weights: WeightsOpt = None,
    scan: ScanOpt = Scan.top_to_bottom,
    readout: ReadoutOpt = "auto",
    target: TargetOpt = Target.first,
    focal_px: FocalOpt = None,
    quality: QualityOpt = Quality.balanced,
    device: DeviceOpt = "auto",
    precision: PrecisionOpt = Precision.auto,
    batch_size: BatchOpt = "auto",
    threads: ThreadsOpt = 0,
    save_flow: SaveFlowOpt = False,
    flow_dir: FlowDirOpt = None,
    raw_flow: RawFlowOpt = False,
    skip_existing: FramesSkipOpt = False,
    as_json: FramesJsonOpt = False,
    quiet: QuietOpt = False,
    progress: ProgressOpt = False,
    force: ForceOpt = False,
) -> None:
    """Correct an image sequence: image folder in, image folder out (same names, same format)."""
    from rsfix.cli.paths import plan

    if folder == STDIO or not Path(folder).is_dir():
        raise UserError(f"{folder}: not a folder (rsfix frames takes a folder of images; use rsfix correct for videos)")
    s = _settings(
        method,
        weights,
        readout,
        target,
        focal_px,
        device,
        precision,
        scan,
        quality=quality,
        batch_size=batch_size,
        threads=threads,
        raw_flow=raw_flow,
        force=force,
        as_json=as_json,
        quiet=quiet,
        progress=progress,
    )
    jobs = plan(
        [folder],
        output,
        command="frames",
        flow_dir=flow_dir,
        save_flow=save_flow,
        force=force,
        skip_existing=skip_existing,
    )
    run_jobs(jobs, s, single=True)


def register(app: typer.Typer) -> None:
    app.command("correct", no_args_is_help=True, cls=PlainHelp)(cli_errors(correct))
    app.command("frames", no_args_is_help=True, cls=PlainHelp)(cli_errors(frames))
