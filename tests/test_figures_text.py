"""What the figures say: plurals, shares, signs, free parameters, empty panels, the view."""
from __future__ import annotations

import matplotlib.pyplot as plt

from sbaes.figures import _legend, _panel, number, plural, share_text
from sbaes.model.region import Box, Region
from sbaes.stages import Run

LIMITS = {"x": (-0.4, 0.4), "y": (-0.4, 0.4), "z": (0.75, 1.05), "roll": (-3.1, 3.1),
          "pitch": (-3.1, 3.1), "yaw": (-3.1, 3.1)}


def test_numbers_for_a_person():
    assert number(-0.0001) == "0.000" and number(-0.25) == "-0.250"
    assert share_text(0.004) == "0.4 %" and share_text(0.36) == "36 %" and share_text(0) == "0 %"
    assert plural(1, "box", "boxes") == "1 box" and plural(3, "box", "boxes") == "3 boxes"


def _drawn(setup, region, fixed=None):
    fig, ax = plt.subplots()
    # A read-only run of no directory: the panels read the setup and the frame only.
    _panel(ax, Run(setup, "no-such-run", writable=False), region, "x", "y", fixed or {}, None,
           "title")
    return fig, ax


def test_a_panel_names_its_free_parameters_and_one_box(setups):
    region = Region(("x", "y"), (Box({"x": (-0.08, 0.08), "y": (-0.08, 0.08)}),), LIMITS)
    fig, ax = _drawn(setups["die_on_table"], region)
    title = ax.get_title()
    assert "1 box over (x, y)" in title and "4 % of the limits" in title
    assert "free (any value in the limits): z, roll, pitch, yaw" in title
    plt.close(fig)


def test_an_empty_panel_says_so(setups):
    fig, ax = _drawn(setups["die_on_table"], Region.empty(LIMITS, ("x", "y")))
    assert [t.get_text() for t in ax.texts] == ["empty"] and "empty" in ax.get_title()
    plt.close(fig)


def test_the_view_is_the_limits_not_the_table_around_a_small_holder(setups):
    setup = setups["pencil_into_box"]
    limits = {**LIMITS, "x": (-0.03, 0.03), "y": (-0.03, 0.03)}
    fig, ax = _drawn(setup, Region.empty(limits, ("x", "y")))
    lo, hi = ax.get_xlim()
    assert -0.05 < lo < -0.03 and 0.03 < hi < 0.05
    plt.close(fig)


def test_the_legend_names_the_target_and_the_other_bodies(setups):
    fig = plt.figure()
    _legend(fig, setups["pencil_into_box"], with_sizes=False)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    target = setups["pencil_into_box"].experiment.target
    assert f"target: {target}" in labels and any("table" in label for label in labels)
    plt.close(fig)
