"""The readout a method corrects for: a fraction of the frame period, milliseconds, or ``auto``.

``--readout 0.8`` is 80 % of the frame period; ``--readout 24ms`` is what camera databases and
Gyroflow state (converted with the input's frame rate: 24 ms at 30 fps is 0.72); ``--readout
auto`` estimates it from the input's first frames (:func:`rsfix.methods.flow.readout.estimate_readout`)
and falls back with a note where the motion cannot tell it (a steady pan): to
:data:`VIDEO_FALLBACK` for a video, to :data:`FALLBACK` for a two-frame input.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from rsfix.methods.flow.readout import ReadoutEstimate
    from rsfix.video.camera import CameraMode

FALLBACK = 1.0  # the full frame period: the datasets' and SUNet's convention; two-frame inputs
# Videos whose motion cannot tell: published measurements of 25 camera modes put the readout at
# 0.19-0.98 of the frame period (median 0.90; newer sensors 0.45-0.62), and the error a wrong
# readout costs grows about linearly with its distance: 0.8 is within 0.025 of the least mean
# distance both over those cameras and over 0.45-0.95, where 1.0 is 0.06 and 0.18 worse
# (docs/flow-method.md, "A video's fallback").
VIDEO_FALLBACK = 0.8
LOOKAHEAD_MAX_FRAMES = 60  # frames ``auto`` looks at (the pipeline also caps their memory)
_MS = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*ms\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class ReadoutSpec:
    """``auto``, or a readout in milliseconds (``ms``) to convert with each input's frame rate."""

    auto: bool = False
    ms: float | None = None

    @property
    def lookahead(self) -> int:
        """Frames ``auto`` reads ahead (0 for milliseconds): about 2 s of 30 fps footage."""
        return LOOKAHEAD_MAX_FRAMES if self.auto else 0


def parse_readout(text: str) -> float | ReadoutSpec:
    """``"0.8"`` -> 0.8; ``"24ms"`` -> ReadoutSpec(ms=24); ``"auto"`` -> ReadoutSpec(auto=True).

    ValueError with one line otherwise (a fraction must lie in [0, 1]).
    """
    t = text.strip().lower()
    if t == "auto":
        return ReadoutSpec(auto=True)
    m = _MS.match(t)
    if m:
        return ReadoutSpec(ms=float(m.group(1)))
    try:
        value = float(t)
    except ValueError:
        raise ValueError(
            f"--readout must be a fraction of the frame period (0-1), milliseconds like 24ms, or auto; got {text!r}"
        ) from None
    if not (np.isfinite(value) and 0.0 <= value <= 1.0):
        raise ValueError(
            f"readout must be a fraction of the frame period in [0, 1] (or milliseconds like 24ms), got {text!r}"
        )
    return value


SOURCES = ("user", "profile", "estimate", "fallback")  # where a resolved readout came from, in order of precedence


@dataclass(frozen=True)
class Resolution:
    """The readout one input is corrected with, and why.

    ``value``: fraction of the frame period; ``source``: one of :data:`SOURCES`; ``interval``:
    the readouts that fit the footage as well (estimates and profiles; None otherwise);
    ``camera``: the input's camera mode (None when unknown, e.g. a pipe or an image folder);
    ``notes``: lines for the user.
    """

    value: float
    source: str
    interval: tuple[float, float] | None = None
    camera: "CameraMode | None" = None
    notes: tuple[str, ...] = ()

    def details(self) -> dict[str, Any]:
        """The ``--json`` fields: readout_source, readout_interval, camera."""
        return {
            "readout_source": self.source,
            "readout_interval": list(self.interval) if self.interval else None,
            "camera": self.camera.as_dict() if self.camera is not None else None,
        }


def fallback_readout(video: bool) -> float:
    """The readout used where the footage cannot tell it: :data:`VIDEO_FALLBACK` for a video,
    :data:`FALLBACK` for a two-frame input (an image pair, most often a dataset's, whose
    convention is the full frame period; two frames never show the readout)."""
    return VIDEO_FALLBACK if video else FALLBACK


def correction_readout(est: "ReadoutEstimate", video: bool) -> tuple[float, str]:
    """The readout a correction uses for an estimate, and its source (one of :data:`SOURCES`).

    The estimate's value; else ``est.pick`` ("estimate"): of a shake's aliases the largest, the
    slowest shake (a one-frequency shake's aliases each explain the video exactly), or where the
    axes shake at several frequencies the largest of those that fit about as well as the best;
    or a forward drive's best fit where nothing tells its readout; else the largest alias;
    else :func:`fallback_readout` ("fallback"), clamped into the interval the footage still fits.
    Where it fits readouts up to 0.65 only, the fallback would contradict the footage, and the
    interval's end is nearer any truth inside it (the upper end was nearer than 1.0 on all three
    such clips of 56 realistic ones: truths 0.59 / 0.68 / 0.73 for upper ends 0.70 / 0.45 / 0.65, the last two
    where tremor misled the shake fit; docs/flow-method.md). ``video``: more than two frames.
    """
    if est.value is not None:
        return float(est.value), "estimate"
    if est.pick is not None:
        return float(est.pick), "estimate"
    if est.alternatives:
        return float(max(est.alternatives)), "estimate"
    lo, hi = est.interval
    return float(np.clip(fallback_readout(video), lo, hi)), "fallback"


