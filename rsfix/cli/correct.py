"""``rsfix correct`` (videos, image folders, stdin/stdout) and ``rsfix frames`` (folder to folder)."""
from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer

from rsfix.cli.common import Precision, UserError, cli_errors
from rsfix.pipeline.scan import Scan

if TYPE_CHECKING:
    from rsfix.cli.paths import Job
    from rsfix.pipeline.job import JobStats
    from rsfix.pipeline.types import Corrector

STDIO = "-"


class Method(str, Enum):
    auto = "auto"
    sunet = "sunet"
    flow = "flow"
    wobble = "wobble"
    hybrid = "hybrid"


class Target(str, Enum):
    first = "first"
    middle = "middle"


P_METHOD, P_COMPUTE, P_ENCODE, P_OUTPUT = "Method", "Compute", "Encoding", "Output and reporting"

# Options shared by `correct` and `frames` (typer reads them from the signature).
MethodOpt = Annotated[Method, typer.Option("--method", "-m", help="sunet (learned), flow (optical flow, no weights), wobble (the flow method with a fitted camera-shake model: fixes vibration jello, 4-6x slower than flow), hybrid (flow refined by a small network; --weights or the shipped rsfix-hybrid.safetensors), or auto: the network --weights is for (SUNet or hybrid) when given, SUNet when the shipped model measured better, else hybrid when its shipped weights measured better than flow, else wobble.", rich_help_panel=P_METHOD)]
WeightsOpt = Annotated[Optional[Path], typer.Option("--weights", "-w", help="Official pre_net_G.pth or rsfix .safetensors (default: the shipped model).", rich_help_panel=P_METHOD)]
ScanOpt = Annotated[Scan, typer.Option("--scan", help="Sensor readout direction; frames are turned so the model sees top-to-bottom, and turned back.", rich_help_panel=P_METHOD)]
ReadoutOpt = Annotated[float, typer.Option("--readout", help="Readout time as a fraction of the frame period, 0 <= r <= 1 (flow method; SUNet is trained for 1.0).", rich_help_panel=P_METHOD)]
TargetOpt = Annotated[Target, typer.Option("--target", help="Time of the output frame: first or middle scanline of the current frame (middle: flow method only).", rich_help_panel=P_METHOD)]
FocalOpt = Annotated[Optional[float], typer.Option("--focal-px", help="Focal length in pixels for the wobble model (default: the frame width, about 53 degrees across; a wrong value costs ~2 dB under vibration).", rich_help_panel=P_METHOD)]
DeviceOpt = Annotated[str, typer.Option("--device", help="auto (CUDA, then MPS, then CPU), cpu, cuda, cuda:N, mps.", rich_help_panel=P_COMPUTE)]
PrecisionOpt = Annotated[Precision, typer.Option("--precision", help="auto: fp16/bf16 on GPU, bf16 on CPUs with AMX, else fp32.", rich_help_panel=P_COMPUTE)]
ThreadsOpt = Annotated[int, typer.Option("--threads", min=0, help="CPU threads for the model (0: PyTorch's default, one per core). On a machine busy with other jobs, 1 is often faster.", rich_help_panel=P_COMPUTE)]
BatchOpt = Annotated[str, typer.Option("--batch-size", help="auto or N pairs per forward pass (auto: fills the GPU, halving on out-of-memory; 1 on CPU).", rich_help_panel=P_COMPUTE)]
SaveFlowOpt = Annotated[bool, typer.Option("--save-flow", help="Also write colour-coded undistortion flows of both frames (into OUTPUT.flow/ unless --flow-dir).", rich_help_panel=P_OUTPUT)]
FlowDirOpt = Annotated[Optional[Path], typer.Option("--flow-dir", help="Folder for --save-flow (implies it).", rich_help_panel=P_OUTPUT)]
RawFlowOpt = Annotated[bool, typer.Option("--raw-flow", help="With --save-flow, also write raw flows as .npy (HxWx2 float32, x then y).", rich_help_panel=P_OUTPUT)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print a JSON summary (stdout, or stderr when stdout carries video).", rich_help_panel=P_OUTPUT)]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar, no notes.", rich_help_panel=P_OUTPUT)]
ProgressOpt = Annotated[bool, typer.Option("--progress", help="Show the progress bar even when stderr is not a terminal.", rich_help_panel=P_OUTPUT)]
ForceOpt = Annotated[bool, typer.Option("--force", "-f", help="Overwrite existing outputs.", rich_help_panel=P_OUTPUT)]


