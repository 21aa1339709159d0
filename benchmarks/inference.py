"""SUNet inference benchmark: float32 eager reference vs the optimised paths, same input.

Each configuration runs in its own worker process (so peak RSS is per configuration);
the parent asks the workers in turn, round-robin, for a burst of back-to-back pairs
(>= 3 s, at least 2 pairs; the first pair of each burst is not counted: it runs on a CPU
left cold by the other workers' turns), so that the reference and the optimised paths see
the same load on a shared machine and each is measured in the steady state of a video.
Reported: median wall time per pair, pairs/s, median process CPU time, ratio to the
reference, peak RSS (VmHWM) and PSNR of each output against the float32 reference output.

Weights: the golden random weights (tests/fixtures/make_weights.py) through the official
checkpoint mapping; input: the golden RS pair resized to the benchmark size.

    PYTHONPATH=. .venv/bin/python benchmarks/inference.py            # 640x480 and 1280x720
    PYTHONPATH=. .venv/bin/python benchmarks/inference.py --quick    # 640x480, 3 rounds
    PYTHONPATH=. .venv/bin/python benchmarks/inference.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BURST_S = 3.0  # each configuration's turn in a round: back-to-back pairs for at least this long
FIXTURES = ROOT / "tests" / "fixtures"


# ----------------------------------------------------------------------------- worker side
def _peak_rss_mib() -> float:
    """VmHWM of this process in MiB (Linux), else ru_maxrss."""
    status = Path("/proc/self/status")
    if status.exists():
        for line in status.read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _worker(config: str, width: int, height: int, batch: int, compile_: bool, threads: int) -> None:
    """Line protocol on stdin/stdout: 'run' -> {"wall", "cpu"}; 'save PATH'; 'rss'; 'quit'."""
    import imageio.v3 as iio
    import numpy as np
    import torch
    import torch.nn.functional as F

    if threads > 0:
        torch.set_num_threads(threads)

    sys.path.insert(0, str(FIXTURES))
    from make_weights import official_layout_weights

    from rsfix.methods.device import select_device
    from rsfix.methods.sunet.runner import InferenceConfig, SUNetRunner, select_precision
    from rsfix.model import SUNet
    from rsfix.model.checkpoint import map_official_state_dict

    model = SUNet().eval()
    model.load_state_dict(map_official_state_dict(official_layout_weights(), model)[0])
    if config == "fp32-reference":
        cfg = InferenceConfig(torch.device("cpu"), "fp32", channels_last=False)
    elif config == "cpu-optimised":
        dev = torch.device("cpu")
        cfg = InferenceConfig(dev, select_precision("auto", dev), channels_last=True, compile=compile_)
    elif config == "cpu-fp32-fast":  # exact levers only: channels_last + banded cost volume
        cfg = InferenceConfig(torch.device("cpu"), "fp32", channels_last=True, compile=compile_)
    else:  # gpu
        dev = select_device("cuda")
        cfg = InferenceConfig(dev, select_precision("auto", dev), channels_last=True, compile=compile_)
    runner = SUNetRunner(model, cfg)
    pair = [
        F.interpolate(
            torch.from_numpy(iio.imread(FIXTURES / f"rs_{i}.png")).permute(2, 0, 1)[None].float() / 255,
            size=(height, width),
            mode="bilinear",
            align_corners=False,
        )
        .clamp(0, 1)
        .repeat(batch, 1, 1, 1)
        for i in (0, 1)
    ]
    sync = torch.cuda.synchronize if cfg.device.type == "cuda" else (lambda: None)
    t0 = time.perf_counter()
    out = runner(*pair)  # warm-up (and compilation)
    sync()
    first = time.perf_counter() - t0
    print(json.dumps({"ready": True, "precision": cfg.precision, "first_call_s": first}), flush=True)
    for line in sys.stdin:
        cmd = line.strip().split(" ", 1)
        if cmd[0] == "run":  # 'run SECONDS': back-to-back pairs for at least SECONDS (and >= 2)
            seconds = float(cmd[1]) if len(cmd) > 1 else 0.0
            walls, cpus, start = [], [], time.perf_counter()
            while len(walls) < 2 or time.perf_counter() - start < seconds:
                w0, c0 = time.perf_counter(), time.process_time()
                out = runner(*pair)
                sync()
                walls.append(time.perf_counter() - w0)
                cpus.append(time.process_time() - c0)
            # The first pair of a burst is dropped: after the other workers' turns this
            # process starts on a cold CPU (measured 0.79 s back to back vs 1.0-1.6 s after
            # a 1 s pause on this VM), which a video, processed back to back, never sees.
            print(json.dumps({"wall": walls[1:], "cpu": cpus[1:]}), flush=True)
        elif cmd[0] == "save":
            np.save(cmd[1], out[0][:1].float().cpu().numpy())
            print(json.dumps({"saved": cmd[1]}), flush=True)
        elif cmd[0] == "rss":
            print(json.dumps({"rss_mib": _peak_rss_mib()}), flush=True)
        elif cmd[0] == "quit":
            return


# ----------------------------------------------------------------------------- parent side
class Worker:
    """One configuration in a subprocess, driven one pair at a time."""

    def __init__(
        self, config: str, width: int, height: int, batch: int = 1, compile_: bool = False, threads: int = 0
    ) -> None:
        args = [
            sys.executable,
            __file__,
            "--worker",
            config,
            "--size",
            f"{width}x{height}",
            "--batch",
            str(batch),
            "--threads",
            str(threads),
        ]
        if compile_:
            args.append("--compile")
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        self.config, self.batch = config, batch
        self.info = self._read()

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"benchmark worker {self.config} died (exit code {self.proc.wait()})")
        return json.loads(line)

    def ask(self, cmd: str) -> dict:
        self.proc.stdin.write(cmd + "\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        self.proc.stdin.write("quit\n")
        self.proc.stdin.flush()
        self.proc.wait()


def auto_batch(width: int, height: int, max_batch: int = 16) -> int:
    """Largest power-of-two batch (<= max_batch) whose worker runs without CUDA OOM and still
    gains >= 10% pairs/s over half of it."""
    best, best_rate, batch = 1, 0.0, 1
    while batch <= max_batch:
        try:
            w = Worker("gpu", width, height, batch)
        except RuntimeError:
            break
        rate = batch / statistics.median(w.ask(f"run {BURST_S}")["wall"])
        w.close()
        if rate < 1.1 * best_rate:
            break
        best, best_rate, batch = batch, rate, batch * 2
    return best


def psnr(a_path: str, b_path: str) -> float:
    import numpy as np
    from skimage.metrics import peak_signal_noise_ratio

    a, b = np.load(a_path), np.load(b_path)
    if np.array_equal(a, b):
        return float("inf")
    return float(peak_signal_noise_ratio(a, b, data_range=1.0))


def bench_size(width: int, height: int, rounds: int, compile_: bool, tmp: Path, threads: int = 0) -> list[dict]:
    import torch

    configs: list[tuple[str, str, int]] = [
        ("fp32-reference", "fp32-reference", 1),
        ("cpu-optimised", "cpu-optimised", 1),
        ("cpu-fp32-fast", "cpu-fp32-fast", 1),
    ]
    if torch.cuda.is_available():
        configs.append(("gpu-batch1", "gpu", 1))
        configs.append(("gpu-auto-batch", "gpu", auto_batch(width, height)))
    workers = {
        name: Worker(kind, width, height, batch, compile_ and kind != "fp32-reference", threads)
        for name, kind, batch in configs
    }
    times: dict[str, list[dict]] = {name: [] for name in workers}
    try:
        for _ in range(rounds):  # interleaved: every round runs a burst of each configuration
            for name, w in workers.items():
                times[name].append(w.ask(f"run {BURST_S}"))
        rows = []
        for name, w in workers.items():
            path = str(tmp / f"{name}-{width}x{height}.npy")
            w.ask(f"save {path}")
            wall = statistics.median(x for t in times[name] for x in t["wall"])
            rows.append(
                {
                    "config": name,
                    "size": f"{width}x{height}",
                    "batch": w.batch,
                    "precision": w.info["precision"],
                    "median_wall_s_per_batch": wall,
                    "pairs_per_s": w.batch / wall,
                    "median_cpu_s_per_batch": statistics.median(x for t in times[name] for x in t["cpu"]),
                    "timed_pairs": sum(len(t["wall"]) for t in times[name]),
                    "first_call_s": w.info["first_call_s"],
                    "peak_rss_mib": w.ask("rss")["rss_mib"],
                    "output": path,
                }
            )
    finally:
        for w in workers.values():
            w.close()
    ref = rows[0]
    for r in rows:
        r["speedup_vs_reference"] = r["pairs_per_s"] / ref["pairs_per_s"]
        r["psnr_vs_reference_db"] = psnr(r.pop("output"), str(tmp / f"fp32-reference-{width}x{height}.npy"))
    return rows


def print_table(rows: list[dict], cuda: bool, file=sys.stdout) -> None:
    head = (
        f"{'config':<16} {'size':>9} {'batch':>5} {'prec':>5} {'pairs/s':>8} {'s/pair':>7} {'cpu s':>7} "
        f"{'speedup':>8} {'PSNR dB':>8} {'RSS MiB':>8} {'pairs':>5}"
    )
    print(head, file=file)
    print("-" * len(head), file=file)
    for r in rows:
        print(
            f"{r['config']:<16} {r['size']:>9} {r['batch']:>5} {r['precision']:>5} {r['pairs_per_s']:>8.2f} "
            f"{r['median_wall_s_per_batch'] / r['batch']:>7.3f} {r['median_cpu_s_per_batch']:>7.2f} "(
                f"{r['speedup_vs_reference']:>7.2f}x {r['psnr_vs_reference_db']:>8.2f} {r['peak_rss_mib']:>8.0f} "
                f"{r['timed_pairs']:>5}"
            ),
            file=file,
        )
    if not cuda:
        print("GPU: no CUDA on this machine; GPU rows skipped.", file=file)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="640x480 only, 3 rounds")
    parser.add_argument(
        "--rounds", type=int, default=None, help="timed pairs per configuration (default 5; 3 with --quick)"
    )
    parser.add_argument("--sizes", default=None, help="comma-separated WxH list (default 640x480,1280x720)")
    parser.add_argument("--compile", action="store_true", help="torch.compile the optimised paths (slow first call)")
    parser.add_argument(
        "--threads", type=int, default=0, help="torch threads per worker (default 0: torch's default, = cores)"
    )
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON ('-' for stdout)")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--size", help=argparse.SUPPRESS)
    parser.add_argument("--batch", type=int, default=1, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        w, h = (int(v) for v in args.size.split("x"))
        _worker(args.worker, w, h, args.batch, args.compile, args.threads)
        return 0

    import torch

    sizes = args.sizes or ("640x480" if args.quick else "640x480,1280x720")
    rounds = args.rounds or (3 if args.quick else 5)
    meta = {
        "torch": torch.__version__,
        "threads": args.threads or torch.get_num_threads(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "cuda": torch.cuda.is_available(),
        "rounds": rounds,
        "load_average": os.getloadavg(),
    }
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for size in sizes.split(","):
            w, h = (int(v) for v in size.lower().split("x"))
            rows += bench_size(w, h, rounds, args.compile, Path(tmp), args.threads)
    meta["load_average_after"] = os.getloadavg()
    out = sys.stderr if args.json == "-" else sys.stdout
    print(
        (
            f"torch {meta['torch']}, {meta['threads']} threads, {meta['cpu_capability']}, load avg "
            f"{meta['load_average'][0]:.1f} -> "
        )(
            f"{meta['load_average_after'][0]:.1f}; medians over {rounds} interleaved rounds of >= {BURST_S:.0f} s "
            "bursts (first pair of each burst dropped)"
        ),
        file=out,
    )
    print_table(rows, meta["cuda"], file=out)
    if args.json:
        text = json.dumps({"meta": meta, "results": rows}, indent=2)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
