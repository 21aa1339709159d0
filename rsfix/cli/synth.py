"""``rsfix synth OUT``: write simulated rolling-shutter sequences in the Carla-RS layout.

Each sequence folder ``seq_NNNN`` holds ``%04d_rs.png``, ``%04d_gs_f.png``, ``%04d_gs_m.png``,
``%04d_mask.png`` (0/255), ``meta.json`` (gamma, motion, textures, settings), ``gt_vel.log``
(one row per frame: angular velocity rad/frame x y z, velocity x y z, so Carla-RS tools
recognise the folder) and, with ``--flows``, ``%04d_flow.npz`` (``flow`` [2, H, W, 2] float32
and ``flow_valid`` [2, H, W] bool of pair (i-1, i) to frame i's ``gs_f``).

A sequence is written into a hidden ``.seq_NNNN.partial`` folder and renamed when complete,
so an interrupted run never leaves a half-written sequence that loaders would pick up.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from rsfix.cli.common import MotionPreset, PlainHelp, fail

MOTION_CHOICES = tuple(m.value for m in MotionPreset)
SCENE_CHOICES = ("planes", "plane")
TEXTURE_CHOICES = ("train", "val", "procedural", "all")
REALISM_CHOICES = ("clean", "driving", "handheld")


def parse_gamma(text: str) -> float | tuple[float, float]:
    """``"0.8"`` -> 0.8, ``"0.5:1"`` -> (0.5, 1.0); ValueError with a one-line message otherwise."""
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"--gamma must be a number or a range a:b, got {text!r}") from None
    if len(values) > 2 or any(not (0.0 <= v <= 2.0) for v in values) or (len(values) == 2 and values[0] > values[1]):
        raise ValueError(f"--gamma must be in [0, 2] (a range a:b with a <= b), got {text!r}")
    return values[0] if len(values) == 1 else (values[0], values[1])


def _to_png(image: Any) -> Any:
    """[H, W, 3] float RGB in [0, 1] -> uint8 BGR for cv2.imwrite; [H, W] bool -> uint8 0/255."""
    import numpy as np

    if image.dtype == bool:
        return image.astype(np.uint8) * 255
    return np.ascontiguousarray((np.clip(image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)[..., ::-1])


def _write_sequence(job: tuple[Path, int, Any, int, bool, int]) -> str:
    """Render and write sequence ``index`` (may run in a worker process); returns the folder name.

    ``job`` = (out folder, sequence index, SynthConfig, frames, write flows, run seed).
    """
    import json
    import shutil

    import cv2
    import numpy as np

    from rsfix.data.synth import render_sequence, sample_seed

    out, index, cfg, n_frames, flows, run_seed = job
    cv2.setNumThreads(1)  # one process per core: no nested threading
    seed = sample_seed(run_seed, index)
    name = f"seq_{index:04d}"
    partial = out / f".{name}.partial"
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    try:
        seq = render_sequence(seed, cfg, n_frames, flows=flows)
        for k in range(n_frames):
            for key in ("rs", "gs_f", "gs_m", "mask"):
                path = partial / f"{k:04d}_{key}.png"
                if not cv2.imwrite(str(path), _to_png(seq[key][k])):
                    raise OSError(f"cannot write {path}")
            if flows and k > 0:
                np.savez_compressed(partial / f"{k:04d}_flow.npz", flow=seq["flow"][k], flow_valid=seq["flow_valid"][k])
        meta = dict(seq["meta"])
        meta.update(
            {
                "width": cfg.width,
                "height": cfg.height,
                "sequence_index": index,
                "flows": flows,
                "generator": "rsfix synth",
            }
        )
        motion = meta["motion"]
        rows = [list(motion["omega"]) + list(motion["velocity"]) for _ in range(n_frames)]
        np.savetxt(partial / "gt_vel.log", np.asarray(rows), fmt="%.8f")
        (partial / "meta.json").write_text(json.dumps(meta, indent=1))
        final = out / name
        if final.exists():
            shutil.rmtree(final)
        partial.rename(final)
    finally:
        if partial.exists():
            shutil.rmtree(partial)
    return name


def _write_pair(job: tuple[Path, int, Any, int, str]) -> str:
    """Render and write pair ``index`` in the pair-folder layout of ``rsfix eval --pairs``.

    ``job`` = (out folder, pair index, SynthConfig, run seed, folder prefix); pair i is
    ``render_pair(seed + i)`` (so ``--seed 2147483648 --textures val`` gives exactly ``rsfix
    eval --synth-val``'s pairs). Written into a hidden folder and renamed when complete.
    """
    import json
    import shutil

    import cv2

    from rsfix.data.synth import render_pair

    out, index, cfg, run_seed, prefix = job
    cv2.setNumThreads(1)
    name = f"{prefix}-{index:04d}"
    partial = out / f".{name}.partial"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    try:
        pair = render_pair(run_seed + index, cfg)
        images = {"rs_0": pair["rs"][0], "rs_1": pair["rs"][1], "gs_first": pair["gs_f"], "gs_middle": pair["gs_m"]}
        for key, image in images.items():
            if not cv2.imwrite(str(partial / f"{key}.png"), _to_png(image)):
                raise OSError(f"cannot write {partial / key}.png")
        meta = {**pair["meta"], "width": cfg.width, "height": cfg.height, "generator": "rsfix synth --layout pairs"}
        (partial / "meta.json").write_text(json.dumps(meta, indent=1, default=str))
        final = out / name
        if final.exists():
            shutil.rmtree(final)
        partial.rename(final)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    return name


def synth_command(
    out: Annotated[Path, typer.Argument(help="Output folder (created; must be empty unless --force).")],
    sequences: Annotated[int, typer.Option("--sequences", "-n", help="Number of sequences.")] = 10,
    frames: Annotated[int, typer.Option("--frames", help="Frames per sequence.")] = 10,
    width: Annotated[int, typer.Option("--width", help="Image width in pixels.")] = 640,
    height: Annotated[int, typer.Option("--height", help="Image height in pixels.")] = 480,
    gamma: Annotated[
        str, typer.Option("--gamma", help="Readout time / frame period: a number or a range a:b sampled per sequence.")
    ] = "1.0",
    motion: Annotated[
        str, typer.Option("--motion", help="Motion preset: smooth, vibration, mixed or rotation.")
    ] = "mixed",
    scene: Annotated[
        str,
        typer.Option("--scene", help="planes (background + foreground planes) or plane (one fronto-parallel plane)."),
    ] = "planes",
    textures: Annotated[
        str, typer.Option("--textures", help="Texture set: train, val, procedural or all (see docs/data.md).")
    ] = "train",
    realism: Annotated[
        str,
        typer.Option(
            "--realism",
            help=(
                "clean (exact renders), or a preset calibrated on real pairs: driving or handheld "
                "(docs/realistic-sim.md; replaces --motion and --scene, degrades the RS frames)."
            ),
        ),
    ] = "clean",
    seed: Annotated[int, typer.Option("--seed", help="Run seed; sequence i uses a seed derived from (seed, i).")] = 0,
    workers: Annotated[int, typer.Option("--workers", "-j", help="Parallel worker processes (over sequences).")] = 1,
    flows: Annotated[
        bool, typer.Option("--flows", help="Also write ground-truth undistortion flows (%04d_flow.npz).")
    ] = False,
    layout: Annotated[
        str,
        typer.Option(
            "--layout",
            help=(
                "carla: sequences seq_NNNN/ (Carla-RS layout); pairs: pair folders synth-NNNN/ with rs_0.png, "
                "rs_1.png, gs_first.png, gs_middle.png, as rsfix eval --pairs reads (--sequences pairs; pair i "
                "is seed + i)."
            ),
        ),
    ] = "carla",
    force: Annotated[
        bool, typer.Option("--force", help="Write into a non-empty folder, replacing its seq_* folders.")
    ] = False,
) -> None:
    """Simulate rolling-shutter sequences with exact ground truth, in the Carla-RS layout."""
    if motion not in MOTION_CHOICES:
        fail(f"--motion must be one of {', '.join(MOTION_CHOICES)}, got {motion!r}")
    if scene not in SCENE_CHOICES:
        fail(f"--scene must be one of {', '.join(SCENE_CHOICES)}, got {scene!r}")
    if textures not in TEXTURE_CHOICES:
        fail(f"--textures must be one of {', '.join(TEXTURE_CHOICES)}, got {textures!r}")
    if realism not in REALISM_CHOICES:
        fail(f"--realism must be one of {', '.join(REALISM_CHOICES)}, got {realism!r}")
    if layout not in ("carla", "pairs"):
        fail(f"--layout must be carla or pairs, got {layout!r}")
    if sequences < 1 or frames < 2 or workers < 1:
        fail("--sequences and --workers must be >= 1 and --frames >= 2")
    if width < 8 or height < 8:
        fail(f"--width and --height must be >= 8, got {width}x{height}")
    try:
        gamma_value = parse_gamma(gamma)
    except ValueError as e:
        fail(str(e))
    if out.exists() and not out.is_dir():
        fail(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        fail(f"{out} is not empty; pass --force to replace its sequences")

    import shutil
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from tqdm import tqdm

    from rsfix.data.synth import SynthConfig
    from rsfix.data.textures import available_sources

    try:
        available_sources(textures)
    except FileNotFoundError as e:
        fail(str(e))
    cfg = SynthConfig(
        width=width, height=height, gamma=gamma_value, motion=motion, scene=scene, textures=textures, realism=realism
    )
    out.mkdir(parents=True, exist_ok=True)
    if force:
        for old in (*out.glob("seq_*"), *out.glob("synth-*")):
            if (old / "meta.json").is_file():
                shutil.rmtree(old)
    if layout == "pairs":
        work, jobs = _write_pair, [(out, i, cfg, seed, "synth") for i in range(sequences)]
    else:
        work, jobs = _write_sequence, [(out, i, cfg, frames, flows, seed) for i in range(sequences)]
    bar = tqdm(total=sequences, desc="synth", unit="pair" if layout == "pairs" else "seq", file=sys.stderr)
    try:
        if workers == 1:
            for job in jobs:
                work(job)
                bar.update(1)
        else:
            with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
                for _ in pool.map(work, jobs):
                    bar.update(1)
    except OSError as e:
        fail(f"writing {out} failed: {e}")
    finally:
        bar.close()
    what = f"{sequences} pair folders" if layout == "pairs" else f"{sequences} sequences of {frames} frames"
    typer.echo(f"wrote {what} ({width}x{height}) to {out}", err=True)


def register(app: typer.Typer) -> None:
    """Add ``rsfix synth`` to the application."""
    app.command("synth", rich_help_panel="Data", cls=PlainHelp)(synth_command)
