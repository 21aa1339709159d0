"""Draw a training log (log.jsonl of ``rsfix train``) as a PNG loss curve.

Usage: python scripts/plot_log.py runs/cmp-flow-long/log.jsonl docs/img/training_loss.png [--smooth 25]
       python scripts/plot_log.py runs/a/log.jsonl out.png --vs runs/b/log.jsonl [--samples N]

Plots the weighted total, the full-resolution L1 (x20, as in the total), the flow EPE
(unweighted, px) and the EPE zero flows would have (if logged) against training samples,
log-scaled y, with a moving average; ``--vs`` draws runs side by side on linear axes.
Drawn with OpenCV (always installed with rsfix).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

# (log key, legend, BGR colour); flow_zero = the EPE of all-zero flows on the same batch.
SERIES = (
    ("total", "total loss", (200, 60, 20)),
    ("recon_full", "full-res L1 x20", (30, 140, 30)),
    ("flow", "flow EPE px", (20, 60, 200)),
    ("flow_zero", "zero-flow EPE px", (150, 150, 150)),
)


def read_log(path: Path) -> list[dict]:
    """Records of log.jsonl; a step logged twice (a resumed run) keeps its last record."""
    by_step: dict[int, dict] = {}
    for line in path.read_text().splitlines():
        if line.strip():
            rec = json.loads(line)
            by_step[rec["step"]] = rec
    return [by_step[k] for k in sorted(by_step)]


def moving_average(y: np.ndarray, n: int) -> np.ndarray:
    """Trailing mean over up to ``n`` values (same length as ``y``)."""
    c = np.cumsum(np.insert(y, 0, 0.0))
    idx = np.arange(1, len(y) + 1)
    lo = np.maximum(idx - n, 0)
    return (c[idx] - c[lo]) / (idx - lo)


RUN_COLOURS = ((200, 60, 20), (20, 60, 200), (30, 140, 30), (150, 60, 150))  # BGR per compared run


def draw_panel(
    img: np.ndarray,
    box: tuple[int, int, int, int],
    curves: list[tuple[np.ndarray, np.ndarray, str, tuple[int, int, int]]],
    title: str,
    zero_line: bool = False,
    log_y: bool = False,
) -> None:
    """Line plot of ``curves`` (x, y, label, BGR) into ``img`` inside box (x0, y0, x1, y1);
    ``log_y``: logarithmic y axis with a grid line per decade (values <= 0 are clipped)."""
    import cv2

    x0, y0, x1, y1 = box
    left, bottom, top = 60, 35, 30
    if log_y:  # plot log10(y); positive values only
        floor = min(float(c[1][c[1] > 0].min()) for c in curves if (c[1] > 0).any())
        curves = [(cx, np.log10(np.maximum(cy, floor)), label, bgr) for cx, cy, label, bgr in curves]
    xs = np.concatenate([c[0] for c in curves])
    ys = np.concatenate([c[1] for c in curves] + ([np.zeros(1)] if zero_line else []))
    xlo, xhi = float(xs.min()), float(max(xs.max(), xs.min() + 1))
    ylo, yhi = float(ys.min()), float(ys.max())
    if log_y:
        ylo, yhi = float(np.floor(ylo)), float(max(np.ceil(yhi), np.floor(ylo) + 1))
        ticks = [(float(d), f"1e{d}") for d in range(int(ylo), int(yhi) + 1)]
    else:
        pad = 0.05 * max(yhi - ylo, 1e-9)
        ticks = [(float(v), f"{v:.3g}") for v in np.linspace(ylo, yhi, 5)]
        ylo, yhi = ylo - pad, yhi + pad
    px = lambda v: x0 + left + (v - xlo) / (xhi - xlo) * (x1 - x0 - left - 10)  # noqa: E731
    py = lambda v: y0 + top + (yhi - v) / (yhi - ylo) * (y1 - y0 - top - bottom)  # noqa: E731
    cv2.rectangle(img, (x0 + left, y0 + top), (x1 - 10, y1 - bottom), (0, 0, 0), 1)
    for v, text in ticks:
        yy = int(py(v))
        cv2.line(img, (x0 + left, yy), (x1 - 10, yy), (230, 230, 230), 1)
        cv2.putText(img, text, (x0 + 2, yy + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (80, 80, 80), 1, cv2.LINE_AA)
    for v in np.linspace(xlo, xhi, 4):
        cv2.putText(
            img,
            f"{int(v)}",
            (min(int(px(v)) - 15, x1 - 50), y1 - bottom + 16),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.38,
            (80, 80, 80),
            1,
            cv2.LINE_AA,
        )
    if zero_line:
        cv2.line(img, (x0 + left, int(py(0.0))), (x1 - 10, int(py(0.0))), (120, 120, 120), 1)
    for i, (cx, cy, label, bgr) in enumerate(curves):
        pts = np.stack([px(cx), py(cy)], 1).astype(np.int32)
        cv2.polylines(img, [pts], False, bgr, 2, cv2.LINE_AA)
        cv2.putText(
            img, label, (x0 + left + 8, y0 + top + 18 + 16 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.42, bgr, 1, cv2.LINE_AA
        )
    cv2.putText(img, title, (x0 + left, y0 + 20), cv2.FONT_HERSHEY_SIMPLEX, 0.48, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(
        img,
        "training samples",
        ((x0 + x1) // 2 - 50, y1 - 8),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.42,
        (0, 0, 0),
        1,
        cv2.LINE_AA,
    )


def plot_run(log: Path, out: Path, smooth: int) -> None:
    """One run's SERIES over training samples, log-scaled y, moving average over ``smooth`` records."""
    import cv2

    recs = read_log(log)
    if not recs:
        raise SystemExit(f"{log}: no records")
    x = np.array([r["samples"] for r in recs], float)
    curves = []
    for key, label, bgr in SERIES:
        # A key may be missing from older records (a field added mid-run): plot where present.
        has = np.array([key in r for r in recs])
        y = np.array([r[key] for r in recs if key in r], float)
        if key == "recon_full":
            y = 20 * y
        if (y > 0).any():
            curves.append((x[has], moving_average(y, smooth), label, bgr))
    img = np.full((450, 800, 3), 255, np.uint8)
    draw_panel(
        img, (0, 0, 800, 450), curves, f"{log.parent.name}: {recs[-1]['step']} steps, {int(x[-1])} samples", log_y=True
    )
    if not cv2.imwrite(str(out), img):
        raise SystemExit(f"cannot write {out}")