@dataclass
class Settings:
    """Everything a job needs besides its input and output."""

    method: Method
    weights: Path | None
    scan: Scan
    readout: float
    target: Target
    device: str
    precision: Precision
    batch_size: str
    save_flow: bool
    flow_dir: Path | None
    raw_flow: bool
    as_json: bool
    quiet: bool
    progress: bool
    force: bool
    codec: str = "libx264"
    crf: int = 18
    preset: str = "medium"
    pix_fmt: str = "yuv420p"
    fps: str | None = None
    allow_truncated: bool = False
    threads: int = 0
    focal_px: float | None = None
    keep_going: bool = True


# ---------------------------------------------------------------------------- correctors


def _shipped_model_preferred() -> tuple[Path | None, bool]:
    """(shipped weights path or None, whether its model card says it beat the flow method)."""
    from rsfix.predictor import default_weights_path

    path = default_weights_path()
    if path is None or not path.is_file():
        return None, False
    return path, _auto_method(path) == "sunet"


def _metadata(path: Path) -> dict[str, str]:
    """A safetensors file's metadata ({} for anything else, e.g. an official .pth)."""
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(path), framework="pt") as f:
            return dict(f.metadata() or {})
    except (SafetensorError, OSError):
        return {}


def _auto_method(path: Path) -> str | None:
    """The ``auto_method`` a shipped weights file's metadata records (what measured best), if any."""
    return _metadata(path).get("auto_method")


def _is_hybrid_file(path: Path) -> bool:
    """True for weights of the hybrid network (its metadata names the model)."""
    from rsfix.hybrid.corrector import MODEL_NAME

    return _metadata(path).get("model") == MODEL_NAME


HYBRID_WEIGHTS_NAME = "rsfix-hybrid.safetensors"


def shipped_hybrid_weights() -> tuple[Path | None, bool]:
    """(shipped hybrid weights or None, whether their metadata says auto_method=hybrid)."""
    from rsfix.predictor import shipped_file

    path = shipped_file(HYBRID_WEIGHTS_NAME)
    return (path, _auto_method(path) == "hybrid") if path is not None else (None, False)


def _build_hybrid(s: Settings, weights: Path | None) -> tuple["Corrector", dict[str, Any]]:
    if s.readout != 1.0 or s.target is not Target.first:
        raise UserError("the hybrid network is trained for --readout 1.0 and --target first only; use --method flow for other values")
    _check_device(s.device)  # the hybrid runs on the CPU (its flow part is OpenCV)
    if weights is None:
        weights, _ = shipped_hybrid_weights()
        if weights is None:
            raise UserError(f"--method hybrid needs --weights PATH (no shipped weights/{HYBRID_WEIGHTS_NAME})")
    from rsfix.hybrid.corrector import HybridCorrector, load_hybrid

    try:
        net, _ = load_hybrid(weights, device="cpu")
    except (FileNotFoundError, ValueError) as e:
        raise UserError(str(e)) from None
    return HybridCorrector(net), {"method": "hybrid", "weights": str(weights), "device": "cpu"}


def build_corrector(s: Settings) -> tuple["Corrector", dict[str, Any]]:
    """The corrector the settings ask for, and a description for the summary."""
    if s.threads:
        import cv2
        import torch

        torch.set_num_threads(s.threads)
        cv2.setNumThreads(s.threads)
    method = s.method
    weights = s.weights
    if method is Method.auto:
        if weights is not None:  # the file says which network it is for
            method = Method.hybrid if _is_hybrid_file(weights) else Method.sunet
        else:
            shipped, preferred = _shipped_model_preferred()
            learned_ok = s.readout == 1.0 and s.target is Target.first
            hybrid, hybrid_preferred = shipped_hybrid_weights()
            if preferred and learned_ok:
                method, weights = Method.sunet, shipped
            elif hybrid_preferred and learned_ok:
                method, weights = Method.hybrid, hybrid
            else:
                # The best measured without a learned model (docs/flow-method.md, "The wobble motion model"):
                # identical to flow on steady motion, far better under vibration.
                method, weights = Method.wobble, None
    if method is Method.hybrid:
        return _build_hybrid(s, weights)
    if method in (Method.flow, Method.wobble):
        _check_device(s.device)  # unused by the flow methods (OpenCV on the CPU), but a typo is still an error
        from rsfix.flowmethod import FlowCorrector, FlowMethodConfig

        motion = "wobble" if method is Method.wobble else "constant"
        try:
            cfg = FlowMethodConfig(readout=s.readout, target=s.target.value, motion=motion, focal_px=s.focal_px)
            corrector = FlowCorrector(cfg)
        except ValueError as e:
            raise UserError(str(e)) from None
        return corrector, {"method": method.value, "readout": s.readout, "target": s.target.value, "device": "cpu"}
    if s.readout != 1.0 or s.target is not Target.first:
        raise UserError("SUNet is trained for --readout 1.0 and --target first only; use --method flow for other values")
    from rsfix.model.checkpoint import CheckpointError
    from rsfix.predictor import SUNetPredictor, load_model

    try:
        model, info = load_model(weights, device="cpu")
        predictor = SUNetPredictor(model, device=s.device, precision=s.precision.value)
    except (CheckpointError, FileNotFoundError, ValueError) as e:
        raise UserError(str(e)) from None
    desc = {"method": "sunet", "weights": info.path, "device": str(predictor.device), "precision": predictor.config.precision}
    if weights is None and info.metadata.get("auto_method", "sunet") != "sunet":
        desc["note"] = ("rsfix's shipped SUNet model measured below the flow method on rsfix's validation set "
                        "(weights/README.md); --method flow or official weights (--weights pre_net_G.pth) correct better")
    return predictor, desc


