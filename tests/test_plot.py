"""plot: PNGs of hand-made regions over a tiny labelled store; pixels checked for the region."""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from support.documents import region_document, write_region_run as write_run

from sbaes.cli import main
from sbaes.figures import footprint, plot_axes, plot_run, slice_rects
from sbaes.io.experiments import PROJECT_ROOT, load_setup
from sbaes.io.safe_region import load_safe_region
from sbaes.sim.render import REGION, default_cameras, render
from sbaes.stages import Run, label_step

SIMULATION = str(PROJECT_ROOT / "simulations" / "die_on_table.yaml")


@pytest.fixture(scope="module")
def store_run(tmp_path_factory) -> Path:
    """A tiny real store (300 releases per size) with a known region next to it."""
    run = tmp_path_factory.mktemp("plot") / "run"
    label_step(Run(load_setup(SIMULATION), run), budget=300, seed=1, workers=1, progress=False)
    return write_run(run)


def red_share(path: Path, colour=(0.84, 0.15, 0.16), alpha: float = 1.0, tol: float = 0.08) -> float:
    """Share of pixels close to ``colour`` laid over white at ``alpha``."""
    img = mpimg.imread(path)[:, :, :3]
    want = alpha * np.asarray(colour) + (1 - alpha) * 1.0
    return float(np.mean(np.all(np.abs(img - want) < tol, axis=2)))


def test_plot_writes_the_region_and_the_scene(store_run, capsys):
    code = main(["plot", SIMULATION, "--run", str(store_run), "--json"])
    paths = [Path(p) for p in json.loads(capsys.readouterr().out)]
    assert code == 0
    assert [p.name for p in paths] == ["safe_region.png", "scene.png"]
    for p in paths:
        assert p.parent == store_run / "figures" and p.stat().st_size > 20_000
    # the region is filled at alpha 0.6 over white: a quarter of the (x, y) square in each of
    # four panels covers a good share of the figure
    assert red_share(paths[0], alpha=0.6) > 0.05
    # the rendered scene paints the region in plain red on the table top
    assert red_share(paths[1], colour=REGION[:3]) > 0.03


@pytest.mark.slow
def test_an_empty_region_draws_no_red(store_run, tmp_path):
    run = tmp_path / "empty"
    run.mkdir()
    (run / "safe_region.json").write_text(json.dumps(region_document(boxes=())), encoding="utf-8")
    paths = plot_run(Run(load_setup(SIMULATION), run))
    assert red_share(paths[0], alpha=0.6) < 0.001
    assert red_share(paths[1], colour=REGION[:3]) < 0.001


@pytest.mark.slow
def test_training_samples_are_drawn(store_run, tmp_path):
    with_samples = plot_run(Run(load_setup(SIMULATION), store_run), tmp_path / "a")[0]
    bare = tmp_path / "bare"
    write_run(bare)
    without = plot_run(Run(load_setup(SIMULATION), bare), tmp_path / "b")[0]
    blue = (0.29, 0.56, 0.85)   # POSITIVE, faint over white
    assert red_share(with_samples, blue, alpha=0.35, tol=0.12) > red_share(without, blue, alpha=0.35,
                                                                           tol=0.12)


def test_top_view_puts_the_region_where_it_is(tmp_path):
    setup = load_setup(SIMULATION)
    cam = default_cameras(setup)["top"]
    img = render(setup, [((0.05, 0.25), (0.05, 0.25))], cam).astype(float) / 255
    red = np.all(np.abs(img - np.asarray(REGION[:3])) < 0.08, axis=2)
    rows, cols = np.nonzero(red)
    h, w = red.shape
    # +x to the right, +y up: the patch lies in the upper right quadrant
    assert rows.size and rows.max() < h / 2 and cols.min() > w / 2


@pytest.mark.slow
def test_a_three_dim_region_gets_slices(tmp_path):
    doc = region_document()
    box = {"x": [-0.2, 0.2], "y": [-0.25, 0.25], "z": [0.02, 0.16]}
    doc["regions"] = {n: {"dims": ["x", "y", "z"], "boxes": [box]} for n in doc["regions"]}
    doc["weights"] = {"x": 0.4, "y": 0.2, "z": 0.3, "roll": 0.1, "pitch": 0.0, "yaw": 0.0}
    run = tmp_path / "run3"
    run.mkdir()
    (run / "safe_region.json").write_text(json.dumps(doc), encoding="utf-8")
    file = load_safe_region(run / "safe_region.json")
    assert plot_axes(file) == (("x", "z"), ("y",))
    assert slice_rects(file.all, "x", "z", {"y": 0.3}) == []
    assert slice_rects(file.all, "x", "z", {"y": 0.0}) == [((-0.2, 0.2), (0.02, 0.16))]
    assert footprint(file.all) == [((-0.2, 0.2), (-0.25, 0.25))]
    paths = plot_run(Run(load_setup(SIMULATION), run))
    assert [p.name for p in paths] == ["safe_region.png", "safe_region_slices.png", "scene.png"]
    assert all(p.stat().st_size > 20_000 for p in paths)
    assert red_share(paths[1], alpha=0.6) > 0.01


def test_plot_without_a_region_is_an_input_error(tmp_path, capsys):
    assert main(["plot", SIMULATION, "--run", str(tmp_path / "none")]) == 2
    assert "sbaes run" in capsys.readouterr().err
