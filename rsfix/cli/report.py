"""What the correction commands print: progress bars, one line per input, the ``--json`` summary."""

from __future__ import annotations

import json
import sys
from typing import TYPE_CHECKING, Any

import typer

if TYPE_CHECKING:
    from rsfix.pipeline.job import Job, JobStats


def _width() -> dict[str, Any]:
    """tqdm's size: follow the terminal, or 80x24 on one that reports no size (``script`` and
    some CI terminals say 0x0, where tqdm drew nothing but carriage returns)."""
    import os

    try:
        size = os.get_terminal_size(sys.stderr.fileno())
    except (OSError, ValueError, AttributeError):
        return {"dynamic_ncols": True}  # not a terminal: tqdm's own defaults
    # nrows too: tqdm hides a bar whose line lies below a terminal height of 0.
    return {"dynamic_ncols": True} if size.columns > 0 and size.lines > 0 else {"ncols": 80, "nrows": 24}


FIRST_FRAME_FORMAT = "{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}]"


class _Exact:
    """A tqdm bar whose total never lies: a frame count that was only an estimate (a VFR
    Matroska file declares its duration, not its frames) grows with the frames seen, and the
    bar ends at the count actually done, never short of 100 % or past it. Its rate and ETA
    start after the first frame."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar

    def update(self, n: int = 1) -> None:
        first = self.bar.n == 0 and not self.bar.disable
        if self.bar.total is not None and self.bar.n + n > self.bar.total:
            self.bar.total = self.bar.n + n
        self.bar.update(n)
        if first:
            # The first frame carries the warm-up (the first flows, a model's first pass), which
            # later frames do not cost: rate and ETA count from after it, and show from then on.
            done = self.bar.n
            self.bar.reset(self.bar.total)  # restarts the timer and the rate's moving average
            self.bar.initial = self.bar.n = self.bar.last_print_n = done
            self.bar.bar_format = None
            self.bar.refresh()

    def close(self) -> None:
        if self.bar.total is not None and self.bar.n != self.bar.total:
            self.bar.total = self.bar.n
            self.bar.refresh()
        self.bar.close()


def progress_bar(enabled: bool) -> Any:
    """A factory ``(total_frames, label) -> tqdm`` on stderr, hidden unless ``enabled``."""

    def make(total: int | None, label: str) -> Any:
        from tqdm import tqdm

        # No rate or ETA until the first frame is done (see _Exact.update).
        first = {"bar_format": FIRST_FRAME_FORMAT} if total is not None else {}
        bar = tqdm(total=total, unit="frame", desc=label, disable=not enabled, file=sys.stderr, **_width(), **first)
        return _Exact(bar)

    return make


def seconds_since_launch() -> float | None:
    """Seconds since this process started, imports included (Linux: /proc; None elsewhere)."""
    import os
    from pathlib import Path

    try:
        # Field 22 of /proc/self/stat (the 20th after the parenthesised command name): start
        # time in clock ticks after boot.
        start = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return round(max(0.0, uptime - start / os.sysconf("SC_CLK_TCK")), 3)
    except (OSError, ValueError, IndexError, AttributeError):
        return None


def job_summary(job: "Job", stats: "JobStats", desc: dict[str, Any], batch_size: int) -> dict[str, Any]:
    """The summary of one corrected input (its ``--json`` object)."""
    t = stats.times
    notes = list(desc.get("notes", [])) + stats.notes
    return {
        "input": job.src,
        "output": job.dst,
        "status": "ok",
        "frames": stats.frames,
        "seconds": round(t.wall, 3),
        "fps": round(stats.fps, 3),
        "seconds_since_launch": seconds_since_launch(),
        "batch_size": batch_size,
        **{k: v for k, v in desc.items() if k != "notes"},
        **stats.details,
        "busy_seconds": {"decode": round(t.decode, 3), "compute": round(t.compute, 3), "encode": round(t.encode, 3)},
        "flow_scale_px": stats.flow_scale,
        "notes": notes,
    }


def failed(job: "Job", message: str) -> dict[str, Any]:
    """Print the one ``rsfix: error:`` line of a failed input; return its summary."""
    typer.echo(f"rsfix: error: {message}", err=True)
    return {"input": job.src, "output": job.dst, "status": "failed", "error": message}


def skipped(job: "Job") -> dict[str, Any]:
    return {"input": job.src, "output": job.dst, "status": "skipped", "reason": job.skip}


def report(
    summaries: list[dict[str, Any]], *, as_json: bool, quiet: bool, stdout_has_video: bool, single: bool
) -> None:
    """Print the JSON summary (every input with its status) or one line per finished input.

    Failures were already printed, one ``rsfix: error:`` line each, as they happened.
    """
    if as_json:
        text = json.dumps(summaries[0] if single and len(summaries) == 1 else summaries, indent=2)
        typer.echo(text, err=stdout_has_video)
        return
    if quiet:
        return
    for m in summaries:
        if m["status"] == "skipped":
            typer.echo(f"{m['input']}: skipped ({m['reason']})", err=True)
        if m["status"] != "ok":
            continue
        # What the user waited (from launch: start-up and the readout estimate included), with
        # the correction's own rate beside it, labelled as such.
        waited = f"{m['seconds_since_launch']:.1f} s from launch; " if m.get("seconds_since_launch") else ""
        readout = f"; readout estimate {m['readout_seconds']:.1f} s" if m.get("readout_seconds") else ""
        typer.echo(
            f"{m['input']} -> {m['output']}: {m['frames']} frames, {waited}correction {m['seconds']:.1f} s "
            f"({m['fps']:.2f} frames/s, {m['method']}){readout}",
            err=True,
        )
        for note in m["notes"]:
            typer.echo(f"  note: {note}", err=True)
