"""Which labelled releases speak for a pose: the nearest in every region parameter, and in
a continuous-size run the nearest in size too."""
from __future__ import annotations

import numpy as np

from sbaes.diagnosis.core import nearest_labels


def test_a_large_die_is_judged_by_labels_of_its_own_size():
    rng = np.random.default_rng(0)
    n = 20_000
    X = rng.uniform(-0.3, 0.3, (n, 2))
    extents = rng.uniform(0.005, 0.015, n)
    success = extents < 0.01                   # at every pose: small dice succeed, large fail
    point, span = np.zeros(2), np.full(2, 0.6)
    by_pose = nearest_labels(X, point, span, 200)
    by_size = nearest_labels(X, point, span, 200, (extents, 0.015, 0.01))
    assert 0.35 < success[by_pose].mean() < 0.65          # sizes mixed: the large die looks half safe
    assert success[by_size].mean() == 0.0                  # its own size: it fails
    assert np.all(np.abs(extents[by_size] - 0.015) <= 0.01 * 0.25)


def test_without_sizes_the_nearest_pose_decides_and_ties_keep_row_order():
    X = np.array([[0.0, 0.1], [0.1, 0.0], [0.05, 0.0], [0.3, 0.3]])
    assert list(nearest_labels(X, np.zeros(2), np.ones(2), 3)) == [2, 0, 1]

