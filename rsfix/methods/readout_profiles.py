"""Saved readouts per camera mode: measure once (``rsfix readout clip.mp4 --save``), reuse automatically.

The file is plain JSON the user can edit, ``$XDG_CONFIG_HOME/rsfix/readout-profiles.json``
(``~/.config/rsfix/...`` when XDG_CONFIG_HOME is unset; ``RSFIX_CONFIG_DIR`` overrides the
folder)::

    {"profiles": [{"make": "Apple", "model": "iPhone 12", "width": 1920, "height": 1080,
                   "fps": "30", "readout": 0.72, "interval": [0.69, 0.75],
                   "clip": "/videos/pan.mp4", "saved": "2026-12-20T15:00:00"}]}

A profile matches a file only when make, model, width, height and frame rate all agree; a
file without make/model tags never matches. No readout is shipped: every profile is one the
user measured.
"""

from __future__ import annotations

import json
import os
from datetime import datetime
from fractions import Fraction
from pathlib import Path
from typing import Any

from rsfix.video.camera import CameraMode

FILE_NAME = "readout-profiles.json"


class ProfileError(Exception):
    """The profiles file exists but cannot be read (its one-line message says why)."""


def profiles_path() -> Path:
    """Where the profiles live (see the module docstring)."""
    base = os.environ.get("RSFIX_CONFIG_DIR")
    if base:
        return Path(base) / FILE_NAME
    xdg = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(xdg) / "rsfix" / FILE_NAME


def load_profiles(path: Path | None = None) -> list[dict[str, Any]]:
    """The saved profiles ([] when there is no file); ProfileError for a file that is not valid."""
    path = path or profiles_path()
    if not path.exists():
        return []
    try:
        data = json.loads(path.read_text())
        profiles = data["profiles"]
        if not isinstance(profiles, list):
            raise TypeError
        for p in profiles:
            if not 0.0 <= float(p["readout"]) <= 1.0:
                raise ValueError(f"readout {p['readout']} is not a fraction of the frame period in [0, 1]")
        return profiles
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ProfileError(f"cannot read the readout profiles in {path}: {e.__class__.__name__} {e}") from None


def _same_mode(p: dict[str, Any], mode: CameraMode) -> bool:
    try:
        return (
            str(p.get("make", "")).lower() == str(mode.make).lower()
            and str(p.get("model", "")).lower() == str(mode.model).lower()
            and int(p["width"]) == mode.width
            and int(p["height"]) == mode.height
            and abs(float(Fraction(str(p["fps"]))) - float(Fraction(mode.fps))) < 0.01
        )
    except (KeyError, ValueError, ZeroDivisionError):
        return False


def find_profile(mode: CameraMode | None, path: Path | None = None) -> dict[str, Any] | None:
    """The saved profile of this camera mode, or None (always None for a file without make/model)."""
    if mode is None or not mode.known:
        return None
    for p in reversed(load_profiles(path)):
        if _same_mode(p, mode):
            return p
    return None


def save_profile(
    mode: CameraMode, readout: float, interval: tuple[float, float], clip: str, path: Path | None = None
) -> Path:
    """Store (or replace) the readout of ``mode``; returns the file written. ValueError for a
    file without make/model tags (a profile could never match it again)."""
    if not mode.known:
        raise ValueError("the clip has no make/model tags, so a saved readout could never be matched to it")
    path = path or profiles_path()
    profiles = [p for p in load_profiles(path) if not _same_mode(p, mode)]
    profiles.append(
        {
            **mode.as_dict(),
            "readout": round(float(readout), 4),
            "interval": [round(float(interval[0]), 4), round(float(interval[1]), 4)],
            "clip": str(clip),
            "saved": datetime.now().isoformat(timespec="seconds"),
        }
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"profiles": profiles}, indent=2) + "\n")
    os.replace(tmp, path)
    return path
