"""``rsfix train``: train SUNet on Carla-RS / Fastec-RS / synth folders or on-the-fly simulated pairs."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from rsfix.cli.common import MotionPreset, PlainHelp, Precision, UserError, cli_errors

DATA = "Data"
OPT = "Optimisation"
LOSS = "Loss"
RUN = "Run"


class Schedule(str, Enum):
    constant = "constant"
    cosine = "cosine"
    step = "step"


def train_command(
    out: Annotated[
        Path,
        typer.Option("--out", "-o", help="Run folder: last.safetensors, state.pt, log.jsonl.", rich_help_panel=RUN),
    ] = Path("runs/train"),
    data: Annotated[
        Optional[list[Path]],
        typer.Option(
            "--data", help="Dataset root (Carla-RS, Fastec-RS or synth folder); repeatable.", rich_help_panel=DATA
        ),
    ] = None,
    synth: Annotated[
        bool, typer.Option("--synth", help="Render training pairs on the fly (textures='train').", rich_help_panel=DATA)
    ] = False,
    synth_width: Annotated[
        int, typer.Option(help="Render width of --synth pairs (multiple of 16).", rich_help_panel=DATA)
    ] = 320,
    synth_height: Annotated[
        int, typer.Option(help="Render height of --synth pairs (multiple of 16).", rich_help_panel=DATA)
    ] = 240,
    motion: Annotated[
        MotionPreset, typer.Option(help="Camera motion of --synth pairs.", rich_help_panel=DATA)
    ] = MotionPreset.mixed,
    gamma: Annotated[
        float, typer.Option(help="Readout time / frame period of --synth pairs.", rich_help_panel=DATA)
    ] = 1.0,
    crop_width: Annotated[
        int, typer.Option(help="Random crops of full height x this width.", rich_help_panel=DATA)
    ] = 256,
    hflip: Annotated[
        bool,
        typer.Option("--hflip", help="Random left-right mirroring (scanline timing is kept).", rich_help_panel=DATA),
    ] = False,
    synth_reuse: Annotated[
        int,
        typer.Option(
            help="Use each rendered --synth pair in this many consecutive steps (rendering is slow).",
            rich_help_panel=DATA,
        ),
    ] = 1,
    workers: Annotated[int, typer.Option(help="DataLoader worker processes.", rich_help_panel=DATA)] = 0,
    curriculum: Annotated[
        bool,
        typer.Option(
            "--curriculum",
            help="Small renders and rotations first, growing to the full ones (--synth).",
            rich_help_panel=DATA,
        ),
    ] = False,
    curriculum_steps: Annotated[
        int, typer.Option(help="Steps until the full size and motion range (0: half of --steps).", rich_help_panel=DATA)
    ] = 0,
    curriculum_start: Annotated[
        float, typer.Option(help="Starting fraction of render size and rotation range.", rich_help_panel=DATA)
    ] = 0.5,
    steps: Annotated[int, typer.Option(help="Total optimisation steps of the run.", rich_help_panel=OPT)] = 1000,
    batch_size: Annotated[
        int, typer.Option("--batch-size", "-b", help="Samples per step per process.", rich_help_panel=OPT)
    ] = 4,
    lr: Annotated[float, typer.Option(help="Adam learning rate (paper: 1e-4).", rich_help_panel=OPT)] = 1e-4,
    warmup: Annotated[int, typer.Option(help="Linear warm-up steps.", rich_help_panel=OPT)] = 0,
    schedule: Annotated[
        Schedule, typer.Option(help="Learning-rate schedule after warm-up.", rich_help_panel=OPT)
    ] = Schedule.constant,
    step_every: Annotated[
        int, typer.Option(help="'step' schedule: halve the lr every N steps.", rich_help_panel=OPT)
    ] = 0,
    flow_head_lr_mult: Annotated[
        float,
        typer.Option(
            help="Learning-rate factor of the flow heads (SUNet's pixel flows grow slowly at 1x).", rich_help_panel=OPT
        ),
    ] = 1.0,
    clip: Annotated[float, typer.Option(help="Clip the gradient norm to this (0 = off).", rich_help_panel=OPT)] = 0.0,
    precision: Annotated[
        Precision, typer.Option(help="auto = bf16 on CPU (AMX) and bf16-capable GPUs.", rich_help_panel=OPT)
    ] = Precision.auto,
    threads: Annotated[
        int,
        typer.Option(
            help="CPU threads for torch (0 = default). On a shared CPU, 1 avoids spin-wait slow-downs.",
            rich_help_panel=OPT,
        ),
    ] = 0,
    device: Annotated[
        str, typer.Option(help="auto (cuda > mps > cpu), cpu, cuda, cuda:1, mps.", rich_help_panel=OPT)
    ] = "auto",
    seed: Annotated[int, typer.Option(help="Seed of initialisation and data order.", rich_help_panel=OPT)] = 0,
    flow_loss: Annotated[
        float,
        typer.Option(
            help="Weight of GT-flow supervision (EPE) at the start (0 = paper loss only).", rich_help_panel=LOSS
        ),
    ] = 0.0,
    flow_loss_hold: Annotated[
        int, typer.Option(help="Steps at full flow weight before the anneal.", rich_help_panel=LOSS)
    ] = 0,
    flow_loss_steps: Annotated[
        int,
        typer.Option(help="Step at which the flow weight has fallen linearly to 0 (0 = never).", rich_help_panel=LOSS),
    ] = 0,
    flow_only_steps: Annotated[
        int, typer.Option(help="First N steps train the flows alone (image losses off).", rich_help_panel=LOSS)
    ] = 0,
    vgg19: Annotated[
        Optional[Path],
        typer.Option(
            help="Local torchvision vgg19 state_dict for L_p (else $RSFIX_VGG19; never downloaded).",
            rich_help_panel=LOSS,
        ),
    ] = None,
    init: Annotated[
        Optional[Path], typer.Option(help="Start from these weights (.pth or .safetensors).", rich_help_panel=RUN)
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the run in --out where it stopped.", rich_help_panel=RUN)
    ] = False,
    save_every: Annotated[int, typer.Option(help="Checkpoint every N steps.", rich_help_panel=RUN)] = 100,
    log_every: Annotated[int, typer.Option(help="Log losses every N steps.", rich_help_panel=RUN)] = 1,
    export: Annotated[
        Optional[Path],
        typer.Option(help="At the end, write fp16 weights here (the shipped format).", rich_help_panel=RUN),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.", rich_help_panel=RUN)] = False,
) -> None:
    """Train SUNet (paper loss + optional flow supervision); single process or under torchrun."""
    from rsfix.training.trainer import TrainConfig, train

    if save_every < 1 or log_every < 1 or synth_reuse < 1:
        raise UserError("--save-every, --log-every and --synth-reuse must be >= 1")
    if vgg19 is not None and not vgg19.is_file():
        raise UserError(f"{vgg19}: no such VGG19 weights file")
    if init is not None and not init.is_file():
        raise UserError(f"{init}: no such weights file")
    cfg = TrainConfig(
        out=str(out),
        data=[str(d) for d in (data or [])],
        synth=synth,
        synth_width=synth_width,
        synth_height=synth_height,
        motion=motion.value,
        gamma=gamma,
        steps=steps,
        batch_size=batch_size,
        crop_width=crop_width,
        hflip=hflip,
        synth_reuse=synth_reuse,
        lr=lr,
        warmup=warmup,
        schedule=schedule.value,
        step_every=step_every,
        clip=clip,
        flow_head_lr_mult=flow_head_lr_mult,
        flow_loss=flow_loss,
        flow_loss_hold=flow_loss_hold,
        flow_loss_steps=flow_loss_steps,
        flow_only_steps=flow_only_steps,
        curriculum=curriculum,
        curriculum_steps=curriculum_steps,
        curriculum_start=curriculum_start,
        precision=precision.value,
        threads=threads,
        device=device,
        workers=workers,
        seed=seed,
        save_every=save_every,
        log_every=log_every,
        vgg19=str(vgg19 or ""),
        init=str(init or ""),
        resume=resume,
        export=str(export or ""),
        progress=not quiet,
    )
    try:
        result = train(cfg)
    except (ValueError, FloatingPointError) as e:
        raise UserError(str(e)) from None
    verb = "stopped" if result["stopped"] else "done"
    typer.echo(
        (
            f"{verb} at step {result['step']} ({result['samples']} samples); weights in "
            f"{Path(result['out']) / 'last.safetensors'}"
        ),
        err=True,
    )


def register(app: typer.Typer) -> None:
    app.command("train", no_args_is_help=True, cls=PlainHelp)(cli_errors(train_command))
