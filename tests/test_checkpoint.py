"""Official checkpoint loading, rsfix safetensors, and the errors for bad files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from make_weights import official_layout_weights
from typer.testing import CliRunner

from rsfix.cli.main import app
from rsfix.model import SUNet
from rsfix.model.checkpoint import CheckpointError, load_sunet, read_weights, save_safetensors

runner = CliRunner()


def test_official_layout_maps_onto_every_parameter_and_drops_only_unused(official_weights_path: Path) -> None:
    sd, info = read_weights(official_weights_path)
    model = SUNet()
    assert set(sd) == set(model.state_dict())
    assert info.parameters == 10_800_698  # the parameters that influence outputs
    official = official_layout_weights()
    assert info.parameters + sum(official[k].numel() for k in info.dropped) == 11_979_152
    # Nothing that the forward pass needs is dropped.
    assert not any(k.startswith(("encoder.", "resizeX2")) for k in info.dropped)
    assert all(
        "_4." in k
        or "pred_im_1" in k
        or "resnet_block_1" in k
        or k.startswith("deconv2")
        or k.startswith("image_decoder_3.")
        for k in info.dropped
    )


def test_safetensors_round_trip_keeps_weights_and_metadata(official_weights_path: Path, tmp_path: Path) -> None:
    model, _ = load_sunet(official_weights_path)
    out = tmp_path / "m.safetensors"
    save_safetensors(model.state_dict(), out, training_data="golden random weights", readout="1.0", target="first")
    model2, info = load_sunet(out)
    assert info.kind == "rsfix-safetensors"
    assert info.metadata["training_data"] == "golden random weights"
    assert info.metadata["arch_version"] == "sunet-1"
    for (k, a), (_, b) in zip(model.state_dict().items(), model2.state_dict().items()):
        assert torch.equal(a, b), k


def _save(obj: object, path: Path) -> Path:
    torch.save(obj, path)
    return path


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: _save({"fc.weight": torch.zeros(2, 2)}, p / "x.pth"), "not a SUNet checkpoint"),
        (
            lambda p: _save(
                {k: v for k, v in official_layout_weights().items() if k != "resizeX2.weight"}, p / "x.pth"
            ),
            "missing 1 official SUNet tensors: refine.weight",
        ),
        (
            lambda p: _save({**official_layout_weights(), "extra.weight": torch.zeros(1)}, p / "x.pth"),
            "unexpected tensors: extra.weight",
        ),
        (
            lambda p: _save({**official_layout_weights(), "resizeX2.weight": torch.zeros(3, 3, 5, 5)}, p / "x.pth"),
            "wrong tensor shapes: resizeX2.weight",
        ),
        (lambda p: _save([1, 2, 3], p / "x.pth"), "not a SUNet checkpoint"),
    ],
)
def test_bad_checkpoints_name_what_is_wrong(tmp_path: Path, make, message: str) -> None:
    path = make(tmp_path)
    with pytest.raises(CheckpointError, match=message):
        read_weights(path)


def test_truncated_and_foreign_files_are_refused(official_weights_path: Path, tmp_path: Path) -> None:
    data = official_weights_path.read_bytes()
    cut = tmp_path / "cut.pth"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        read_weights(cut)
    txt = tmp_path / "notes.txt"
    txt.write_text("hello")
    with pytest.raises(CheckpointError, match="not a weights file"):
        read_weights(txt)


def test_pickled_objects_are_never_unpickled(tmp_path: Path) -> None:
    import datetime

    # Any non-tensor class (here a datetime) would run its own unpickling code: refused.
    path = _save({"encoder.conv_e.net.0.weight": datetime.date(2021, 10, 11)}, tmp_path / "evil.pth")
    with pytest.raises(CheckpointError, match="not a plain tensor checkpoint"):
        read_weights(path)


def test_cli_convert_and_info(official_weights_path: Path, tmp_path: Path) -> None:
    out = tmp_path / "conv.safetensors"
    r = runner.invoke(app, ["weights", "convert", str(official_weights_path), str(out), "--fp16"])
    assert r.exit_code == 0, r.output
    assert out.stat().st_size < 25 * 2**20
    r = runner.invoke(app, ["weights", "info", str(out), "--json"])
    assert r.exit_code == 0
    meta = json.loads(r.stdout)
    assert meta["kind"] == "rsfix-safetensors" and meta["parameters"] == 10_800_698
    assert meta["metadata"]["converted_from"] == "pre_net_G.pth"
    # Refuses to overwrite without --force.
    r = runner.invoke(app, ["weights", "convert", str(official_weights_path), str(out)])
    assert r.exit_code == 1 and "exists" in r.stderr


def test_cli_bad_weights_is_one_line_exit_1(tmp_path: Path) -> None:
    bad = tmp_path / "bad.pth"
    bad.write_bytes(b"PK\x03\x04garbage")
    r = runner.invoke(app, ["weights", "info", str(bad)])
    assert r.exit_code == 1
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("rsfix: error:")
    assert "Traceback" not in r.output


def test_safetensors_whose_header_length_starts_with_0x80_is_still_safetensors(
    official_weights_path: Path, tmp_path: Path
) -> None:
    # The first byte of a safetensors file is the low byte of its header length; 0x80 is also
    # the pickle protocol marker. Pad the metadata until that byte is 0x80. Each padding
    # character lengthens the header by one (safetensors may round it up to 8 bytes, and 0x80
    # is a multiple of 8), so the padding is computed from one file, not searched by writing
    # the whole state dict hundreds of times.
    model, _ = load_sunet(official_weights_path)
    sd = model.state_dict()
    out = tmp_path / "m.safetensors"
    save_safetensors(sd, out, note="")
    with out.open("rb") as f:
        first = f.read(1)[0]
    guess = (0x80 - first) % 256
    for pad in sorted(range(max(0, guess - 8), guess + 9), key=lambda p: abs(p - guess)):
        save_safetensors(sd, out, note="x" * pad)
        with out.open("rb") as f:
            if f.read(1)[0] == 0x80:
                break
    else:
        pytest.fail("could not make a header length with low byte 0x80")
    _, info = read_weights(out)
    assert info.kind == "rsfix-safetensors"
