from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

FIXTURES = Path(__file__).parent / "fixtures"
sys.path.insert(0, str(FIXTURES))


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
