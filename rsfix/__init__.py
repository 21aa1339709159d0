"""rsfix: remove rolling-shutter distortion from videos.

Python API (frames are HxWx3 uint8 RGB numpy arrays, top-to-bottom scan; the README's example
runs as written)::

    import rsfix
    summary = rsfix.correct_video("in.mp4", "out.mp4")   # a whole file; readout="auto" as the CLI resolves it

    corrector = rsfix.build_corrector("auto", readout=0.8)  # frames: a readout number (estimate_readout finds one)
    fixed = list(rsfix.correct_frames(frames, corrector, want_flow=True))
    fixed[1].image, fixed[1].flow_cur        # HxWx3 uint8; HxWx2 float32 undistortion flow (x, y), pixels

    model, info = rsfix.load_model("pre_net_G.pth")   # SUNet: official checkpoint or rsfix .safetensors
    out = rsfix.SUNetPredictor(model, device="auto").correct(frame0, frame1)

Heavy modules load on first use, so ``import rsfix`` stays cheap.
"""

from __future__ import annotations

from typing import Any

from rsfix._version import __version__

__all__ = [
    "__version__",
    "build_corrector",
    "correct_video",
    "estimate_readout",
    "method_names",
    "load_model",
    "SUNetPredictor",
    "FlowCorrector",
    "FlowMethodConfig",
    "correct_frames",
    "Correction",
    "Corrector",
    "Scan",
]

_LAZY = {
    "build_corrector": "rsfix.methods.registry",
    "correct_video": "rsfix.pipeline.videos",
    "estimate_readout": "rsfix.methods.flow.readout",
    "method_names": "rsfix.methods.registry",
    "load_model": "rsfix.methods.sunet.predictor",
    "SUNetPredictor": "rsfix.methods.sunet.predictor",
    "FlowCorrector": "rsfix.methods.flow",
    "FlowMethodConfig": "rsfix.methods.flow",
    "correct_frames": "rsfix.pipeline.stream",
    "Correction": "rsfix.methods.base",
    "Corrector": "rsfix.methods.base",
    "Scan": "rsfix.pipeline.scan",
}


def __dir__() -> list[str]:
    # The lazy names too, so completion and help(rsfix) show the API.
    return sorted(set(globals()) | set(_LAZY))


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'rsfix' has no attribute {name!r}")
