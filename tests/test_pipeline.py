"""The sliding two-frame window: frame convention, scan transforms, batching, streaming."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from rsfix.methods.base import Correction, correct_first_by_time_reversal
from rsfix.pipeline.scan import Scan, flow_from_top_to_bottom, from_top_to_bottom, to_top_to_bottom
from rsfix.pipeline.stream import SequenceTooShortError, correct_frames


class Recorder:
    """Returns ``cur`` as the 'correction' and records every pair it was given."""

    name = "recorder"
    lookahead = 0
    frame_dtype = np.uint8
    device = "cpu"

    def __init__(self) -> None:
        self.pairs: list[tuple[np.ndarray, np.ndarray]] = []
        self.batches: list[int] = []

    def describe(self) -> dict:
        return {"method": self.name, "device": self.device}

    def correct_first(self, first: np.ndarray, second: np.ndarray, want_flow: bool = False) -> Correction:
        # Like SUNet: trained for the later frame's time only.
        return correct_first_by_time_reversal(self, first, second, want_flow)

    def correct_batch(
        self, prev: Sequence[np.ndarray], cur: Sequence[np.ndarray], want_flow: bool = False
    ) -> list[Correction]:
        self.batches.append(len(prev))
        self.pairs.extend(zip(prev, cur))
        h, w = cur[0].shape[:2]
        # A flow that points "down the scan" (+y) in the corrector's frame, and +x.
        flow = np.zeros((h, w, 2), np.float32)
        flow[..., 0], flow[..., 1] = 1.0, 2.0
        return [Correction(image=c.copy(), flow_prev=flow, flow_cur=flow) for c in cur]


def frames(n: int, h: int = 4, w: int = 6) -> list[np.ndarray]:
    return [np.full((h, w, 3), i, np.uint8) + np.arange(h, dtype=np.uint8)[:, None, None] * 10 for i in range(n)]


def test_one_output_per_input_and_frame_i_comes_from_pair_i_minus_1_i() -> None:
    rec = Recorder()
    src = frames(5)
    out = list(correct_frames(src, rec))
    assert len(out) == 5
    for i in range(1, 5):
        prev, cur = rec.pairs[i]
        assert np.array_equal(prev, src[i - 1]) and np.array_equal(cur, src[i])
        assert np.array_equal(out[i].image, src[i])


def test_frame_0_by_time_reversal_uses_the_reversed_upside_down_pair() -> None:
    rec = Recorder()
    src = frames(3)
    out = list(correct_frames(src, rec, want_flow=True))
    prev, cur = rec.pairs[0]
    assert np.array_equal(prev, src[1][::-1]) and np.array_equal(cur, src[0][::-1])
    # Mapped back: the image is upright again, and the vertical flow component flips sign.
    assert np.array_equal(out[0].image, src[0])
    assert np.allclose(out[0].flow_cur[..., 1], -2.0) and np.allclose(out[0].flow_cur[..., 0], 1.0)


def test_too_short_sequences_are_refused() -> None:
    with pytest.raises(SequenceTooShortError, match="two frames"):
        list(correct_frames(frames(1), Recorder()))
    with pytest.raises(SequenceTooShortError):
        list(correct_frames([], Recorder()))


@pytest.mark.parametrize("batch", [1, 2, 3, 8])
def test_batching_changes_nothing_but_the_batches(batch: int) -> None:
    rec = Recorder()
    out = list(correct_frames(frames(7), rec, batch_size=batch))
    assert [o.image[0, 0, 0] for o in out] == list(range(7))
    assert max(rec.batches) <= batch and sum(rec.batches) == 7


def test_frames_are_streamed_not_collected() -> None:
    pulled = []

    def source():
        for i, f in enumerate(frames(50)):
            pulled.append(i)
            yield f

    it = correct_frames(source(), Recorder(), batch_size=2)
    next(it)
    assert len(pulled) <= 4  # only the first batch was read


@pytest.mark.parametrize("scan", list(Scan))
def test_scan_transforms_show_the_corrector_a_top_to_bottom_readout(scan: Scan) -> None:
    rec = Recorder()
    src = frames(3, h=4, w=6)
    out = list(correct_frames(src, rec, scan=scan, want_flow=True))
    # The corrector saw frames re-oriented to a top-to-bottom scan, and the output is back in place.
    assert np.array_equal(rec.pairs[1][1], to_top_to_bottom(src[1], scan))
    assert all(np.array_equal(o.image, s) for o, s in zip(out, src))
    assert out[1].flow_cur.shape == (4, 6, 2)


def test_flow_mapping_back_matches_a_moved_point() -> None:
    # A point displaced by (dx, dy) in the original frame must read (dx, dy) after the round trip.
    h, w = 5, 7
    for scan in Scan:
        orig = np.zeros((h, w, 2), np.float32)
        orig[..., 0], orig[..., 1] = 3.0, -2.0
        # Express that displacement in the re-oriented frame by moving a marker.
        a = np.zeros((h, w), np.uint8)
        b = np.zeros((h, w), np.uint8)
        a[2, 2], b[0, 5] = 1, 1  # (x, y) = (2, 2) -> (5, 0): displacement (3, -2)
        ta, tb = to_top_to_bottom(a, scan), to_top_to_bottom(b, scan)
        (ya, xa), (yb, xb) = np.argwhere(ta)[0], np.argwhere(tb)[0]
        t_flow = np.zeros(ta.shape + (2,), np.float32)
        t_flow[..., 0], t_flow[..., 1] = xb - xa, yb - ya
        back = flow_from_top_to_bottom(t_flow, scan)
        assert back.shape == (h, w, 2)
        assert np.allclose(back, orig), scan
        assert np.array_equal(from_top_to_bottom(ta, scan), a)


class ExactFirst(Recorder):
    """A corrector that can target the earlier frame of a pair itself (like the flow method)."""

    def __init__(self) -> None:
        super().__init__()
        self.first_calls: list[tuple[np.ndarray, np.ndarray]] = []

    def correct_first(self, first: np.ndarray, second: np.ndarray, want_flow: bool = False) -> Correction:
        self.first_calls.append((first, second))
        return Correction(image=first.copy())


def test_frame_0_comes_from_correct_first_in_time_order() -> None:
    rec = ExactFirst()
    src = frames(4)
    out = list(correct_frames(src, rec, batch_size=3))
    assert len(rec.first_calls) == 1
    first, second = rec.first_calls[0]
    assert np.array_equal(first, src[0]) and np.array_equal(second, src[1])  # upright, in time order
    assert len(rec.pairs) == 3 and np.array_equal(out[0].image, src[0])


def test_flow_method_makes_every_frame_including_frame_0_at_its_own_first_scanline() -> None:
    from rsfix.data.synth import Motion, SynthConfig, render_sequence
    from rsfix.methods.flow import FlowCorrector

    cfg = SynthConfig(width=160, height=120, scene="plane", textures="train")
    seq = render_sequence(3, cfg, 3, motion=Motion(omega=(0.0, 0.04, 0.01), velocity=(0.0, 0.0, 0.0)))
    rs = [(f * 255 + 0.5).astype(np.uint8) for f in seq["rs"]]
    gs = [(f * 255 + 0.5).astype(np.uint8) for f in seq["gs_f"]]
    out = list(correct_frames(rs, FlowCorrector()))

    def psnr(a: np.ndarray, b: np.ndarray) -> float:
        # Ignore a border where content leaves the view.
        d = (a.astype(float) - b)[10:-10, 10:-10]
        return 10 * np.log10(255**2 / np.mean(d**2))

    for i in range(3):
        assert psnr(out[i].image, gs[i]) > psnr(rs[i], gs[i]) + 6, i
