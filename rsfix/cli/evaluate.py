"""``rsfix eval``: PSNR / SSIM of any registered method (and identity) on datasets or simulated pairs."""

from __future__ import annotations

import json
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from rsfix.cli.common import MotionPreset, PlainHelp, Precision, UserError, cli_errors
from rsfix.methods.registry import HYBRID_WEIGHTS_NAME, method_names

# The registry's methods and the do-nothing baseline.
EvalMethod = Enum("EvalMethod", {n: n for n in (*method_names(), "identity")}, type=str)  # type: ignore[misc]


def _table(summary: dict[str, dict[str, float]], title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=title)
    for col in ("method", "pairs", "PSNR dB", "PSNR masked dB", "SSIM", "SSIM (paper)"):
        t.add_column(col, justify="left" if col == "method" else "right")
    for name, r in summary.items():
        t.add_row(
            name,
            str(int(r["pairs"])),
            f"{r['psnr']:.2f}",
            f"{r['psnr_masked']:.2f}",
            f"{r['ssim']:.4f}",
            f"{r['ssim_paper']:.4f}",
        )
    Console().print(t)


def eval_command(
    method: Annotated[
        Optional[list[EvalMethod]],
        typer.Option("--method", "-m", help="Methods to score (repeatable); identity is always reported."),
    ] = None,
    weights: Annotated[
        Optional[Path],
        typer.Option("--weights", "-w", help="SUNet weights (.safetensors or official .pth) for --method sunet."),
    ] = None,
    hybrid_weights: Annotated[
        Optional[Path],
        typer.Option("--hybrid-weights", help="Hybrid weights for --method hybrid (rsfix ships none yet)."),
    ] = None,
    data: Annotated[
        Optional[Path], typer.Option("--data", help="Carla-RS / Fastec-RS / synth folder (full-size pairs).")
    ] = None,
    pairs: Annotated[
        Optional[Path],
        typer.Option(
            "--pairs",
            help=(
                "A folder of pair folders (rs_0.png, rs_1.png, gs_first.png, optional gs_middle.png and other "
                "methods' <name>_first.png outputs, scored too); per-pair and per-subset table (subset: the "
                "folder name before '-')."
            ),
        ),
    ] = None,
    target: Annotated[
        str,
        typer.Option(
            "--target", help="first or middle scanline (--pairs: gs_<target>.png; --synth-val: the pairs' target)."
        ),
    ] = "first",
    quality: Annotated[
        str, typer.Option("--quality", help="The flow methods' preset: fast, balanced, best or legacy.")
    ] = "balanced",
    realism: Annotated[
        str,
        typer.Option(
            "--realism",
            help=(
                "Simulator preset of --synth-val pairs: clean, or driving / handheld (calibrated on real pairs, "
                "docs/realistic-sim.md)."
            ),
        ),
    ] = "clean",
    synth_val: Annotated[
        int, typer.Option(help="Render N held-out simulator pairs (textures='val', unseen seeds).")
    ] = 0,
    motion: Annotated[MotionPreset, typer.Option(help="Camera motion of --synth-val pairs.")] = MotionPreset.smooth,
    synth_width: Annotated[int, typer.Option(help="Width of --synth-val pairs.")] = 320,
    synth_height: Annotated[int, typer.Option(help="Height of --synth-val pairs.")] = 240,
    readout: Annotated[
        str,
        typer.Option(
            help=(
                "Readout/frame period for the flow methods (and of --synth-val pairs), or auto: "
                "resolved per pair from its own frames as rsfix correct does (a pair cannot tell: 1.0)."
            )
        ),
    ] = "1.0",
    limit: Annotated[int, typer.Option(help="Score at most N pairs (0 = all).")] = 0,
    device: Annotated[str, typer.Option(help="Device for SUNet: cpu, cuda, cuda:1, mps.")] = "cpu",
    precision: Annotated[Precision, typer.Option(help="SUNet's precision, as for rsfix correct.")] = Precision.auto,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON instead of a table.")] = False,
    csv: Annotated[Optional[Path], typer.Option("--csv", help="Write per-pair scores to this CSV file.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Score correction methods: PSNR (plain and masked, CRM-style), SSIM (scikit-image and paper)."""
    methods = [m.value for m in dict.fromkeys(method or [EvalMethod.flow]) if m.value != "identity"]
    if sum((data is not None, pairs is not None, synth_val > 0)) != 1:
        raise UserError("pass exactly one of --data DIR, --pairs DIR or --synth-val N")
    if target not in ("first", "middle"):
        raise UserError(f"--target must be first or middle, got {target!r}")
    if realism not in ("clean", "driving", "handheld"):
        raise UserError(f"--realism must be clean, driving or handheld, got {realism!r}")
    if "sunet" in methods and weights is None:
        raise UserError("--method sunet needs --weights PATH")
    if "hybrid" in methods and hybrid_weights is None:
        from rsfix.methods.registry import shipped_file

        hybrid_weights = shipped_file(HYBRID_WEIGHTS_NAME)
        if hybrid_weights is None:
            raise UserError(f"--method hybrid needs --hybrid-weights PATH (rsfix ships no {HYBRID_WEIGHTS_NAME})")
    for path in (weights, hybrid_weights):
        if path is not None and not path.is_file():
            raise UserError(f"{path}: no such weights file")
    for folder in (data, pairs):
        if folder is not None and not folder.is_dir():
            raise UserError(f"{folder}: no such data folder")
    if csv is not None and not csv.parent.is_dir():
        raise UserError(f"{csv.parent}: no such folder for --csv")
    from rsfix.methods.readout import parse_readout

    try:
        spec = parse_readout(readout)
    except ValueError as e:
        raise UserError(str(e)) from None
    auto_readout = not isinstance(spec, float) and spec.auto
    if not isinstance(spec, float) and not auto_readout:
        raise UserError("rsfix eval takes --readout auto or a fraction of the frame period (pairs have no frame rate)")
    if auto_readout and synth_val:
        raise UserError("--synth-val renders its pairs at a readout: give --readout a number")
    value = spec if isinstance(spec, float) else 1.0

    from rsfix.evaluation.evaluate import (
        AutoReadoutMethod,
        IdentityMethod,
        build_method,
        evaluate,
        folder_samples,
        pair_folder_samples,
        summarize,
        summarize_subsets,
        synth_val_samples,
    )
    from rsfix.methods.registry import METHODS, MethodError

    runners = [IdentityMethod()]
    for name in methods:
        files = {"sunet": weights, "hybrid": hybrid_weights}
        options: dict[str, Any] = dict(
            weights=files.get(name, weights if name == "auto" else None),
            target=target,
            quality=quality,
            device=device,
            precision=precision.value,
        )
        try:
            if auto_readout and (name == "auto" or not METHODS[name].learned):
                build_method(name, readout=1.0, **options)  # fail now, not on the first pair
                runners.append(AutoReadoutMethod(name, _resolve_auto, **options))
            else:
                runners.append(build_method(name, readout=value, **options))
        except MethodError as e:
            raise UserError(str(e)) from None
    if data is not None:
        samples = folder_samples(str(data))
        title = str(data)
    elif pairs is not None:
        samples = pair_folder_samples(pairs, target)
        title = f"{pairs} (target {target})"
    else:
        samples = synth_val_samples(synth_val, synth_width, synth_height, motion.value, value, realism, target)
        what = motion.value if realism == "clean" else f"realism={realism}"
        title = f"synth val {synth_val} x {synth_width}x{synth_height} {what}"
    try:
        scores = evaluate(samples, runners, limit=limit or (synth_val if synth_val else 0), progress=not quiet)
    except ValueError as e:
        raise UserError(str(e)) from None
    if not scores:
        raise UserError("no pairs to evaluate")
    summary = summarize(scores)
    subsets = summarize_subsets(scores)
    resolved = _resolved_readouts(runners)
    if resolved:
        typer.echo("readout auto: " + "; ".join(resolved), err=True)
    if csv is not None:
        import csv as csvlib

        tmp = csv.with_name(csv.name + ".part")
        with tmp.open("w", newline="") as f:
            writer = csvlib.writer(f)
            writer.writerow(["pair", "subset", "method", "psnr", "psnr_masked", "ssim", "ssim_paper"])
            for s in scores:
                writer.writerow(
                    [s.pair, s.subset, s.method]
                    + [f"{getattr(s, k):.6f}" for k in ("psnr", "psnr_masked", "ssim", "ssim_paper")]
                )
        tmp.replace(csv)
    if as_json:
        out = {"data": title, "methods": summary, "readout": "auto" if auto_readout else value}
        if resolved:
            out["readout_resolved"] = resolved
        if subsets:
            out["subsets"] = subsets
            out["pairs"] = [dict(vars(s)) for s in scores]
        typer.echo(json.dumps(out, indent=2))
        return
    if pairs is not None:
        _pair_table(scores, title)
    for sub, summ in subsets.items():
        _table(summ, f"{title}: {sub} (mean of {int(next(iter(summ.values()))['pairs'])} pairs)")
    _table(summary, title)


def _resolve_auto(frames: list) -> tuple[float, str]:
    """``--readout auto`` for frames without a file, as ``rsfix correct`` resolves it."""
    from rsfix.methods.readout import ReadoutSpec, resolve_readout

    res = resolve_readout(ReadoutSpec(auto=True), frames, 30.0)
    return res.value, res.source


def _resolved_readouts(runners: list) -> list[str]:
    """What ``--readout auto`` resolved to, per method: "flow: 6 pairs fallback 1.00"."""
    from collections import Counter

    out = []
    for r in runners:
        counts = Counter(getattr(r, "resolved", ()))
        if counts:
            parts = ", ".join(f"{n} pairs {source} {value:.2f}" for (value, source), n in sorted(counts.items()))
            out.append(f"{r.name}: {parts}")
    return out


def _pair_table(scores: list, title: str) -> None:
    """One row per pair, one PSNR / SSIM column per method."""
    from rich.console import Console
    from rich.table import Table

    methods = list(dict.fromkeys(s.method for s in scores))
    t = Table(title=f"{title}: per pair (PSNR dB / SSIM)")
    t.add_column("pair", justify="left")
    for m in methods:
        t.add_column(m, justify="right")
    for pair in dict.fromkeys(s.pair for s in scores):
        row = {s.method: s for s in scores if s.pair == pair}
        t.add_row(pair, *(f"{row[m].psnr:.2f} / {row[m].ssim:.3f}" if m in row else "" for m in methods))
    Console().print(t)


def register(app: typer.Typer) -> None:
    app.command("eval", no_args_is_help=True, cls=PlainHelp)(cli_errors(eval_command))
