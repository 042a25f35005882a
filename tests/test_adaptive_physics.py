"""The adaptive strategy on the real die_on_table: the region stops before the table's edge."""
from __future__ import annotations

import json

import numpy as np
import pytest

from sbaes.io.safe_region import load_safe_region
from sbaes.learn.adaptive import AdaptiveOptions
from sbaes.stages import LearnOptions, Run, label_step, learn_step


@pytest.mark.slow
def test_adaptive_region_excludes_the_table_edge(setups, tmp_path):
    setup = setups["die_on_table"]
    summary = label_step(Run(setup, tmp_path), budget=1500, seed=2, workers=2, strategy="adaptive",
                         adaptive=AdaptiveOptions())
    assert all(t.rows <= 1500 for t in summary.sizes.values())
    result = learn_step(Run(setup, tmp_path), LearnOptions(validation_samples=300, workers=2))
    doc = json.loads((tmp_path / "safe_region.json").read_text())
    assert doc["strategy"] == "adaptive" and set(doc["adaptive"]) == {"small", "middle", "large"}
    region = load_safe_region(tmp_path / "safe_region.json")
    assert {"x", "y"} <= set(region.all.dims)
    half = setup.world.surfaces["table"].half_extents[0]
    for box in region.all.boxes:
        assert -half <= box["x"][0] and box["x"][1] <= half
        assert -half <= box["y"][0] and box["y"][1] <= half
    # z is the clearance above the top (die_on_table's target frame).
    probe = {"x": np.array([0.0, 0.31, -0.33, 0.0]), "y": np.array([0.0, 0.0, 0.0, -0.32]),
             "z": np.full(4, 0.03), "roll": np.zeros(4), "pitch": np.zeros(4), "yaw": np.zeros(4)}
    assert list(region.all.contains(probe)) == [True, False, False, False]
    assert result.passed == doc["validation"]["all"]["passed"]
    assert 0 < doc["recall"]["middle"] <= 1
