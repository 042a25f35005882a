"""HyperGrid: the paper's 50-samples-per-bin rule and overrides."""
import numpy as np
import pytest

from sbaes.errors import SbaesValueError
from sbaes.learn.grid import HyperGrid, default_bins

LIM = {"x": (-0.4, 0.4), "y": (-0.4, 0.4), "z": (0.75, 1.2)}


def test_default_bins_rule():
    assert default_bins(200_000, 6) == 3          # (4000) ** (1/6) = 3.98
    assert default_bins(200_000, 4) == 7          # (4000) ** (1/4) = 7.95
    assert default_bins(50 * 10 ** 3, 3) == 10   # exact cube
    assert default_bins(10, 6) == 2               # never fewer than 2
    b = default_bins(10 ** 7, 6)
    assert 10 ** 7 / b ** 6 >= 50 and 10 ** 7 / (b + 1) ** 6 < 50


def test_overrides_and_edges():
    g = HyperGrid.from_samples(LIM, ("x", "y", "z"), 1000, bins={"z": 3})
    assert g.bins == (default_bins(1000, 3), default_bins(1000, 3), 3)
    np.testing.assert_allclose(g.edges("z"), [0.75, 0.9, 1.05, 1.2])
    g = HyperGrid.from_samples(LIM, ("x", "y", "z"), 1000, bins=4)
    assert g.bins == (4, 4, 4) and g.n_cells() == 64 and g.n_cells(("x",)) == 4


def test_index_upper_limit_in_last_bin():
    g = HyperGrid.from_samples(LIM, ("x", "y", "z"), 1000, bins=4)
    U = np.array([[0.0, 1.0, 0.5], [0.999, 0.25, 0.0]])
    np.testing.assert_array_equal(g.bin_index(U), [[0, 3, 2], [3, 1, 0]])
    assert g.flat_index(U[:, :2], ("x", "y")).tolist() == [3, 13]


def test_unknown_bins_name():
    with pytest.raises(SbaesValueError, match="unknown parameters"):
        HyperGrid.from_samples(LIM, ("x",), 10, bins={"w": 3})