def _check_device(name: str) -> None:
    """UserError for a device this machine lacks (or an unknown name)."""
    if name.strip().lower() in ("auto", "cpu"):
        return
    from rsfix.inference import select_device

    try:
        select_device(name)
    except ValueError as e:
        raise UserError(str(e)) from None


def _batch_size(s: Settings, corrector: "Corrector") -> int:
    if s.batch_size != "auto":
        try:
            n = int(s.batch_size)
        except ValueError:
            n = 0
        if n < 1:
            raise UserError(f"--batch-size must be 'auto' or a positive integer, got {s.batch_size!r}")
        return n
    device = getattr(corrector, "device", None)
    # On CPU one pair already keeps both cores busy (measured: larger batches gain nothing).
    return 8 if device is not None and device.type in ("cuda", "mps") else 1


# ---------------------------------------------------------------------------- inputs and outputs


def _open_source(src: str, s: Settings, audio: bool) -> Any:
    """A reader for ``src``; ``audio=False`` when no video output will drain its audio packets."""
    from fractions import Fraction

    from rsfix.video import ImageFolderReader, VideoError, VideoReader

    if src != STDIO and not Path(src).exists():
        raise UserError(f"{src}: no such file or folder")
    fps = None
    if s.fps is not None:
        try:
            fps = Fraction(s.fps)
        except (ValueError, ZeroDivisionError):
            raise UserError(f"--fps must be a number or a fraction like 30000/1001, got {s.fps!r}") from None
    # threads=False: the pipeline decodes in its own read-ahead thread, where the decode
    # time is measured; a second thread inside the reader would hide it.
    try:
        if src != STDIO and Path(src).is_dir():
            return ImageFolderReader(src, fps=fps, threads=False)
        return VideoReader(src, audio=audio, threads=False)
    except VideoError as e:
        raise UserError(str(e)) from None


class _FolderSink:
    """Adapt ImageFolderWriter (which takes a name per frame) to the pipeline's sink.

    ``names``: the input's file names (image folders), or None to name frame i
    ``frame_name(pattern, i)`` (e.g. ``000000.png``).
    """

    def __init__(self, writer: Any, names: list[str] | None, pattern: str = "%06d.png") -> None:
        self.writer, self.names, self.pattern, self.i = writer, names, pattern, 0

    def write(self, frame: Any) -> None:
        from rsfix.cli.paths import frame_name

        self.writer.write(frame, self.names[self.i] if self.names is not None else frame_name(self.pattern, self.i))
        self.i += 1

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


def _frame_names(reader: Any) -> list[str] | None:
    return list(reader.names) if hasattr(reader, "names") else None


def _open_sink(reader: Any, job: "Job", s: Settings) -> Any:
    from rsfix.video import ImageFolderWriter, VideoError, VideoWriter

    dst = job.dst
    try:
        if job.kind == "images":
            names = None if job.pattern else _frame_names(reader)
            return _FolderSink(ImageFolderWriter(dst, overwrite=s.force), names, job.pattern or "%06d.png")
        target: Any = sys.stdout.buffer if dst == STDIO else dst
        fmt = "matroska" if dst == STDIO else None
        return VideoWriter(
            target, reader.info, codec=s.codec, crf=s.crf, preset=s.preset, pix_fmt=s.pix_fmt,
            audio_from=reader if getattr(reader, "audio", None) is not None else None, container_format=fmt,
        )
    except VideoError as e:
        raise UserError(str(e)) from None


