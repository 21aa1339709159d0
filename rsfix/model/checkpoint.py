"""Load official SUNet checkpoints (``pre_net_G.pth``) and read/write rsfix safetensors files.

Official key names map onto rsfix's modules by the rules in :data:`OFFICIAL_RULES`; tensors of
modules the official forward pass never runs (or whose outputs it discards) are dropped.
"""

from __future__ import annotations

import re
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import torch

from rsfix._version import __version__
from rsfix.model.sunet import ARCH_VERSION, SUNet

FORMAT_NAME = "rsfix-sunet"

_P = r"\.(weight|bias)"  # every rule ends in the parameter name
_RES = r"net\.(\d)\.conv_block\.([01])\.net\.0"  # one conv of a 3 x ResBlock stage
_BRANCH = {"0": 0, "1": 1, "m": 2}  # official branch suffix -> (stream 1, stream 2, fused)


def _res(m: re.Match[str], i: int) -> str:
    """ResBlock ``net.K.conv_block.J`` -> ``K.conv{J+1}`` (groups i, i+1 of the match)."""
    return f"{m.group(i)}.conv{int(m.group(i + 1)) + 1}"


# (official name pattern, rsfix name builder or None to drop the tensor).
Rule = tuple[str, Callable[[re.Match[str]], str] | None]
OFFICIAL_RULES: list[Rule] = [
    (r"encoder\.conv_e\.net\.0" + _P, lambda m: f"encoder.stem.conv.{m[1]}"),
    (r"encoder\.resnet_block_e\." + _RES + _P, lambda m: f"encoder.stem.res.{_res(m, 1)}.{m[3]}"),
    (r"encoder\.conv_([0-3])\.net\.0" + _P, lambda m: f"encoder.levels.{m[1]}.conv.{m[2]}"),
    (r"encoder\.resnet_block_([0-3])\." + _RES + _P, lambda m: f"encoder.levels.{m[1]}.res.{_res(m, 2)}.{m[4]}"),
    # encoder_decoder_{stream}_{level}: level 1, 2, 3 = 1/16, 1/8, 1/4 -> flow.{level-1}.{stream}
    (
        r"encoder_decoder_([01])_([123])\.flow_decoder\.conv([0-4])\.net\.0" + _P,
        lambda m: f"flow.{int(m[2]) - 1}.{m[1]}.dense.{m[3]}.{m[4]}",
    ),
    (
        r"encoder_decoder_([01])_([123])\.flow_decoder\.predict_flow0" + _P,
        lambda m: f"flow.{int(m[2]) - 1}.{m[1]}.head.{m[3]}",
    ),
    (
        r"encoder_decoder_([01])_([123])\.flow_sup_decoder\.deconv2" + _P,
        lambda m: f"flow.{int(m[2]) - 1}.{m[1]}.upsample.{m[3]}",
    ),
    (r"encoder_decoder_[01]_4\..*", None),  # the 1/2-level flow estimator is never run
    # image_decoder_{1,2,3} = decoders at 1/8, 1/4, 1/2 -> decoders.{0,1,2}
    (
        r"image_decoder_([123])\.resnet_block_0\." + _RES + _P,
        lambda m: f"decoders.{int(m[1]) - 1}.stream_res.{_res(m, 2)}.{m[4]}",
    ),
    (
        r"image_decoder_([123])\.resnet_block_m\." + _RES + _P,
        lambda m: f"decoders.{int(m[1]) - 1}.fused_res.{_res(m, 2)}.{m[4]}",
    ),
    (r"image_decoder_([123])\.pred_im_0\.conv1" + _P, lambda m: f"decoders.{int(m[1]) - 1}.stream_head.conv.{m[2]}"),
    (r"image_decoder_([123])\.pred_im_m\.conv1" + _P, lambda m: f"decoders.{int(m[1]) - 1}.fused_head.conv.{m[2]}"),
    (r"image_decoder_[123]\.(resnet_block_1|pred_im_1)\..*", None),  # never used upstream
    (r"image_decoder_3\.(upconv|deconv)_[01m]\..*", None),  # run upstream, outputs discarded
    (
        r"image_decoder_([12])\.upconv_([01m])\.net\.0\.net\.0" + _P,
        lambda m: f"decoders.{int(m[1]) - 1}.upconv.{_BRANCH[m[2]]}.conv.{m[3]}",
    ),
    (r"image_decoder_([12])\.deconv_([01m])" + _P, lambda m: f"decoders.{int(m[1]) - 1}.deconv.{_BRANCH[m[2]]}.{m[3]}"),
    (r"resizeX2" + _P, lambda m: f"refine.{m[1]}"),
    (r"deconv2" + _P, None),  # never used upstream
]
_COMPILED = [(re.compile(p + r"\Z"), build) for p, build in OFFICIAL_RULES]


