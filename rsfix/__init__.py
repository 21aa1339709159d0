"""rsfix: remove rolling-shutter distortion from videos.

Python API (frames are HxWx3 uint8 RGB numpy arrays, top-to-bottom scan)::

    import rsfix
    rsfix.correct_video("in.mp4", "out.mp4")           # a whole file; readout="auto" resolves it as the CLI does

    corrector = rsfix.build_corrector("auto", readout=0.8)   # frames: a number (estimate_readout(frames) finds one)
    fixed = list(rsfix.correct_frames(frames, corrector))

    model, info = rsfix.load_model("weights/rsfix-sunet-synth.safetensors")  # or an official pre_net_G.pth
    predictor = rsfix.SUNetPredictor(model, device="auto")
    out = predictor.correct(frame0, frame1)   # out.image: HxWx3 uint8, the GS frame at frame1's first scanline
    out.flow_prev, out.flow_cur                # HxWx2 float32 undistortion flows (x, y) in pixels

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
