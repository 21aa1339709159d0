"""Correction methods by name: which exist, how each is built, what ``auto`` means, and where
shipped weights are. The command line, the Python API and the evaluation all build methods
here, so they run the same thing.

    >>> import rsfix
    >>> corrector = rsfix.build_corrector("flow", readout=0.8)          # doctest: +SKIP
    >>> frames_out = list(rsfix.correct_frames(frames, corrector))       # doctest: +SKIP

Names: ``auto``, ``flow``, ``wobble``, ``jello``, ``accel``, ``video``, ``sunet``, ``hybrid``
(:data:`METHODS`). ``auto`` is the method that measured best for the options given: the
network a weights file is for when one is given; else a shipped learned model whose metadata
records that it measured better than the flow method (``auto_method``); else ``video``, the
best without weights (docs/flow-method.md, "The video motion model"). Learned methods are
trained for readout 1.0 and the first-scanline target, so ``auto`` with other values is
``video`` too.

Shipped weights and their metadata: :mod:`rsfix.methods.weights` (re-exported here).

Nothing heavy is imported here: each builder imports its method when it runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rsfix.methods.weights import (  # noqa: F401  (re-exported: the registry is where users look)
    HYBRID_MODEL,
    HYBRID_WEIGHTS_NAME,
    SUNET_WEIGHTS_NAME,
    WEIGHTS_DIR_ENV,
    WEIGHTS_ENV,
    default_weights_path,
    is_hybrid_file,
    shipped_file,
    weights_metadata,
)

if TYPE_CHECKING:
    from rsfix.methods.base import Corrector

AUTO = "auto"


class MethodError(ValueError):
    """A method that cannot be built with these options; the message is one line for users."""


@dataclass(frozen=True)
class MethodOptions:
    """Everything a method builder may use (each takes what applies to it).

    Attributes:
        weights: a weights file (official ``pre_net_G.pth`` or an rsfix ``.safetensors``), or
            None for the shipped one (learned methods).
        readout: readout time / frame period in [0, 1] (the flow methods; learned ones need 1).
        target: ``first`` or ``middle`` scanline of the current frame (``middle``: flow methods).
        focal_px: focal length in pixels for ``wobble`` (None: the frame width).
        device: ``auto``, ``cpu``, ``cuda``, ``cuda:N`` or ``mps``: where SUNet runs; the
            other methods run on the CPU, but an absent device is an error for every method.
        precision: ``auto``, ``fp32``, ``bf16`` or ``fp16`` (SUNet).
        quality: the flow methods' speed/quality preset: ``fast``, ``balanced`` (default),
            ``best``, or ``legacy`` (rsfix 0.1's flow method, bit for bit; what the hybrid's
            network was trained on). See docs/flow-method.md, "Quality presets".
    """

    weights: Path | None = None
    readout: float = 1.0
    target: str = "first"
    focal_px: float | None = None
    device: str = "auto"
    precision: str = "auto"
    quality: str = "balanced"

    @property
    def learned_ok(self) -> bool:
        """Whether a network trained for a full readout and the first-scanline target applies."""
        return self.readout == 1.0 and self.target == "first"


@dataclass(frozen=True)
class MethodInfo:
    """A registered method: its builder and a one-line summary for help texts."""

    name: str
    summary: str
    build: Callable[[MethodOptions], "Corrector"]
    learned: bool = False


# ----------------------------------------------------------------------------- weights


def _preferred(path: Path | None, method: str) -> bool:
    """Whether shipped weights record (``auto_method``) that ``method`` measured best."""
    return path is not None and path.is_file() and weights_metadata(path).get("auto_method") == method


# ----------------------------------------------------------------------------- the auto policy


def resolve(name: str, options: MethodOptions = MethodOptions()) -> tuple[str, MethodOptions]:
    """The concrete method (never ``auto``) and options (with the weights it will load) that
    ``name`` means. MethodError for an unknown name."""
    if name != AUTO and name not in METHODS:
        raise MethodError(f"unknown method {name!r}; choose one of: {', '.join(method_names())}")
    if name != AUTO:
        return name, options
    if options.weights is not None:  # the file says which network it is for
        return ("hybrid" if is_hybrid_file(options.weights) else "sunet"), options
    if options.learned_ok:
        sunet = default_weights_path()
        if _preferred(sunet, "sunet"):
            return "sunet", replace(options, weights=sunet)
        hybrid = shipped_file(HYBRID_WEIGHTS_NAME)
        if _preferred(hybrid, "hybrid"):
            return "hybrid", replace(options, weights=hybrid)
    # The best measured without a learned model (docs/flow-method.md, "The video motion
    # model"): wobble's vibration fit where it finds a vibration that goes on into the next pair
    # (the bundled sample: +10 dB over flow), accel's acceleration where it finds none (+0.0-0.8
    # dB on realistic pans, walks and cars).
    return "video", options


def build_corrector(name: str = AUTO, **options: Any) -> "Corrector":
    """A ready :class:`~rsfix.methods.base.Corrector` for method ``name`` (see the module docstring).

    ``options`` are the fields of :class:`MethodOptions` (``weights``, ``readout``, ``target``,
    ``focal_px``, ``device``, ``precision``). Raises :class:`MethodError` (a ValueError with one
    line) for an unknown name or option, or options the method cannot take (a bad weights
    file, an absent device, SUNet with readout 0.5, ...).
    """
    try:
        opts = MethodOptions(**options)
    except TypeError as e:
        raise MethodError(f"unknown option for build_corrector: {e}") from None
    if opts.weights is not None:
        opts = replace(opts, weights=Path(opts.weights))
    method, opts = resolve(name, opts)
    return METHODS[method].build(opts)


def method_names() -> tuple[str, ...]:
    """Every name :func:`build_corrector` takes: ``auto`` and the registered methods."""
    return (AUTO, *METHODS)


# ----------------------------------------------------------------------------- builders


def check_device(name: str) -> None:
    """MethodError for a device this machine lacks (or an unknown name); ``auto``/``cpu`` always pass."""
    if name.strip().lower() in ("auto", "cpu"):
        return
    from rsfix.methods.device import select_device

    try:
        select_device(name)
    except ValueError as e:
        raise MethodError(str(e)) from None


def _flow_builder(motion: str) -> Callable[[MethodOptions], "Corrector"]:
    def build(o: MethodOptions) -> "Corrector":
        check_device(o.device)  # unused (OpenCV runs on the CPU), but a typo is still an error
        from rsfix.methods.flow import FlowCorrector, FlowMethodConfig

        try:
            cfg = FlowMethodConfig.quality(
                o.quality, readout=o.readout, target=o.target, motion=motion, focal_px=o.focal_px
            )
            return FlowCorrector(cfg)
        except ValueError as e:
            raise MethodError(str(e)) from None

    return build


def _need_learned_timing(o: MethodOptions, what: str) -> None:
    if not o.learned_ok:
        raise MethodError(
            f"{what} is trained for readout 1.0 and target 'first' only; use the flow method for other values"
        )


def _build_sunet(o: MethodOptions) -> "Corrector":
    _need_learned_timing(o, "SUNet")
    from rsfix.methods.sunet.predictor import SUNetPredictor, load_model
    from rsfix.model.checkpoint import CheckpointError

    try:
        model, info = load_model(o.weights, device="cpu")
        predictor = SUNetPredictor(model, device=o.device, precision=o.precision, weights=info.path)
    except (CheckpointError, FileNotFoundError, ValueError) as e:
        raise MethodError(str(e)) from None
    if o.weights is None and info.metadata.get("auto_method", "sunet") != "sunet":
        predictor.notes.append(
            "rsfix's shipped SUNet model measured below the flow method on rsfix's validation set "
            "(weights/README.md); the flow method or official weights (pre_net_G.pth) correct better"
        )
    return predictor


def _build_hybrid(o: MethodOptions) -> "Corrector":
    _need_learned_timing(o, "the hybrid network")
    check_device(o.device)  # the hybrid runs on the CPU (its flow part is OpenCV)
    weights = o.weights or shipped_file(HYBRID_WEIGHTS_NAME)
    if weights is None:
        raise MethodError(
            f"the hybrid method needs a weights file (--weights PATH): rsfix ships no {HYBRID_WEIGHTS_NAME}"
        )
    from rsfix.methods.hybrid.corrector import HybridCorrector, load_hybrid

    try:
        net, _ = load_hybrid(weights, device="cpu")
    except (FileNotFoundError, ValueError) as e:
        raise MethodError(str(e)) from None
    return HybridCorrector(net, weights=str(weights))


METHODS: dict[str, MethodInfo] = {
    m.name: m
    for m in (
        MethodInfo(
            "flow",
            "OpenCV DIS optical flow + per-row timing; no weights, any readout and target",
            _flow_builder("constant"),
        ),
        MethodInfo(
            "wobble",
            "flow plus a camera-shake model fitted to each pair: fixes vibration jello, 4-6x slower",
            _flow_builder("wobble"),
        ),
        MethodInfo(
            "jello",
            "flow plus one camera-rotation trajectory across a window of frames: multi-frequency vibration (drones)",
            _flow_builder("jello"),
        ),
        MethodInfo(
            "accel",
            "flow with the acceleration a three-frame window shows (pans that slow, sway, bumps)",
            _flow_builder("accel"),
        ),
        MethodInfo(
            "video",
            "wobble's vibration fit where it finds a vibration that goes on into the next pair, accel's "
            "three-frame acceleration where it finds none",
            _flow_builder("video"),
        ),
        MethodInfo(
            "sunet",
            "SUNet (ICCV 2021), learned; needs weights (official pre_net_G.pth or rsfix's)",
            _build_sunet,
            learned=True,
        ),
        MethodInfo(
            "hybrid", "flow refined by a small network (experimental; needs weights)", _build_hybrid, learned=True
        ),
    )
}
