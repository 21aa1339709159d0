"""``rsfix readout IN...``: what is my camera's readout? Estimate it from footage, optionally save it.

Exit codes: 0 when every input got an answer ("cannot tell" is an answer: value null in
``--json``, with the reason and what footage would tell); 1 for an input that cannot be read
or has fewer than 2 frames.
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from rsfix.cli.common import PlainHelp, UserError, cli_errors, parse_fps
from rsfix.cli.options import ScanOpt
from rsfix.pipeline.scan import Scan
from rsfix.video.reader import STDIO

WHAT_TELLS = (
    "film something textured with motion that changes: a pan that starts, slows or turns back, "
    "hand-held sway, or camera shake; a steady pan or a tripod shot cannot tell"
)


def _frames_of(src: str, fps: Fraction | None, max_frames: int, scan: Scan) -> tuple[list[Any], Fraction]:
    """The first ``max_frames`` RGB frames (sensor orientation) of a folder or stdin, and the frame rate."""
    import itertools

    from rsfix.pipeline.scan import to_top_to_bottom
    from rsfix.video import open_source

    reader = open_source(src, fps=fps, threads=False, audio=False)
    try:
        frames = [to_top_to_bottom(f, scan) for f in itertools.islice(iter(reader), max_frames)]
        return frames, Fraction(reader.info.fps)
    finally:
        reader.close()


def _one(src: str, scan: Scan, focal_px: float | None, fps: Fraction | None, save: bool) -> dict[str, Any]:
    """The answer for one input, as its ``--json`` object; UserError for an unreadable input."""
    from rsfix.methods.flow.readout import estimate_readout
    from rsfix.methods.readout import LOOKAHEAD_MAX_FRAMES
    from rsfix.methods.readout_profiles import save_profile
    from rsfix.pipeline.readout_pass import estimate_file_readout
    from rsfix.video import VideoError
    from rsfix.video.camera import read_camera_mode
    from rsfix.video.reader import av_errors, median_frame_rate, probe

    camera = None
    try:
        if src != STDIO and Path(src).is_file():
            rate = median_frame_rate(src) or Fraction(probe(src).fps)
            camera = read_camera_mode(src)
            res = estimate_file_readout(src, scan=scan, focal_px=focal_px)
            est, used, segments = res.estimate, res.frames, [list(s) for s in res.segments]
            basis = "the whole clip" if res.frames >= res.total else f"{len(res.segments)} windows across the clip"
        else:
            frames, rate = _frames_of(src, fps, LOOKAHEAD_MAX_FRAMES, scan)
            if len(frames) < 2:
                raise ValueError(f"{src}: need at least 2 frames to estimate a readout, got {len(frames)}")
            est = estimate_readout(frames, focal_px=focal_px)
            used, segments = len(frames), [[0, len(frames) - 1]]
            basis = f"the first {len(frames)} frames" + (" (a pipe is read once)" if src == STDIO else "")
    except (ValueError, OSError, VideoError, *av_errors()) as e:
        raise UserError(str(e) if str(e).startswith(str(src)) else f"{src}: {e}") from None
    period_ms = 1000.0 / float(rate)
    out: dict[str, Any] = {
        "input": src,
        "readout": est.value,
        "readout_ms": round(est.value * period_ms, 2) if est.value is not None else None,
        "interval": list(est.interval),
        "interval_ms": [round(v * period_ms, 2) for v in est.interval],
        "alternatives": list(est.alternatives),
        "approximate": est.approximate,
        "reason": est.reason,
        "source": "estimate",
        "basis": basis,
        "frames": used,
        "segments": segments,
        "fps": float(rate),
        "camera": camera.as_dict() if camera is not None else None,
        "saved": None,
    }
    if est.value is None:
        out["what_would_tell"] = WHAT_TELLS
    if save:
        if est.value is None:
            out["save_note"] = "nothing saved: the footage cannot tell the readout"
        elif camera is None or not camera.known:
            out["save_note"] = "nothing saved: the file has no make/model tags, so no later clip could match it"
        else:
            out["saved"] = str(save_profile(camera, est.value, est.interval, str(Path(src).resolve())))
    return out


def _print(r: dict[str, Any]) -> None:
    if r["readout"] is not None:
        lo, hi = r["interval"]
        about = "about " if r["approximate"] else ""
        line = (
            f"{r['input']}: readout {about}{r['readout']:.2f} of the frame period ({r['readout_ms']:.1f} ms at "
            f"{r['fps']:.2f} fps), fits {lo:.2f}-{hi:.2f} ({r['interval_ms'][0]:.1f}-{r['interval_ms'][1]:.1f} ms)"
        )
        if r["approximate"]:
            line += "; approximate (a wider interval than a clear shake gives)"
    else:
        line = f"{r['input']}: {r['reason']}"
    typer.echo(line)
    if r["camera"] is not None:
        c = r["camera"]
        name = f"{c['make']} {c['model']}" if c["make"] and c["model"] else "unknown camera (no make/model tags)"
        typer.echo(f"  camera: {name}, {c['width']}x{c['height']} at {float(Fraction(c['fps'])):.2f} fps")
    typer.echo(f"  from: {r['basis']} ({r['frames']} frames)")
    if r["readout"] is not None and r["approximate"]:
        typer.echo(f"  why: {r['reason']}")
    if r["readout"] is None:
        typer.echo(f"  what would tell: {r['what_would_tell']}")
    else:
        typer.echo(f"  use it: rsfix correct CLIP -o OUT --readout {r['readout_ms']:.1f}ms")
    if r.get("saved"):
        typer.echo(f"  saved for this camera mode in {r['saved']}")
    elif r.get("save_note"):
        typer.echo(f"  {r['save_note']}")


@cli_errors
def readout_command(
    inputs: Annotated[
        list[str], typer.Argument(help="Video file(s), image folder(s), or - for stdin.", show_default=False)
    ],
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list, one object per input.")] = False,
    save: Annotated[
        bool,
        typer.Option(
            "--save",
            help="Store the estimate for this camera mode (make, model, size, fps) in the user's config folder; "
            "--readout auto then uses it for matching clips.",
        ),
    ] = False,
    scan: ScanOpt = Scan.top_to_bottom,
    focal_px: Annotated[
        Optional[float], typer.Option("--focal-px", help="Focal length in pixels (default: the frame width).")
    ] = None,
    fps: Annotated[
        Optional[str], typer.Option("--fps", help="Frame rate of an image folder (default 30).", show_default=False)
    ] = None,
) -> None:
    """Estimate a camera's rolling-shutter readout from its footage (fraction of the frame period and ms)."""
    rate = parse_fps(fps)
    results = [_one(src, Scan(scan), focal_px, rate, save) for src in inputs]
    if as_json:
        typer.echo(json.dumps(results, indent=2))
    else:
        for r in results:
            _print(r)


def register(app: typer.Typer) -> None:
    """Add ``rsfix readout`` to the application."""
    app.command("readout", no_args_is_help=True, cls=PlainHelp)(readout_command)