def resolve_readout(
    spec: ReadoutSpec,
    frames: Sequence[np.ndarray],
    fps: Fraction | float,
    *,
    estimate: "Callable[[], tuple[ReadoutEstimate, str]] | None" = None,
    camera: "CameraMode | None" = None,
    profiles_file: "Path | None" = None,
    video: bool | None = None,
) -> Resolution:
    """The readout for one input: the user's milliseconds, else (``auto``) a saved profile of
    its camera mode, else an estimate from the footage, else :func:`fallback_readout` with a note.

    ``frames``: its first HxWx3 uint8 RGB frames, top-to-bottom scan (up to ``spec.lookahead``),
    used when no ``estimate`` is given (a pipe). ``estimate``: a whole-file pass returning the
    estimate and a phrase saying what it rests on ("the whole clip (300 frames)").
    Milliseconds are converted with ``fps`` (ValueError if longer than a frame period).
    ``video``: the input has more than two frames (default: ``frames`` has; a caller that knows
    the frame count says so, since the head of a very large video may hold only two).
    """
    from rsfix.methods.readout_profiles import ProfileError, find_profile

    period_ms = 1000.0 / float(fps)
    if spec.ms is not None:
        if spec.ms > period_ms * 1.0001:
            raise ValueError(
                f"readout {spec.ms:g} ms is longer than the frame period ({period_ms:.2f} ms at {float(fps):.3f} fps)"
            )
        return Resolution(min(1.0, spec.ms / period_ms), "user", camera=camera)
    notes: list[str] = []
    try:
        profile = find_profile(camera, profiles_file)
    except ProfileError as e:
        profile, notes = None, [f"{e}; ignoring it"]
    if profile is not None:
        value = float(profile["readout"])
        lo_hi = profile.get("interval") or [value, value]
        notes.append(
            f"readout {value:.2f} of the frame period ({value * period_ms:.1f} ms) from the saved profile of "
            f"{camera.label() if camera else 'this camera'} (measured on {profile.get('clip', '?')})"
        )
        return Resolution(value, "profile", (float(lo_hi[0]), float(lo_hi[1])), camera, tuple(notes))
    if estimate is not None:
        est, basis = estimate()
    elif len(frames) >= 2:
        from rsfix.methods.flow.readout import estimate_readout

        est = estimate_readout(frames)
        basis = f"the first {len(frames)} frames (a pipe is read once; a file is estimated from the whole clip)"
    else:
        return Resolution(FALLBACK, "fallback", None, camera, tuple(notes))
    # A two-frame input (a pair) keeps the datasets' convention.
    video = len(frames) > 2 if video is None else video
    prior = fallback_readout(video)
    value, source = correction_readout(est, video)
    if est.value is None and (est.alternatives or est.pick is not None):
        # Aliases (their pick, or the largest), or a forward drive's guess (its reason says so).
        which = ", the slowest shake of those that fit best" if est.alternatives else ""
        notes.append(
            f"readout: {est.reason}; from {basis}; correcting with {value:.2f} ({value * period_ms:.1f} ms)"
            f"{which}; set --readout R or NNms if you know it"
        )
        return Resolution(value, source, est.interval, camera, tuple(notes))
    if est.value is None:
        if value == FALLBACK:
            using = f"using {FALLBACK:g} of the frame period"
        elif value == prior:
            using = (
                f"using {value:.2f} ({value * period_ms:.1f} ms), typical of measured cameras "
                f"(most read out in 0.45-0.98 of the frame period), not {FALLBACK:g}"
            )
        else:
            using = f"using {value:.2f} ({value * period_ms:.1f} ms), the readout nearest {prior:g} it fits"
        notes.append(
            f"readout: {est.reason}; from {basis}; {using} "
            "(set --readout R or NNms, or measure it once with rsfix readout --save)"
        )
        return Resolution(value, source, est.interval, camera, tuple(notes))
    if est.approximate:  # its reason says what it rests on (smooth motion, or which shake fit)
        notes.append(f"readout estimated from {basis}, {est.value * period_ms:.1f} ms: {est.reason}")
    else:
        notes.append(
            f"readout estimated from {basis}: {est.value:.2f} of the frame period ({est.value * period_ms:.1f} ms), "
            f"fits from {est.interval[0]:.2f} to {est.interval[1]:.2f}"
        )
    return Resolution(float(est.value), "estimate", est.interval, camera, tuple(notes))