class CheckpointError(ValueError):
    """A weights file that rsfix cannot use; the message says what is wrong in one line."""


@dataclass
class WeightsInfo:
    """What a weights file holds, as shown by ``rsfix weights info``."""

    path: str
    kind: str  # "official-pth" or "rsfix-safetensors"
    tensors: int
    parameters: int
    metadata: dict[str, str] = field(default_factory=dict)
    dropped: list[str] = field(default_factory=list)


def _translate(name: str) -> tuple[bool, str | None]:
    """Official key -> (matched a rule, rsfix key or None when the tensor is dropped)."""
    for pattern, build in _COMPILED:
        m = pattern.match(name)
        if m is not None:
            return True, (build(m) if build is not None else None)
    return False, None


def map_official_state_dict(
    official: Mapping[str, torch.Tensor], model: SUNet
) -> tuple[dict[str, torch.Tensor], list[str]]:
    """Map an official state_dict onto ``model``'s names, checking names and shapes.

    Returns (rsfix state_dict, dropped official keys). Raises CheckpointError naming the
    unexpected, missing or mis-shaped tensors.
    """
    if not any(isinstance(k, str) and k.startswith(("encoder.conv_e.", "encoder_decoder_")) for k in official):
        raise CheckpointError(
            "not a SUNet checkpoint: none of its tensors has an official SUNet name (e.g. encoder.conv_e.net.0.weight)"
        )
    target = model.state_dict()
    mapped: dict[str, torch.Tensor] = {}
    seen: set[str] = set()
    dropped, unexpected, bad_shape = [], [], []
    for name, tensor in official.items():
        matched, new = _translate(str(name))
        if not matched or (new is not None and new not in target):
            unexpected.append(str(name))
            continue
        if new is None:
            dropped.append(name)
            continue
        seen.add(new)
        if not isinstance(tensor, torch.Tensor) or tuple(tensor.shape) != tuple(target[new].shape):
            shape = tuple(tensor.shape) if isinstance(tensor, torch.Tensor) else type(tensor).__name__
            bad_shape.append(f"{name} {shape} (expected {tuple(target[new].shape)})")
        else:
            mapped[new] = tensor
    _raise_on_problems(unexpected, sorted(set(target) - seen), bad_shape, official=True)
    return mapped, dropped


def _short(names: list[str], n: int = 3) -> str:
    more = f" and {len(names) - n} more" if len(names) > n else ""
    return ", ".join(names[:n]) + more


def _raise_on_problems(unexpected: list[str], missing: list[str], bad_shape: list[str], official: bool) -> None:
    if bad_shape:
        raise CheckpointError(f"wrong tensor shapes: {_short(bad_shape)}")
    if missing:
        what = "official " if official else ""
        raise CheckpointError(f"missing {len(missing)} {what}SUNet tensors: {_short(missing)}")
    if unexpected:
        raise CheckpointError(f"unexpected tensors: {_short(unexpected)}")


def _read_pth(path: Path) -> Mapping[str, torch.Tensor]:
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except (zipfile.BadZipFile, EOFError, RuntimeError) as e:
        raise CheckpointError(f"{path}: truncated or corrupt PyTorch file ({str(e).splitlines()[0][:120]})") from None
    except Exception as e:  # noqa: BLE001 - weights_only refusals and pickle errors have many types
        raise CheckpointError(
            (
                f"{path}: not a plain tensor checkpoint ({type(e).__name__}: "
                f"{str(e).splitlines()[0][:120] if str(e) else ''})"
            )
        ) from None
    # Common wrappers around a state_dict: {'state_dict': ...} / {'model': ...}; 'module.' prefixes.
    if isinstance(obj, Mapping) and len(obj) == 1:
        (only,) = obj.values()
        if isinstance(only, Mapping):
            obj = only
    if not isinstance(obj, Mapping):
        raise CheckpointError(f"{path}: not a SUNet checkpoint (holds a {type(obj).__name__}, not a state_dict)")
    return {(k[7:] if isinstance(k, str) and k.startswith("module.") else k): v for k, v in obj.items()}