def _progress(s: Settings, total: int | None, label: str) -> Any:
    from tqdm import tqdm

    enabled = not s.quiet and (s.progress or sys.stderr.isatty())
    return tqdm(total=total, unit="frame", desc=label, disable=not enabled, file=sys.stderr, dynamic_ncols=True)


def correct_one(job: "Job", s: Settings, corrector: "Corrector", batch_size: int) -> "JobStats":
    """Correct one input into one output; raises UserError with a one-line message."""
    from rsfix.pipeline.job import FlowExporter, run_job
    from rsfix.pipeline.stream import SequenceTooShortError
    from rsfix.video import TruncatedVideoError, VideoError

    src = job.src
    reader = _open_source(src, s, audio=job.kind != "images")
    names = _frame_names(reader)
    sink = flows = None
    try:
        sink = _open_sink(reader, job, s)
        flows = FlowExporter(job.flow_dir, raw=s.raw_flow, overwrite=s.force) if job.flow_dir is not None else None
        bar = _progress(s, reader.info.frames, Path(src).name if src != STDIO else "stdin")
        stem = (lambda i: Path(names[i]).stem) if names else (lambda i: f"{i:06d}")
        frames = _truncation_guard(reader, s.allow_truncated)
        try:
            stats = run_job(frames, sink, corrector, names=stem, batch_size=batch_size, scan=s.scan, flows=flows, progress=bar)
        finally:
            bar.close()
        stats.notes.extend(getattr(sink, "notes", []))
        stats.notes.extend(getattr(frames, "notes", []))
        return stats
    except SequenceTooShortError as e:
        raise UserError(f"{src}: {e}") from None
    except TruncatedVideoError as e:
        raise UserError(f"{e}; nothing was written (use --allow-truncated to correct the readable part)") from None
    except VideoError as e:
        raise UserError(str(e)) from None
    finally:
        # run_job aborts both on failure; these cover a signal that lands before it starts.
        for part in (sink, flows):
            if part is not None and sys.exc_info()[0] is not None:
                part.abort()
        reader.close()


class _truncation_guard:
    """Iterate ``reader``; with ``allow`` a truncated input ends the stream with a note instead of failing."""

    def __init__(self, reader: Any, allow: bool) -> None:
        self.reader, self.allow, self.notes = reader, allow, []

    def __iter__(self) -> Any:
        from rsfix.video import TruncatedVideoError

        try:
            yield from self.reader
        except TruncatedVideoError as e:
            if not self.allow:
                raise
            self.notes.append(f"{e}; corrected the {e.frames_read} readable frames")


def _summary(job: "Job", stats: "JobStats", desc: dict[str, Any], batch_size: int) -> dict[str, Any]:
    t = stats.times
    notes = ([desc["note"]] if desc.get("note") else []) + stats.notes
    return {
        "input": job.src, "output": job.dst, "status": "ok", "frames": stats.frames, "seconds": round(t.wall, 3),
        "fps": round(stats.fps, 3), "batch_size": batch_size, **{k: v for k, v in desc.items() if k != "note"},
        "busy_seconds": {"decode": round(t.decode, 3), "compute": round(t.compute, 3), "encode": round(t.encode, 3)},
        "flow_scale_px": stats.flow_scale, "notes": notes,
    }


def _report(summaries: list[dict[str, Any]], s: Settings, stdout_has_video: bool, single: bool) -> None:
    """Print the JSON summary (every input with its status) or one line per finished input.

    Failures were already printed, one ``rsfix: error:`` line each, as they happened.
    """
    if s.as_json:
        text = json.dumps(summaries[0] if single and len(summaries) == 1 else summaries, indent=2)
        typer.echo(text, err=stdout_has_video)
    elif not s.quiet:
        for m in summaries:
            if m["status"] == "skipped":
                typer.echo(f"{m['input']}: skipped ({m['reason']})", err=True)
            if m["status"] != "ok":
                continue
            typer.echo(
                f"{m['input']} -> {m['output']}: {m['frames']} frames in {m['seconds']:.1f} s "
                f"({m['fps']:.2f} frames/s, {m['method']})", err=True,
            )
            for note in m["notes"]:
                typer.echo(f"  note: {note}", err=True)


