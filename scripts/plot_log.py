"""Draw a training log (log.jsonl of ``rsfix train``) as a PNG loss curve.

Usage: python scripts/plot_log.py runs/default/log.jsonl docs/loss_curve.png [--smooth 25]
       python scripts/plot_log.py runs/a/log.jsonl out.png --vs runs/b/log.jsonl [--samples N]

Plots the weighted total, the full-resolution L1 (x20, as in the total), the flow EPE
(unweighted, px) and the EPE zero flows would have (if logged) against training samples, log-scaled y, with a moving average. Uses
matplotlib when it is installed, otherwise draws with OpenCV (always available in rsfix).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

# (log key, legend, BGR colour); flow_zero = the EPE of all-zero flows on the same batch.
SERIES = (("total", "total loss", (200, 60, 20)), ("recon_full", "full-res L1 x20", (30, 140, 30)),
          ("flow", "flow EPE px", (20, 60, 200)), ("flow_zero", "zero-flow EPE px", (150, 150, 150)))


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


def plot_matplotlib(x: np.ndarray, series: dict[str, tuple[np.ndarray, np.ndarray]], out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    for key, label, bgr in SERIES:
        if key in series:
            ax.semilogy(*series[key], label=label, color=tuple(c / 255 for c in bgr[::-1]))
    ax.set_xlabel("training samples")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out)


def plot_cv2(x: np.ndarray, series: dict[str, tuple[np.ndarray, np.ndarray]], out: Path, title: str) -> None:
    import cv2

    w, h, left, right, top, bottom = 800, 450, 70, 20, 40, 50
    img = np.full((h, w, 3), 255, np.uint8)
    vals = np.concatenate([v[v > 0] for _, v in series.values()])
    lo, hi = np.log10(vals.min()), np.log10(vals.max())
    lo, hi = np.floor(lo), np.ceil(hi) if hi > lo else lo + 1
    px = lambda xv: left + (xv - x[0]) / max(x[-1] - x[0], 1) * (w - left - right)  # noqa: E731
    py = lambda yv: top + (hi - np.log10(np.maximum(yv, 10**lo))) / (hi - lo) * (h - top - bottom)  # noqa: E731
    for d in range(int(lo), int(hi) + 1):
        y = int(py(10.0**d))
        cv2.line(img, (left, y), (w - right, y), (225, 225, 225), 1)
        cv2.putText(img, f"1e{d}", (5, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (80, 80, 80), 1, cv2.LINE_AA)
    for xv in np.linspace(x[0], x[-1], 5):
        cv2.putText(img, f"{int(xv)}", (int(px(xv)) - 15, h - bottom + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (80, 80, 80), 1, cv2.LINE_AA)
    cv2.rectangle(img, (left, top), (w - right, h - bottom), (0, 0, 0), 1)
    for i, (key, label, bgr) in enumerate(SERIES):
        if key not in series:
            continue
        xs, ys = series[key]
        pts = np.stack([px(xs), py(ys)], 1).astype(np.int32)
        cv2.polylines(img, [pts], False, bgr, 1, cv2.LINE_AA)
        cv2.putText(img, label, (w - right - 150, top + 18 + 16 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.45, bgr, 1, cv2.LINE_AA)
    cv2.putText(img, title, (left, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "training samples", (w // 2 - 60, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    if not cv2.imwrite(str(out), img):
        raise SystemExit(f"cannot write {out}")


RUN_COLOURS = ((200, 60, 20), (20, 60, 200), (30, 140, 30), (150, 60, 150))  # BGR per compared run


def draw_panel(img: np.ndarray, box: tuple[int, int, int, int], curves: list[tuple[np.ndarray, np.ndarray, str, tuple[int, int, int]]],
               title: str, zero_line: bool = False) -> None:
    """Linear-axis line plot of ``curves`` (x, y, label, BGR) into ``img`` inside box (x0, y0, x1, y1)."""
    import cv2

    x0, y0, x1, y1 = box
    left, bottom, top = 60, 35, 30
    xs = np.concatenate([c[0] for c in curves])
    ys = np.concatenate([c[1] for c in curves] + ([np.zeros(1)] if zero_line else []))
    xlo, xhi = float(xs.min()), float(max(xs.max(), xs.min() + 1))
    ylo, yhi = float(ys.min()), float(ys.max())
    pad = 0.05 * max(yhi - ylo, 1e-9)
    ylo, yhi = ylo - pad, yhi + pad
    px = lambda v: x0 + left + (v - xlo) / (xhi - xlo) * (x1 - x0 - left - 10)  # noqa: E731
    py = lambda v: y0 + top + (yhi - v) / (yhi - ylo) * (y1 - y0 - top - bottom)  # noqa: E731
    cv2.rectangle(img, (x0 + left, y0 + top), (x1 - 10, y1 - bottom), (0, 0, 0), 1)
    for v in np.linspace(ylo + pad, yhi - pad, 5):
        yy = int(py(v))
        cv2.line(img, (x0 + left, yy), (x1 - 10, yy), (230, 230, 230), 1)
        cv2.putText(img, f"{v:.3g}", (x0 + 2, yy + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (80, 80, 80), 1, cv2.LINE_AA)
    for v in np.linspace(xlo, xhi, 4):
        cv2.putText(img, f"{int(v)}", (int(px(v)) - 15, y1 - bottom + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (80, 80, 80), 1, cv2.LINE_AA)
    if zero_line:
        cv2.line(img, (x0 + left, int(py(0.0))), (x1 - 10, int(py(0.0))), (120, 120, 120), 1)
    for i, (cx, cy, label, bgr) in enumerate(curves):
        pts = np.stack([px(cx), py(cy)], 1).astype(np.int32)
        cv2.polylines(img, [pts], False, bgr, 2, cv2.LINE_AA)
        cv2.putText(img, label, (x0 + left + 8, y0 + top + 18 + 16 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.42, bgr, 1, cv2.LINE_AA)
    cv2.putText(img, title, (x0 + left, y0 + 20), cv2.FONT_HERSHEY_SIMPLEX, 0.48, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "training samples", ((x0 + x1) // 2 - 50, y1 - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)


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
        l1.append((x, moving_average(np.array([r["recon_full"] for r in recs], float), smooth), log.parent.name, colour))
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
    ap.add_argument("--vs", type=Path, action="append", default=[], metavar="LOG",
                    help="compare with this run (repeatable): two panels, one curve per run")
    ap.add_argument("--samples", type=int, default=None, help="with --vs: only the first N training samples (same budget)")
    args = ap.parse_args()
    if args.vs:
        plot_compare([args.log, *args.vs], args.png, args.smooth, args.samples)
        print(f"wrote {args.png}")
        return
    recs = read_log(args.log)
    if not recs:
        raise SystemExit(f"{args.log}: no records")
    x = np.array([r["samples"] for r in recs], float)
    series = {}
    for key, _, _ in SERIES:
        # A key may be missing from older records (a field added mid-run): plot where present.
        has = np.array([key in r for r in recs])
        y = np.array([r[key] for r in recs if key in r], float)
        if key == "recon_full":
            y = 20 * y
        if (y > 0).any():
            series[key] = (x[has], moving_average(y, args.smooth))
    title = f"{args.log.parent.name}: {recs[-1]['step']} steps, {int(x[-1])} samples"
    try:
        plot_matplotlib(x, series, args.png, title)
    except ImportError:
        plot_cv2(x, series, args.png, title)
    print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
