"""Where rsfix's shipped weights are and what a weights file says about itself.

Shipped weights are looked up in ``$RSFIX_WEIGHTS_DIR`` (if set), then ``rsfix/assets/`` (an
installed package), then ``weights/`` of a source checkout; ``$RSFIX_WEIGHTS`` names the
shipped SUNet file directly. Its own module so that the registry and the methods it builds
(SUNet, hybrid) both import it, not each other.
"""

from __future__ import annotations

import os
from pathlib import Path

SUNET_WEIGHTS_NAME = "rsfix-sunet-synth.safetensors"
HYBRID_WEIGHTS_NAME = "rsfix-hybrid.safetensors"
WEIGHTS_ENV = "RSFIX_WEIGHTS"
WEIGHTS_DIR_ENV = "RSFIX_WEIGHTS_DIR"
HYBRID_MODEL = "rsfix-hybrid-unet"  # the ``model`` metadata of hybrid weights files


def shipped_file(name: str) -> Path | None:
    """A file shipped with rsfix (see the module docstring for where it is looked up), or None."""
    root = Path(__file__).resolve().parents[1]  # the rsfix package
    folders = [Path(d) for d in [os.environ.get(WEIGHTS_DIR_ENV)] if d] + [root / "assets", root.parent / "weights"]
    return next((f / name for f in folders if (f / name).is_file()), None)


def default_weights_path() -> Path | None:
    """rsfix's shipped SUNet model: ``$RSFIX_WEIGHTS``, else :func:`shipped_file`, else None."""
    env = os.environ.get(WEIGHTS_ENV)
    return Path(env) if env else shipped_file(SUNET_WEIGHTS_NAME)


def weights_metadata(path: Path) -> dict[str, str]:
    """A safetensors file's metadata ({} for anything else, e.g. an official ``.pth``)."""
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(path), framework="pt") as f:
            return dict(f.metadata() or {})
    except (SafetensorError, OSError):
        return {}


def is_hybrid_file(path: Path) -> bool:
    """True for weights of the hybrid network (its metadata names the model)."""
    return weights_metadata(path).get("model") == HYBRID_MODEL
