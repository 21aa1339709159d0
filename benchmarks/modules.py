"""Where a SUNet pass spends its time: per module and per operation, at 1 and 2 threads.

Times the optimised CPU runner (``select_precision('auto')``, channels_last, fused and
sub-pixel convolutions, fast ops) on the golden random weights and the golden RS pair resized
to ``--size``, with forward hooks on the encoder, the six flow estimators, the three decoders
and the refinement convolution, and wrappers around the cost volumes and splats (named by
the width they work at). For each thread count, in its own process: 3 warm-up passes, then
``--passes`` back-to-back passes; reported are mean milliseconds per pass of each part,
"rest" (the pass minus the parts) and the pass itself, then the 1-to-2-thread ratio.
Rounds alternate the thread counts (``--rounds``) because this VM drifts by +-10 % or more.

    PYTHONPATH=. .venv/bin/python benchmarks/modules.py                  # 640x480, threads 1 and 2
    PYTHONPATH=. .venv/bin/python benchmarks/modules.py --threads 1 --passes 20
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parent.parent


def _measure(width: int, height: int, passes: int) -> dict[str, float]:
    """Mean ms per pass of each part of the optimised runner, in this process."""
    import imageio.v3 as iio
    import torch
    import torch.nn.functional as F

    sys.path.insert(0, str(ROOT / "tests" / "fixtures"))
    from make_weights import official_layout_weights

    from rsfix.methods.sunet.runner import InferenceConfig, SUNetRunner, select_precision
    from rsfix.model import SUNet
    from rsfix.model.checkpoint import map_official_state_dict

    model = SUNet().eval()
    model.load_state_dict(map_official_state_dict(official_layout_weights(), model)[0])
    dev = torch.device("cpu")
    runner = SUNetRunner(model, InferenceConfig(dev, select_precision("auto", dev), channels_last=True))
    spent: dict[str, float] = collections.defaultdict(float)
    net = runner.net
    parts = [("encoder", net.encoder), ("refine", net.refine)]
    parts += [
        (f"flow estimator 1/{16 >> li} (stream {s + 1})", est)
        for li, pair in enumerate(net.flow)
        for s, est in enumerate(pair)
    ]
    parts += [(f"decoder 1/{8 >> i}", dec) for i, dec in enumerate(net.decoders)]
    for name, mod in parts:
        start: list[float] = []
        mod.register_forward_pre_hook(lambda m, i, start=start: start.append(time.perf_counter()))
        mod.register_forward_hook(
            lambda m, i, o, name=name, start=start: spent.__setitem__(
                name, spent[name] + time.perf_counter() - start.pop()
            )
        )

    def timed(fn: Callable[..., Any], label: str) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            t = time.perf_counter()
            out = fn(*args, **kwargs)
            spent[f"{label} at width {args[0].shape[-1]}"] += time.perf_counter() - t
            return out

        return call

    runner.ops = dataclasses.replace(
        runner.ops, splat=timed(runner.ops.splat, "splat"), cost_pair=timed(runner.ops.cost_pair, "cost volumes")
    )
    pair = [
        F.interpolate(
            torch.from_numpy(iio.imread(ROOT / "tests" / "fixtures" / f"rs_{i}.png")).permute(2, 0, 1)[None].float()
            / 255,
            size=(height, width),
            mode="bilinear",
            align_corners=False,
        ).clamp(0, 1)
        for i in (0, 1)
    ]
    for _ in range(3):
        runner(*pair)
    spent.clear()
    t0 = time.perf_counter()
    for _ in range(passes):
        runner(*pair)
    total = time.perf_counter() - t0
    out = {k: v / passes * 1e3 for k, v in spent.items()}
    out["rest"] = total / passes * 1e3 - sum(out.values())
    out["pass"] = total / passes * 1e3
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--passes", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    width, height = (int(v) for v in a.size.split("x"))
    if a.worker:
        import torch

        torch.set_num_threads(a.threads[0])
        print(json.dumps(_measure(width, height, a.passes)))
        return
    runs: dict[int, list[dict[str, float]]] = {t: [] for t in a.threads}
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    for _ in range(a.rounds):
        for t in a.threads:
            cmd = [
                sys.executable,
                __file__,
                "--worker",
                "--size",
                a.size,
                "--threads",
                str(t),
                "--passes",
                str(a.passes),
            ]
            runs[t].append(json.loads(subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout))
    mean = {t: {k: sum(r[k] for r in rs) / len(rs) for k in rs[0]} for t, rs in runs.items()}
    keys = sorted(mean[a.threads[0]], key=lambda k: (k == "pass", k == "rest", -mean[a.threads[0]][k]))
    head = " | ".join(f"{t} thread{'s' if t > 1 else ''} ms" for t in a.threads)
    ratio = len(a.threads) == 2
    print(f"| {a.size} | {head} |" + (" ratio |" if ratio else ""))
    print("|---" * (len(a.threads) + 1 + ratio) + "|")
    for k in keys:
        cells = " | ".join(f"{mean[t][k]:.1f}" for t in a.threads)
        r = f" {mean[a.threads[0]][k] / max(mean[a.threads[1]][k], 1e-9):.2f}x |" if ratio else ""
        print(f"| {k} | {cells} |{r}")


if __name__ == "__main__":
    main()