def parse_shard(text: str | None) -> tuple[int, int] | None:
    """'i/n' (0 <= i < n) -> (i, n); None -> None."""
    if text is None:
        return None
    try:
        i_s, n_s = text.split("/")
        i, n = int(i_s), int(n_s)
    except ValueError:
        raise UserError(f"--shard must look like i/n with 0 <= i < n (e.g. 0/4), got {text!r}") from None
    if n < 1 or not 0 <= i < n:
        raise UserError(f"--shard must look like i/n with 0 <= i < n (e.g. 0/4), got {text!r}")
    return i, n


def _check_terminals(jobs: list["Job"]) -> None:
    """Refuse to read video from a terminal or to write binary video onto one."""
    if any(j.src == STDIO for j in jobs) and sys.stdin.isatty():
        raise UserError("INPUT is '-' but standard input is a terminal; pipe a video in (cat in.mp4 | rsfix correct - ...)")
    if any(j.kind == "stdout" for j in jobs) and sys.stdout.isatty():
        raise UserError("OUTPUT is '-' but standard output is a terminal; pipe it on (... -o - | ffplay -) or give a file")


def run_jobs(jobs: list["Job"], s: Settings, single: bool) -> None:
    """Build the method once, then correct every job; a failed input is reported and the rest go on
    (unless ``s.keep_going`` is off). Raises ``typer.Exit(1)`` at the end if any input failed."""
    from rsfix.cli.common import EXIT_FAILURE

    _check_terminals(jobs)
    summaries: list[dict[str, Any]] = []
    failed = 0

    def failure(job: "Job", message: str) -> None:
        nonlocal failed
        failed += 1
        typer.echo(f"rsfix: error: {message}", err=True)
        summaries.append({"input": job.src, "output": job.dst, "status": "failed", "error": message})
        if not s.keep_going and not single:
            raise _Stop()

    todo = [j for j in jobs if j.error is None and j.skip is None]
    try:
        corrector = desc = batch = None
        for job in jobs:
            if job.skip is not None:
                summaries.append({"input": job.src, "output": job.dst, "status": "skipped", "reason": job.skip})
                continue
            if job.error is not None:
                failure(job, job.error)
                continue
            if corrector is None:
                corrector, desc = build_corrector(s)
                batch = _batch_size(s, corrector)
            try:
                stats = correct_one(job, s, corrector, batch)  # type: ignore[arg-type]
            except UserError as e:
                if single:
                    raise
                failure(job, str(e))
                continue
            summaries.append(_summary(job, stats, desc, batch))  # type: ignore[arg-type]
    except _Stop:
        pass
    if not jobs and not s.quiet:
        typer.echo("no inputs to process in this shard", err=True)
    _report(summaries, s, stdout_has_video=any(j.kind == "stdout" for j in jobs), single=single)
    if failed:
        if len(jobs) > 1 and not s.quiet:
            typer.echo(f"rsfix: {failed} of {len(jobs)} inputs failed ({len(todo)} attempted)", err=True)
        raise typer.Exit(EXIT_FAILURE)


class _Stop(Exception):
    """--fail-fast: stop the batch after the first failure."""


NameOpt = Annotated[str, typer.Option("--name", help="With -o DIR/: each output's file name; fields {stem}, {ext} (the input's container), {name}. E.g. '{stem}_rsfix{ext}' to write next to the inputs.", rich_help_panel=P_OUTPUT)]
SkipOpt = Annotated[bool, typer.Option("--skip-existing", help="Leave inputs whose output already exists (resume an interrupted batch or shard), like ffmpeg -n.", rich_help_panel=P_OUTPUT)]
KeepGoingOpt = Annotated[bool, typer.Option("--keep-going/--fail-fast", help="After a failed input, go on with the others (exit 1 at the end if any failed) or stop at once.", rich_help_panel=P_OUTPUT)]


