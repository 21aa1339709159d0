from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

FIXTURES = Path(__file__).parent / "fixtures"
sys.path.insert(0, str(FIXTURES))


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """One torch thread per test process (the suite runs as 2 xdist workers on 2 cores): two
    OpenMP threads per worker spin-wait against each other and the training tests ran ~8x
    slower (measured 228 s vs 28 s)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def official_weights_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The golden random weights saved as an official-layout ``pre_net_G.pth``."""
    from make_weights import official_layout_weights

    path = tmp_path_factory.mktemp("weights") / "pre_net_G.pth"
    torch.save(official_layout_weights(), path)
    return path


@pytest.fixture(scope="session")
def golden_pair() -> tuple[np.ndarray, np.ndarray]:
    """The golden RS pair as HxWx3 uint8 RGB (160x224)."""
    import imageio.v3 as iio

    return iio.imread(FIXTURES / "rs_0.png"), iio.imread(FIXTURES / "rs_1.png")