def plot_compare(logs: list[Path], out: Path, smooth: int, samples: int | None) -> None:
    """Runs side by side: full-resolution L1, and flow EPE minus the zero-flow EPE (below 0:
    the flows carry information about the input), each over training samples."""
    import cv2

    l1, gain = [], []
    for i, log in enumerate(logs):
        recs = [r for r in read_log(log) if samples is None or r["samples"] <= samples]
        if not recs:
            raise SystemExit(f"{log}: no records")
        x = np.array([r["samples"] for r in recs], float)
        colour = RUN_COLOURS[i % len(RUN_COLOURS)]
        l1.append(
            (x, moving_average(np.array([r["recon_full"] for r in recs], float), smooth), log.parent.name, colour)
        )
        with_flow = [r for r in recs if r.get("flow_zero", 0) > 0]
        if with_flow:
            xf = np.array([r["samples"] for r in with_flow], float)
            d = np.array([r["flow"] - r["flow_zero"] for r in with_flow], float)
            gain.append((xf, moving_average(d, smooth), log.parent.name, colour))
    img = np.full((420, 1000, 3), 255, np.uint8)
    draw_panel(img, (0, 0, 500, 420), l1, "full-resolution L1 (lower is better)")
    if gain:
        draw_panel(img, (500, 0, 1000, 420), gain, "flow EPE - zero-flow EPE, px (< 0: flows learned)", zero_line=True)
    if not cv2.imwrite(str(out), img):
        raise SystemExit(f"cannot write {out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path)
    ap.add_argument("png", type=Path)
    ap.add_argument("--smooth", type=int, default=25, help="moving-average length in log records")
    ap.add_argument(
        "--vs",
        type=Path,
        action="append",
        default=[],
        metavar="LOG",
        help="compare with this run (repeatable): two panels, one curve per run",
    )
    ap.add_argument(
        "--samples", type=int, default=None, help="with --vs: only the first N training samples (same budget)"
    )
    args = ap.parse_args()
    if args.vs:
        plot_compare([args.log, *args.vs], args.png, args.smooth, args.samples)
        print(f"wrote {args.png}")
        return
    plot_run(args.log, args.png, args.smooth)
    print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
