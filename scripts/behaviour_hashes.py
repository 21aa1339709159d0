"""Hashes of what rsfix produces, to prove that a refactor changes no output.

Usage::

    python scripts/behaviour_hashes.py > before.json     # on the old code
    python scripts/behaviour_hashes.py > after.json      # on the new code
    diff before.json after.json                          # empty: bit-identical

Cases (all run through the installed ``rsfix`` command, as a user would):

- ``demo``: ``rsfix correct samples/rs_sample.mp4`` (the ``make demo`` job, default method);
- ``correct/<method>``: the same clip, its first 12 frames, for flow, wobble, sunet (the
  shipped weights) and hybrid (small random weights made here from a fixed seed);
- ``frames/<method>``: ``rsfix frames`` on an image folder of 4 simulator frames (vibration,
  160x120, odd-sized 161x121 for flow) for each method, with ``--save-flow --raw-flow``;
- ``eval``: ``rsfix eval --synth-val 3 --json`` figures of every method.

Video outputs are hashed by their decoded RGB frames (not their bytes, which carry the
encoder's and container's version strings); image folders by their decoded pixels and raw
flows. The hash is sha256 over the frames in order.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RSFIX = [sys.executable, "-m", "rsfix"]
METHODS = ("flow", "wobble", "sunet", "hybrid")


def _run(args: list[str]) -> str:
    p = subprocess.run(
        [*RSFIX, *args], capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}
    )
    if p.returncode != 0:
        raise SystemExit(f"rsfix {' '.join(args)} failed: {p.stderr.strip()}")
    return p.stdout


def _video_hash(path: Path) -> str:
    import av

    h = hashlib.sha256()
    with av.open(str(path)) as c:
        for frame in c.decode(video=0):
            h.update(frame.to_ndarray(format="rgb24").tobytes())
    return h.hexdigest()


def _folder_hash(folder: Path) -> str:
    import cv2

    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.suffix == ".png":
            h.update(p.relative_to(folder).as_posix().encode())
            h.update(cv2.imread(str(p), cv2.IMREAD_UNCHANGED).tobytes())
        elif p.suffix == ".npy":
            h.update(p.relative_to(folder).as_posix().encode())
            h.update(np.load(p).tobytes())
    return h.hexdigest()


def _hybrid_weights(path: Path) -> None:
    import torch

    from rsfix.methods.hybrid.model import HybridNet
    from rsfix.model.checkpoint import save_safetensors

    torch.manual_seed(1234)
    net = HybridNet((8, 8, 8, 8))
    # The head starts at zero (an untrained net changes nothing): give it small random weights
    # so that the hybrid's own path shows in the hashes.
    torch.nn.init.normal_(net.head.weight, std=0.02)
    torch.nn.init.normal_(net.head.bias, std=0.02)
    save_safetensors(net.state_dict(), path, dtype=torch.float32, model="rsfix-hybrid-unet", widths="8,8,8,8")


def _sim_folder(folder: Path, width: int, height: int) -> None:
    import cv2

    from rsfix.data.synth import SynthConfig, render_sequence

    seq = render_sequence(77, SynthConfig(width=width, height=height, motion="vibration", textures="procedural"), 4)
    folder.mkdir(parents=True)
    for k, im in enumerate(seq["rs"]):
        cv2.imwrite(str(folder / f"f{k:02d}.png"), (np.clip(im, 0, 1) * 255 + 0.5).astype(np.uint8)[..., ::-1])


def main() -> None:
    out: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        hybrid = tmp / "hybrid.safetensors"
        _hybrid_weights(hybrid)
        extra = {"hybrid": ["--weights", str(hybrid)], "sunet": ["--precision", "fp32"]}
        demo = tmp / "demo.mp4"
        _run(["correct", "samples/rs_sample.mp4", "-o", str(demo), "-q"])
        out["demo"] = _video_hash(demo)
        import av

        with av.open(str(ROOT / "samples/rs_sample.mp4")) as c:
            frames = [f.to_ndarray(format="rgb24") for _, f in zip(range(12), c.decode(video=0))]
        clip_dir = tmp / "clip"
        clip_dir.mkdir()
        import cv2

        for k, f in enumerate(frames):
            cv2.imwrite(str(clip_dir / f"{k:03d}.png"), f[..., ::-1])
        for m in METHODS:
            dst = tmp / f"c-{m}.mkv"
            _run(["correct", str(clip_dir), "-o", str(dst), "-m", m, "-q", *extra.get(m, [])])
            out[f"correct/{m}"] = _video_hash(dst)
        for w, h, tag in ((160, 120, ""), (161, 121, "-odd")):
            src = tmp / f"sim{tag}"
            _sim_folder(src, w, h)
            for m in METHODS if not tag else ("flow", "wobble"):
                dst = tmp / f"f-{m}{tag}"
                _run(
                    [
                        "frames",
                        str(src),
                        "-o",
                        str(dst),
                        "-m",
                        m,
                        "-q",
                        "--save-flow",
                        "--raw-flow",
                        "--flow-dir",
                        str(tmp / f"flows-{m}{tag}"),
                        *extra.get(m, []),
                    ]
                )
                out[f"frames/{m}{tag}"] = _folder_hash(dst)
                out[f"flows/{m}{tag}"] = _folder_hash(tmp / f"flows-{m}{tag}")
        shipped = ROOT / "weights" / "rsfix-sunet-synth.safetensors"
        ev = json.loads(
            _run(
                [
                    "eval",
                    "-m",
                    "flow",
                    "-m",
                    "wobble",
                    "-m",
                    "sunet",
                    "-m",
                    "hybrid",
                    "--weights",
                    str(shipped),
                    "--hybrid-weights",
                    str(hybrid),
                    "--synth-val",
                    "3",
                    "--motion",
                    "vibration",
                    "--json",
                    "-q",
                ]
            )
        )
        out["eval"] = {m: {k: round(v, 6) for k, v in r.items()} for m, r in ev["methods"].items()}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
