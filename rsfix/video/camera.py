"""Which camera and mode made a file: make, model (container metadata) and the sensor mode.

The readout is a property of one camera mode (sensor, resolution, frame rate), so a measured
readout can be reused for every clip of that mode (:mod:`rsfix.methods.readout_profiles`).
Phones write the make and model into the container: iPhones as QuickTime keys
(``com.apple.quicktime.make`` / ``model``), Android as ``com.android.manufacturer`` /
``com.android.model``; many cameras as plain ``make`` / ``model``. PyAV exposes them in
``container.metadata`` (keys lower-cased here). Without a make and a model the mode is
unknown: a profile never matches it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from fractions import Fraction
from typing import Any, Mapping

_MAKE_KEYS = ("com.apple.quicktime.make", "com.android.manufacturer", "make", "manufacturer")
_MODEL_KEYS = ("com.apple.quicktime.model", "com.android.model", "model")


@dataclass(frozen=True)
class CameraMode:
    """A camera (``make``, ``model``, None when the file does not say) in one sensor mode
    (coded ``width`` x ``height`` in sensor orientation, ``fps`` as ``"30000/1001"``)."""

    make: str | None
    model: str | None
    width: int
    height: int
    fps: str

    @property
    def known(self) -> bool:
        """Whether the file names its camera (only then can a profile match it)."""
        return bool(self.make and self.model)

    def label(self) -> str:
        """One line for notes: ``Apple iPhone 12, 1920x1080 at 29.97 fps``."""
        name = f"{self.make} {self.model}" if self.known else "unknown camera (no make/model tags)"
        return f"{name}, {self.width}x{self.height} at {float(Fraction(self.fps)):.2f} fps"

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _first(meta: Mapping[str, str], keys: tuple[str, ...]) -> str | None:
    for k in keys:
        v = meta.get(k)
        if v and v.strip():
            return v.strip()
    return None


def camera_mode(metadata: Mapping[str, str], width: int, height: int, fps: Fraction | float) -> CameraMode:
    """The :class:`CameraMode` of a file from its container (and video stream) metadata."""
    meta = {str(k).lower(): str(v) for k, v in metadata.items()}
    rate = Fraction(fps).limit_denominator(1001)
    return CameraMode(_first(meta, _MAKE_KEYS), _first(meta, _MODEL_KEYS), int(width), int(height), str(rate))


def read_camera_mode(path: str) -> CameraMode | None:
    """The camera mode of a video file (None if it cannot be opened or has no video)."""
    import av

    try:
        with av.open(str(path)) as c:
            if not c.streams.video:
                return None
            s = c.streams.video[0]
            meta = {**dict(s.metadata), **dict(c.metadata)}
            rate = s.average_rate or s.guessed_rate or 30
            return camera_mode(meta, s.codec_context.width, s.codec_context.height, Fraction(rate))
    except (OSError, ValueError, av.error.FFmpegError):
        return None
