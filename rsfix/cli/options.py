"""Options that several commands share (typer reads them from the signatures), and their choices."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from rsfix.cli.common import Precision
from rsfix.methods.registry import METHODS, method_names
from rsfix.pipeline.scan import Scan

P_METHOD, P_COMPUTE, P_ENCODE, P_OUTPUT = "Method", "Compute", "Encoding", "Output and reporting"

# The registry's names as a typer choice ("auto" first).
Method = Enum("Method", {n: n for n in method_names()}, type=str)  # type: ignore[misc]


class Target(str, Enum):
    first = "first"
    middle = "middle"


class Quality(str, Enum):
    """The flow methods' speed/quality presets (rsfix.methods.flow.method.QUALITY_PRESETS)."""

    fast = "fast"
    balanced = "balanced"
    best = "best"
    legacy = "legacy"


def _method_help() -> str:
    names = ", ".join(n for n in METHODS)
    return f"auto (the best measured for these options; today video) or one of {names}. See docs/cli.md."


MethodOpt = Annotated[Method, typer.Option("--method", "-m", help=_method_help(), rich_help_panel=P_METHOD)]
WeightsOpt = Annotated[
    Optional[Path],
    typer.Option(
        "--weights",
        "-w",
        help="Official pre_net_G.pth or rsfix .safetensors (sunet, hybrid; default: the shipped model).",
        rich_help_panel=P_METHOD,
    ),
]
ScanOpt = Annotated[
    Scan,
    typer.Option(
        "--scan",
        help="Sensor readout direction; frames are turned so the method sees top-to-bottom, and turned back.",
        rich_help_panel=P_METHOD,
    ),
]
ReadoutOpt = Annotated[
    str,
    typer.Option(
        "--readout",
        help="Sensor readout time: auto (default: a profile saved with rsfix readout --save, else estimated from a "
        "whole file or a pipe's first 60 frames; where the motion cannot tell, 1 or the largest readout the footage "
        "fits, with a note), a fraction of the frame period (0-1), or milliseconds (24ms). Flow methods; "
        "SUNet keeps 1.0.",
        rich_help_panel=P_METHOD,
    ),
]
TargetOpt = Annotated[
    Target,
    typer.Option(
        "--target",
        help="Time of the output frame: first or middle scanline of the current frame (middle: flow methods only).",
        rich_help_panel=P_METHOD,
    ),
]
QualityOpt = Annotated[
    Quality,
    typer.Option(
        "--quality",
        help="Flow methods' preset: fast, balanced (default), best (slower, best measured), legacy (rsfix 0.1's); "
        "see docs/flow-method.md.",
        rich_help_panel=P_METHOD,
    ),
]
FocalOpt = Annotated[
    Optional[float],
    typer.Option(
        "--focal-px",
        help="Focal length in pixels for wobble (default: the frame width; a wrong value costs ~2 dB under vibration).",
        rich_help_panel=P_METHOD,
    ),
]
DeviceOpt = Annotated[
    str,
    typer.Option(
        "--device",
        help=(
            "auto (CUDA, then MPS, then CPU), cpu, cuda, cuda:N, mps (used by sunet; an absent device is an "
            "error for every method)."
        ),
        rich_help_panel=P_COMPUTE,
    ),
]
PrecisionOpt = Annotated[
    Precision,
    typer.Option(
        "--precision", help="auto: fp16/bf16 on GPU, bf16 on CPUs with AMX, else fp32.", rich_help_panel=P_COMPUTE
    ),
]
ThreadsOpt = Annotated[
    int,
    typer.Option(
        "--threads",
        min=0,
        help=(
            "CPU threads for the model and OpenCV (0: the cores other processes leave free at start, at least "
            "1; see docs/performance.md)."
        ),
        rich_help_panel=P_COMPUTE,
    ),
]
BatchOpt = Annotated[
    str,
    typer.Option(
        "--batch-size",
        help="auto or N pairs per forward pass (auto: 8 on a GPU, halved on out-of-memory; 1 on CPU).",
        rich_help_panel=P_COMPUTE,
    ),
]
SaveFlowOpt = Annotated[
    bool,
    typer.Option(
        "--save-flow",
        help="Also write colour-coded undistortion flows of both frames (into OUTPUT.flow/ unless --flow-dir).",
        rich_help_panel=P_OUTPUT,
    ),
]
FlowDirOpt = Annotated[
    Optional[Path], typer.Option("--flow-dir", help="Folder for --save-flow (implies it).", rich_help_panel=P_OUTPUT)
]
RawFlowOpt = Annotated[
    bool,
    typer.Option(
        "--raw-flow",
        help="With --save-flow, also write raw flows as .npy (HxWx2 float32, x then y).",
        rich_help_panel=P_OUTPUT,
    ),
]
JsonOpt = Annotated[
    bool,
    typer.Option(
        "--json", help="Print a JSON summary (stdout, or stderr when stdout carries video).", rich_help_panel=P_OUTPUT
    ),
]
FramesJsonOpt = Annotated[
    bool, typer.Option("--json", help="Print a JSON summary on stdout.", rich_help_panel=P_OUTPUT)
]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar, no notes.", rich_help_panel=P_OUTPUT)]
ProgressOpt = Annotated[
    bool,
    typer.Option(
        "--progress", help="Show the progress bar even when stderr is not a terminal.", rich_help_panel=P_OUTPUT
    ),
]
ForceOpt = Annotated[
    bool,
    typer.Option(
        "--force", "-f", help="Overwrite the outputs this run writes (never other files).", rich_help_panel=P_OUTPUT
    ),
]
NameOpt = Annotated[
    str,
    typer.Option(
        "--name",
        help=(
            "With -o DIR/: each output's file name; fields {stem}, {ext} (the input's container), {name}. E.g. "
            "'{stem}_rsfix{ext}' to write next to the inputs."
        ),
        rich_help_panel=P_OUTPUT,
    ),
]
SkipOpt = Annotated[
    bool,
    typer.Option(
        "--skip-existing",
        help="Leave inputs whose output already exists (resume an interrupted batch or shard), like ffmpeg -n.",
        rich_help_panel=P_OUTPUT,
    ),
]
FramesSkipOpt = Annotated[
    bool,
    typer.Option(
        "--skip-existing",
        help="Do nothing if the output folder already exists, like ffmpeg -n.",
        rich_help_panel=P_OUTPUT,
    ),
]
KeepGoingOpt = Annotated[
    bool,
    typer.Option(
        "--keep-going/--fail-fast",
        help="After a failed input, go on with the others (exit 1 at the end if any failed) or stop at once.",
        rich_help_panel=P_OUTPUT,
    ),
]