def _read_safetensors(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(path), framework="pt") as f:
            meta = dict(f.metadata() or {})
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(
            f"{path}: truncated or corrupt safetensors file ({str(e).splitlines()[0][:120]})"
        ) from None
    if meta.get("format") != FORMAT_NAME:
        raise CheckpointError(
            f"{path}: not an rsfix SUNet file (metadata format={meta.get('format')!r}, expected {FORMAT_NAME!r})"
        )
    if meta.get("arch_version") != ARCH_VERSION:
        raise CheckpointError(
            f"{path}: architecture {meta.get('arch_version')!r} is not supported by this rsfix (needs {ARCH_VERSION!r})"
        )
    return tensors, meta


def _kind(path: Path) -> str:
    with open(path, "rb") as f:
        head = f.read(16)
    # safetensors first: its 8-byte little-endian header length may itself start with 0x80.
    if len(head) >= 9 and head[8:9] == b"{":
        return "rsfix-safetensors"
    if head[:2] == b"PK" or head[:1] == b"\x80":
        return "official-pth"
    if path.suffix == ".safetensors":
        return "rsfix-safetensors"
    if path.suffix in (".pth", ".pt"):
        return "official-pth"
    raise CheckpointError(f"{path}: not a weights file (neither a PyTorch .pth nor a safetensors file)")


def read_weights(path: str | Path) -> tuple[dict[str, torch.Tensor], WeightsInfo]:
    """Read an official ``.pth`` or an rsfix ``.safetensors`` file into an rsfix state_dict.

    Everything is checked against a freshly built :class:`SUNet` (names and shapes), so the
    result loads with ``strict=True``. Raises CheckpointError with a one-line reason.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such weights file")
    kind = _kind(path)
    model = SUNet()
    if kind == "official-pth":
        sd, dropped = map_official_state_dict(_read_pth(path), model)
        meta: dict[str, str] = {"source": "official SUNet checkpoint"}
    else:
        sd, meta = _read_safetensors(path)
        dropped = []
        target = model.state_dict()
        bad = [
            f"{k} {tuple(v.shape)} (expected {tuple(target[k].shape)})"
            for k, v in sd.items()
            if k in target and v.shape != target[k].shape
        ]
        _raise_on_problems(sorted(set(sd) - set(target)), sorted(set(target) - set(sd)), bad, official=False)
    info = WeightsInfo(
        path=str(path),
        kind=kind,
        tensors=len(sd),
        parameters=sum(t.numel() for t in sd.values()),
        metadata=meta,
        dropped=dropped,
    )
    return sd, info


def save_safetensors(
    state_dict: Mapping[str, torch.Tensor], path: str | Path, *, dtype: torch.dtype | None = None, **metadata: str
) -> None:
    """Write an rsfix weights file: tensors (optionally cast, e.g. to fp16) plus string metadata.

    Metadata always records format, architecture version and rsfix version; pass e.g.
    ``training_data``, ``readout`` (gamma), ``target`` ("first" scanline of frame 2).
    """
    from safetensors.torch import save_file

    meta = {"format": FORMAT_NAME, "arch_version": ARCH_VERSION, "rsfix_version": __version__}
    meta.update({k: str(v) for k, v in metadata.items()})
    tensors = {k: (v.to(dtype) if dtype is not None else v).contiguous() for k, v in state_dict.items()}
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    save_file(tensors, str(tmp), metadata=meta)
    tmp.replace(path)


def load_sunet(path: str | Path, device: torch.device | str = "cpu") -> tuple[SUNet, WeightsInfo]:
    """Build a SUNet, load ``path`` into it (float32, eval mode) on ``device``."""
    sd, info = read_weights(path)
    model = SUNet()
    model.load_state_dict({k: v.float() for k, v in sd.items()}, strict=True)
    return model.to(device).eval(), info
