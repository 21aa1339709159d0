"""``rsfix weights convert|info``: official checkpoints to rsfix safetensors, and what a file holds."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from rsfix.cli.common import PlainHelp, PlainHelpGroup, UserError, cli_errors

weights_app = typer.Typer(help="Convert and inspect SUNet weights files.", no_args_is_help=True, cls=PlainHelpGroup)


@weights_app.command("convert", cls=PlainHelp)
@cli_errors
def convert(
    src: Annotated[Path, typer.Argument(help="Official pre_net_G.pth or an rsfix .safetensors file.")],
    dst: Annotated[Path, typer.Argument(help="Output .safetensors file.")],
    half: Annotated[bool, typer.Option("--fp16/--fp32", help="Store tensors as float16 (half the size).")] = False,
    training_data: Annotated[str, typer.Option(help="Recorded in the metadata.")] = "",
    force: Annotated[bool, typer.Option("--force", "-f", help="Overwrite DST.")] = False,
) -> None:
    """Convert a checkpoint to rsfix's safetensors format (tensors + metadata), checking it fully."""
    import torch

    from rsfix.model.checkpoint import CheckpointError, read_weights, save_safetensors

    if dst.exists() and not force:
        raise UserError(f"{dst} exists (use --force to overwrite)")
    if dst.resolve() == src.resolve():
        raise UserError("DST must differ from SRC")
    try:
        sd, info = read_weights(src)
    except CheckpointError as e:
        raise UserError(str(e)) from None
    meta = {k: v for k, v in info.metadata.items() if k not in ("format", "arch_version", "rsfix_version")}
    meta.setdefault("readout", "1.0")
    meta.setdefault("target", "first")
    meta["converted_from"] = src.name
    if training_data:
        meta["training_data"] = training_data
    elif info.kind == "official-pth":
        meta["training_data"] = "official SUNet release (Carla-RS or Fastec-RS); no licence"
    try:
        save_safetensors(sd, dst, dtype=torch.float16 if half else torch.float32, **meta)
    except OSError as e:
        raise UserError(f"cannot write {dst}: {e.strerror}") from None
    typer.echo(
        f"wrote {dst} ({info.tensors} tensors, {info.parameters:,} parameters, dropped {len(info.dropped)} unused)",
        err=True,
    )


@weights_app.command("info", cls=PlainHelp)
@cli_errors
def info(
    path: Annotated[Path, typer.Argument(help="A .pth or .safetensors weights file.")],
    as_json: Annotated[bool, typer.Option("--json", help="Machine-readable output on stdout.")] = False,
) -> None:
    """Say what a weights file holds: format, tensor and parameter counts, metadata."""
    from rsfix.model.checkpoint import CheckpointError, read_weights

    try:
        _, winfo = read_weights(path)
    except CheckpointError as e:
        raise UserError(str(e)) from None
    if as_json:
        typer.echo(json.dumps(winfo.__dict__, indent=2))
        return
    typer.echo(f"file:        {winfo.path}")
    typer.echo(f"format:      {winfo.kind}")
    typer.echo(f"tensors:     {winfo.tensors} ({winfo.parameters:,} parameters)")
    if winfo.dropped:
        typer.echo(f"dropped:     {len(winfo.dropped)} tensors of modules the forward pass never uses")
    for k, v in sorted(winfo.metadata.items()):
        typer.echo(f"{k + ':':<13}{v}")
    typer.echo(f"{'auto:':<13}{_auto_with(path)}")


def _auto_with(path: Path) -> str:
    """What ``rsfix correct --method auto`` does with this file, and without any (the metadata's
    ``auto_method`` and ``note`` were written when the file was made and may be older)."""
    from rsfix.methods.registry import MethodOptions, default_weights_path, resolve

    given, _ = resolve("auto", MethodOptions(weights=path))
    shipped = default_weights_path()
    is_shipped = shipped is not None and shipped.resolve() == path.resolve()
    without, _ = resolve("auto", MethodOptions())
    if is_shipped:
        return (
            f"rsfix correct --method auto runs {without} (this is the shipped file; --weights {path.name} runs {given})"
        )
    return f"rsfix correct --method auto --weights {path.name} runs {given}; without --weights it runs {without}"


def register(app: typer.Typer) -> None:
    app.add_typer(weights_app, name="weights")
