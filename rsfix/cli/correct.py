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
    from rsfix.pipeline.job import JobStats
    from rsfix.pipeline.types import Corrector

VIDEO_SUFFIXES = {".mp4", ".mkv", ".mov", ".avi", ".webm", ".m4v", ".y4m", ".ts", ".mxf", ".nut"}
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


def _is_folder_target(path: str) -> bool:
    p = Path(path)
    return path.endswith(os.sep) or p.is_dir() or (p.suffix.lower() not in VIDEO_SUFFIXES and p.suffix == "")


def _check_output(src: str, dst: str, force: bool) -> None:
    if dst == STDIO:
        return
    if src != STDIO and Path(src).resolve() == Path(dst).resolve():
        raise UserError(f"{dst}: OUTPUT is the INPUT; rsfix never overwrites its input")
    p = Path(dst)
    if p.exists() and not force and not (p.is_dir() and not any(p.iterdir())):
        raise UserError(f"{dst}: exists (use --force to overwrite)")
    parent = p.resolve().parent
    if not parent.is_dir():
        raise UserError(f"{dst}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise UserError(f"{dst}: cannot write in {parent} (permission denied)")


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

    ``names``: the input's file names (image folders), or None for ``000000.png``, ...
    """

    def __init__(self, writer: Any, names: list[str] | None) -> None:
        self.writer, self.names, self.i = writer, names, 0

    def write(self, frame: Any) -> None:
        self.writer.write(frame, self.names[self.i] if self.names is not None else f"{self.i:06d}.png")
        self.i += 1

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


def _frame_names(reader: Any) -> list[str] | None:
    return list(reader.names) if hasattr(reader, "names") else None


def _open_sink(reader: Any, dst: str, s: Settings, folder: bool) -> Any:
    from rsfix.video import ImageFolderWriter, VideoError, VideoWriter

    try:
        if folder:
            return _FolderSink(ImageFolderWriter(dst, overwrite=s.force), _frame_names(reader))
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


def _flow_dir(dst: str, s: Settings) -> Path | None:
    if s.flow_dir is not None:
        return s.flow_dir
    if not s.save_flow:
        return None
    if dst == STDIO:
        raise UserError("--save-flow needs a DIR when OUTPUT is stdout")
    return Path(dst.rstrip(os.sep) + ".flow")


def correct_one(src: str, dst: str, s: Settings, corrector: "Corrector", batch_size: int, folder_out: bool) -> "JobStats":
    """Correct one input into one output; raises UserError with a one-line message."""
    from rsfix.pipeline.job import FlowExporter, run_job
    from rsfix.pipeline.stream import SequenceTooShortError
    from rsfix.video import TruncatedVideoError, VideoError

    _check_output(src, dst, s.force)
    flow_dir = _flow_dir(dst, s)
    if flow_dir is not None and flow_dir.exists() and not s.force:
        raise UserError(f"{flow_dir}: exists (use --force to overwrite)")
    reader = _open_source(src, s, audio=not folder_out)
    names = _frame_names(reader)
    sink = None
    try:
        sink = _open_sink(reader, dst, s, folder_out)
        flows = FlowExporter(flow_dir, raw=s.raw_flow) if flow_dir is not None else None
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


def _summary(src: str, dst: str, stats: "JobStats", desc: dict[str, Any], batch_size: int) -> dict[str, Any]:
    t = stats.times
    notes = ([desc["note"]] if desc.get("note") else []) + stats.notes
    return {
        "input": src, "output": dst, "frames": stats.frames, "seconds": round(t.wall, 3), "fps": round(stats.fps, 3),
        "batch_size": batch_size, **{k: v for k, v in desc.items() if k != "note"},
        "busy_seconds": {"decode": round(t.decode, 3), "compute": round(t.compute, 3), "encode": round(t.encode, 3)},
        "flow_scale_px": stats.flow_scale, "notes": notes,
    }


def _report(summaries: list[dict[str, Any]], s: Settings, stdout_has_video: bool) -> None:
    if s.as_json:
        text = json.dumps(summaries[0] if len(summaries) == 1 else summaries, indent=2)
        typer.echo(text, err=stdout_has_video)
    elif not s.quiet:
        for m in summaries:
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


def _output_for(src: str, outdir: Path) -> str:
    p = Path(src)
    if p.is_dir():
        return str(outdir / p.name)
    suffix = p.suffix if p.suffix.lower() in VIDEO_SUFFIXES - {".y4m"} else ".mp4"
    return str(outdir / (p.stem + suffix))


def run_many(inputs: list[str], output: str, s: Settings, shard: tuple[int, int] | None) -> None:
    """Correct every input; one input may go anywhere, several go into the folder OUTPUT."""
    if not inputs:
        raise UserError("no INPUT given")
    if STDIO in inputs and len(inputs) > 1:
        raise UserError("'-' (stdin) can only be the single INPUT")
    if len(inputs) > 1 or shard is not None:
        if output == STDIO or (Path(output).exists() and not Path(output).is_dir()):
            raise UserError(f"{output}: with several inputs (or --shard), OUTPUT must be a folder")
        for src in inputs:
            if not Path(src).exists():
                raise UserError(f"{src}: no such file or folder")
        ordered = sorted(inputs)
        mine = ordered if shard is None else ordered[shard[0] :: shard[1]]
        Path(output).mkdir(parents=True, exist_ok=True)
        jobs = [(src, _output_for(src, Path(output)), Path(src).is_dir()) for src in mine]
    else:
        src = inputs[0]
        if src != STDIO and not Path(src).exists():
            raise UserError(f"{src}: no such file or folder")
        jobs = [(src, output, output != STDIO and _is_folder_target(output))]
    corrector, desc = build_corrector(s)
    batch = _batch_size(s, corrector)
    summaries = []
    for src, dst, folder in jobs:
        stats = correct_one(src, dst, s, corrector, batch, folder)
        summaries.append(_summary(src, dst, stats, desc, batch))
    if summaries:
        _report(summaries, s, stdout_has_video=output == STDIO)
    elif not s.quiet:
        typer.echo(f"shard {shard[0]}/{shard[1]}: no inputs to process", err=True)  # type: ignore[index]


def correct(
    inputs: Annotated[list[str], typer.Argument(help="Video file(s), image folder(s), or - for stdin.", show_default=False)],
    output: Annotated[str, typer.Option("--output", "-o", help="Video file (container from the extension), folder (image sequence; or one output per input), or - for stdout (Matroska).", show_default=False)],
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
    shard: Annotated[Optional[str], typer.Option("--shard", help="Process only shard i of n (0-based, e.g. 2/8) of the sorted inputs, for job arrays.", rich_help_panel=P_OUTPUT)] = None,
    allow_truncated: Annotated[bool, typer.Option("--allow-truncated", help="Correct the readable part of a truncated video instead of failing.", rich_help_panel=P_OUTPUT)] = False,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
    progress: ProgressOpt = False,
    force: ForceOpt = False,
) -> None:
    """Correct rolling shutter in videos or image sequences.

    Output frame i is the global-shutter image at the first scanline of input frame i, made from frames (i-1, i); frame 0 comes from the time-reversed pair (1, 0). Audio, exact frame rate and rotation metadata are kept.
    """
    s = Settings(method, weights, scan, readout, target, device, precision, batch_size, save_flow, flow_dir, raw_flow,
                 as_json, quiet, progress, force, codec, crf, preset, pix_fmt, fps, allow_truncated, threads, focal_px)
    run_many(inputs, output, s, parse_shard(shard))


def frames(
    folder: Annotated[str, typer.Argument(help="Folder of images (natural sort order).", show_default=False)],
    output: Annotated[str, typer.Option("--output", "-o", help="Output folder: same file names and formats.", show_default=False)],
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
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
    progress: ProgressOpt = False,
    force: ForceOpt = False,
) -> None:
    """Correct an image sequence: image folder in, image folder out (same names, same format)."""
    if folder == STDIO or not Path(folder).is_dir():
        raise UserError(f"{folder}: not a folder (rsfix frames takes a folder of images; use rsfix correct for videos)")
    s = Settings(method, weights, scan, readout, target, device, precision, batch_size, save_flow, flow_dir, raw_flow,
                 as_json, quiet, progress, force, threads=threads, focal_px=focal_px)
    corrector, desc = build_corrector(s)
    batch = _batch_size(s, corrector)
    stats = correct_one(folder, output, s, corrector, batch, folder_out=True)
    _report([_summary(folder, output, stats, desc, batch)], s, stdout_has_video=False)


def register(app: typer.Typer) -> None:
    app.command("correct", no_args_is_help=True)(cli_errors(correct))
    app.command("frames", no_args_is_help=True)(cli_errors(frames))