def correct(
    inputs: Annotated[list[str], typer.Argument(help="Video file(s), image folder(s), or - for stdin.", show_default=False)],
    output: Annotated[str, typer.Option("--output", "-o", help="FILE.mp4 (container from the suffix), DIR/ (one output per input, see --name), DIR/%06d.png (an image sequence), or - for stdout (Matroska).", show_default=False)],
    method: MethodOpt = Method.auto,
    weights: WeightsOpt = None,
    scan: ScanOpt = Scan.top_to_bottom,
    readout: ReadoutOpt = 1.0,
    target: TargetOpt = Target.first,
    focal_px: FocalOpt = None,
    device: DeviceOpt = "auto",
    precision: PrecisionOpt = Precision.auto,
    batch_size: BatchOpt = "auto",
    threads: ThreadsOpt = 0,
    codec: Annotated[str, typer.Option(help="Video encoder (ffmpeg name).", rich_help_panel=P_ENCODE)] = "libx264",
    crf: Annotated[int, typer.Option(help="Constant rate factor (lower = better, 18 ~ visually lossless).", rich_help_panel=P_ENCODE)] = 18,
    preset: Annotated[str, typer.Option(help="Encoder speed preset (x264/x265).", rich_help_panel=P_ENCODE)] = "medium",
    pix_fmt: Annotated[str, typer.Option("--pix-fmt", help="Output pixel format; odd sizes are padded by one pixel for yuv420p.", rich_help_panel=P_ENCODE)] = "yuv420p",
    fps: Annotated[Optional[str], typer.Option(help="Frame rate of image-folder inputs (e.g. 30000/1001; default 30).", rich_help_panel=P_ENCODE)] = None,
    save_flow: SaveFlowOpt = False,
    flow_dir: FlowDirOpt = None,
    raw_flow: RawFlowOpt = False,
    name: NameOpt = "{stem}{ext}",
    shard: Annotated[Optional[str], typer.Option("--shard", help="Process only shard i of n (0-based, e.g. 2/8) of the sorted inputs, for job arrays.", rich_help_panel=P_OUTPUT)] = None,
    skip_existing: SkipOpt = False,
    keep_going: KeepGoingOpt = True,
    allow_truncated: Annotated[bool, typer.Option("--allow-truncated", help="Correct the readable part of a truncated video instead of failing.", rich_help_panel=P_OUTPUT)] = False,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
    progress: ProgressOpt = False,
    force: ForceOpt = False,
) -> None:
    """Correct rolling shutter in videos or image sequences.

    Output frame i is the global-shutter image at the first scanline of input frame i, made from frames (i-1, i). Audio, exact frame rate and rotation metadata are kept. rsfix never writes over an input, and --force replaces only the files this run writes.
    """
    from rsfix.cli.paths import plan

    s = Settings(method, weights, scan, readout, target, device, precision, batch_size, save_flow, flow_dir, raw_flow,
                 as_json, quiet, progress, force, codec, crf, preset, pix_fmt, fps, allow_truncated, threads, focal_px,
                 keep_going=keep_going)
    jobs = plan(inputs, output, name=name, shard=parse_shard(shard), flow_dir=flow_dir, save_flow=save_flow,
                force=force, skip_existing=skip_existing)
    run_jobs(jobs, s, single=len(inputs) == 1 and shard is None)


def frames(
    folder: Annotated[str, typer.Argument(help="Folder of images (natural sort order).", show_default=False)],
    output: Annotated[str, typer.Option("--output", "-o", help="Output folder: same file names and formats (other files there are left alone).", show_default=False)],
    method: MethodOpt = Method.auto,
    weights: WeightsOpt = None,
    scan: ScanOpt = Scan.top_to_bottom,
    readout: ReadoutOpt = 1.0,
    target: TargetOpt = Target.first,
    focal_px: FocalOpt = None,
    device: DeviceOpt = "auto",
    precision: PrecisionOpt = Precision.auto,
    batch_size: BatchOpt = "auto",
    threads: ThreadsOpt = 0,
    save_flow: SaveFlowOpt = False,
    flow_dir: FlowDirOpt = None,
    raw_flow: RawFlowOpt = False,
    skip_existing: SkipOpt = False,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
    progress: ProgressOpt = False,
    force: ForceOpt = False,
) -> None:
    """Correct an image sequence: image folder in, image folder out (same names, same format)."""
    from rsfix.cli.paths import plan

    if folder == STDIO or not Path(folder).is_dir():
        raise UserError(f"{folder}: not a folder (rsfix frames takes a folder of images; use rsfix correct for videos)")
    s = Settings(method, weights, scan, readout, target, device, precision, batch_size, save_flow, flow_dir, raw_flow,
                 as_json, quiet, progress, force, threads=threads, focal_px=focal_px)
    jobs = plan([folder], output, command="frames", flow_dir=flow_dir, save_flow=save_flow, force=force,
                skip_existing=skip_existing)
    run_jobs(jobs, s, single=True)


def register(app: typer.Typer) -> None:
    app.command("correct", no_args_is_help=True)(cli_errors(correct))
    app.command("frames", no_args_is_help=True)(cli_errors(frames))
