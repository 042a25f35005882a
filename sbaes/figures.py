"""Figures of a run: the safe regions over the training samples, and the scene.

``safe_region.png`` is the counterpart of the paper's Figures 2 and 3: one
panel per size category and one for their intersection, over the two most
important dimensions (by the WEIGHT-INDEXES weights), the region in red, the
training releases that succeeded (blue) and failed (grey) faintly behind, the
target's outline on top.  A region over more than two dims is cut: the main
figure shows the slice through the centre of the largest safe box, and
``safe_region_slices.png`` shows three slices per region.  ``scene.png`` is a
TinyRenderer picture of the scene with the intersection painted on the target.
"""
from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from sbaes.errors import InputError  # noqa: E402
from sbaes.io.files import atomic_write  # noqa: E402
from sbaes.io.safe_region import SafeRegionDocument  # noqa: E402
from sbaes.model.constants import PARAMETERS, REGION_NAMES, SIZES  # noqa: E402
from sbaes.model.region import Region  # noqa: E402
from sbaes.sampling.store import SampleStore  # noqa: E402
from sbaes.stages.run import Run  # noqa: E402

REGION_COLOUR = "#d62728"           # the paper's red safe areas
POSITIVE = "#4a90d9"
NEGATIVE = "#7f7f7f"
OUTLINE = "#222222"                 # the target
SCENE_OUTLINE = "#a6761d"           # every other body of the scene (the table under a box, clutter)
SIZE_STYLES = {"small": (":", "#6a3d9a"), "middle": ("--", "#e08214"), "large": ("-.", "#1b7837")}
ANGLES = ("roll", "pitch", "yaw")
SLAB = 0.1          # samples within this share of a slice dim's span are drawn in a slice
NEAR = 0.25         # an outline this share of a limit's span beyond the limits still widens the view


def number(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` decimals, never ``-0.000``."""
    text = f"{x:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def share_text(share: float) -> str:
    """A share of the limits for a person: ``0.4 %``, ``36 %``; never ``0%`` for a box."""
    if share <= 0:
        return "0 %"
    if share < 0.0001:
        return "< 0.01 %"
    return f"{100 * share:.2g} %"


def plural(n: int, word: str, words: str | None = None) -> str:
    return f"{n} {word if n == 1 else (words or word + 's')}"


def plot_axes(file: SafeRegionDocument) -> tuple[tuple[str, str], tuple[str, ...]]:
    """The two plotted dims and the further dims the regions are cut along.

    The regions' dims in order of weight; padded with the most important free
    parameters when the regions use fewer than two.
    """
    weights = file.weights
    order = sorted(PARAMETERS, key=lambda d: (-weights.get(d, 0.0), PARAMETERS.index(d)))
    used = [d for d in order if any(d in file.regions[n].dims for n in REGION_NAMES)]
    axes = used[:2] + [d for d in order if d not in used][:max(0, 2 - len(used))]
    h, v = sorted(axes, key=PARAMETERS.index)
    return (h, v), tuple(used[2:])


def slice_rects(region: Region, h: str, v: str, fixed: Mapping[str, float]
                ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The region's boxes cut at ``fixed`` values, as (h, v) rectangles."""
    out = []
    for box in region.boxes:
        if any(d in region.dims and not box[d][0] <= value <= box[d][1]
               for d, value in fixed.items()):
            continue
        out.append(tuple(box[d] if d in region.dims else region.limits[d] for d in (h, v)))
    return out


def _mask(region: Region, h: str, v: str, fixed: Mapping[str, float], lims, n: int = 300):
    """Membership on an n x n grid of the (h, v) plane, for outlines."""
    hs = np.linspace(*lims[0], n)
    vs = np.linspace(*lims[1], n)
    H, V = np.meshgrid(hs, vs)
    cols = {}
    for p in PARAMETERS:
        if p == h:
            cols[p] = H.ravel()
        elif p == v:
            cols[p] = V.ravel()
        else:
            lo, hi = region.limits.get(p, (0.0, 0.0))
            cols[p] = np.full(H.size, fixed.get(p, (lo + hi) / 2))
    return hs, vs, region.contains(cols, PARAMETERS).reshape(H.shape)


def load_samples(run_dir: Path, size: str, columns: Sequence[str], n: int,
                 rng: np.random.Generator) -> dict[str, np.ndarray] | None:
    """About ``n`` training samples of one size (uniformly thinned), or None without a store."""
    store = SampleStore(run_dir)
    if not store.exists:
        return None
    total = store.counts().get(size, 0)
    if not total:
        return None
    keep = min(1.0, n / total)
    parts: dict[str, list[np.ndarray]] = {c: [] for c in (*columns, "label")}
    for table in store.iter_chunks(size, [*columns, "label"]):
        pick = rng.random(table.num_rows) < keep
        for c in parts:
            parts[c].append(table.column(c).to_numpy()[pick])
    return {c: np.concatenate(v) for c, v in parts.items()}


def _pooled(samples: Mapping[str, dict | None], n: int) -> dict[str, np.ndarray] | None:
    """All sizes' samples together, thinned to about ``n`` (a stride keeps it deterministic)."""
    present = [s for s in samples.values() if s is not None]
    if not present:
        return None
    pooled = {c: np.concatenate([s[c] for s in present]) for c in present[0]}
    step = max(1, math.ceil(len(pooled["label"]) / n))
    return {c: a[::step] for c, a in pooled.items()}


def _target_outline(ax, run: Run, h: str, v: str) -> list[tuple[float, float, float, float]]:
    """Draw the scene's surfaces and containers projected onto (h, v); their (h, v) bounds."""
    if h in ANGLES or v in ANGLES:
        return []
    drawn = []
    target = run.experiment.target

    def draw(hs, vs, is_target=False):
        ax.plot(hs, vs, color=OUTLINE if is_target else SCENE_OUTLINE, lw=1.4 if is_target else 1.0,
                zorder=3 if is_target else 2)
        drawn.append((min(hs), max(hs), min(vs), max(vs)))

    world = run.world
    j = ("x", "y", "z").index
    # Outlines are world geometry; a target-frame region is drawn relative to the origin.
    origin = np.asarray(run.frame.origin)
    shift = {"x": origin[0], "y": origin[1], "z": origin[2]}
    plain_draw = draw

    def draw(hs, vs, is_target=False):  # noqa: F811  (the same, in the region's frame)
        plain_draw([a - shift[h] for a in hs], [b - shift[v] for b in vs], is_target)

    for name in run.experiment.scene:
        if name in world.surfaces:
            s = world.surfaces[name]
            sx, sy = s.size[0] / 2, s.size[1] / 2
            local = np.array([[-sx, -sy, 0], [sx, -sy, 0], [sx, sy, 0], [-sx, sy, 0], [-sx, -sy, 0]])
            corners = np.asarray(s.top_centre) + local @ s.rotation.T
        else:
            (x0, x1), (y0, y1), (z0, z1) = world.containers[name].cavity
            if "z" in (h, v):
                other = "x" if "x" in (h, v) else "y"
                (a0, a1) = (x0, x1) if other == "x" else (y0, y1)
                pts = {other: [a0, a1, a1, a0, a0], "z": [z0, z0, z1, z1, z0]}
                draw(pts[h], pts[v], name == target)
                continue
            corners = np.array([[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1], [x0, y0, z1]])
        draw(list(corners[:, j(h)]), list(corners[:, j(v)]), name == target)
    for item in run.experiment.clutter:
        # Other objects on the surface: their footprint (a cylinder's circle) or side view.
        from sbaes.sim.clutter import clutter_pose
        (cx, cy, cz), _ = clutter_pose(world, run.experiment.scene, run.experiment.clutter, item)
        g = world.objects[item.object].geometry
        centre = {"x": cx, "y": cy, "z": cz}
        if "z" in (h, v):
            other = "x" if "x" in (h, v) else "y"
            r = g.half_extents[0 if other == "x" else 1]
            pts = {other: [centre[other] - r, centre[other] + r, centre[other] + r,
                           centre[other] - r, centre[other] - r],
                   "z": [cz - g.half_extents[2]] * 2 + [cz + g.half_extents[2]] * 2
                   + [cz - g.half_extents[2]]}
        elif g.shape == "cylinder":
            t = np.linspace(0, 2 * np.pi, 60)
            pts = {"x": cx + g.radius * np.cos(t), "y": cy + g.radius * np.sin(t)}
        else:
            hx, hy = g.half_extents[:2]
            pts = {"x": [cx - hx, cx + hx, cx + hx, cx - hx, cx - hx],
                   "y": [cy - hy, cy - hy, cy + hy, cy + hy, cy - hy]}
        draw(list(pts[h]), list(pts[v]))
    return drawn


def _unit(d: str) -> str:
    return "rad" if d in ANGLES else "m"


def _panel(ax, run: Run, region: Region, h: str, v: str, fixed: Mapping[str, float],
           samples: dict[str, np.ndarray] | None, title: str,
           outlines: Mapping[str, Region] | None = None) -> None:
    lims = (region.limits[h], region.limits[v])
    if samples is not None and len(samples["label"]):
        keep = np.ones(len(samples["label"]), dtype=bool)
        for d, value in fixed.items():
            lo, hi = region.limits[d]
            keep &= np.abs(samples[d] - value) <= SLAB * (hi - lo)
        dot = float(np.clip(20000 / max(keep.sum(), 1), 1.5, 5.0))   # sparse stores: bigger dots
        for lab, colour in ((-1, NEGATIVE), (1, POSITIVE)):
            m = keep & (samples["label"] == lab)
            ax.scatter(samples[h][m], samples[v][m], s=dot, c=colour, alpha=0.4, lw=0,
                       rasterized=True)
    for (a, b), (c, d) in slice_rects(region, h, v, fixed):
        ax.add_patch(Rectangle((a, c), b - a, d - c, facecolor=REGION_COLOUR, edgecolor="none",
                               alpha=0.6))
    for size, other in (outlines or {}).items():
        hs, vs, mask = _mask(other, h, v, fixed, lims)
        if mask.any() and not mask.all():
            style, colour = SIZE_STYLES[size]
            ax.contour(hs, vs, mask.astype(float), levels=[0.5], colors=[colour],
                       linestyles=[style], linewidths=1.3)
    # The view is the limits, widened to an outline just beyond them (a table top just below
    # the lowest release) but not to a body far outside (the table around a 5 cm holder).
    bounds = _target_outline(ax, run, h, v)
    view = []
    for (lo, hi), k in ((lims[0], 0), (lims[1], 2)):
        near = NEAR * (hi - lo)
        lows = [b[k] for b in bounds if lo - near <= b[k] < lo]
        highs = [b[k + 1] for b in bounds if hi < b[k + 1] <= hi + near]
        a, b = min([lo, *lows]), max([hi, *highs])
        view.append((a - 0.03 * (b - a), b + 0.03 * (b - a)))
    ax.set_xlim(*view[0])
    ax.set_ylim(*view[1])
    if {h, v} <= {"x", "y"}:
        ax.set_aspect("equal")
    clearance = run.experiment.frame == "target"
    name = {d: ("z, clearance" if d == "z" and clearance else d) for d in (h, v)}
    ax.set_xlabel(f"{name[h]} ({_unit(h)})")
    ax.set_ylabel(f"{name[v]} ({_unit(v)})")
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.yaxis.set_major_locator(MaxNLocator(6))
    free = [p for p in PARAMETERS if p not in region.dims]     # a slice only draws them fixed
    if region.is_empty():
        ax.text(0.5, 0.5, "empty", transform=ax.transAxes, ha="center", va="center",
                fontsize=20, color="#555555")
        summary = f"empty: no release is safe enough (over {', '.join(region.dims) or '-'})"
    else:
        summary = (f"{plural(len(region.boxes), 'box', 'boxes')} over ({', '.join(region.dims)}), "
                   f"{share_text(region.fraction())} of the limits")
    ax.set_title(f"{title}\n{summary}\nfree (any value in the limits): {', '.join(free) or 'none'}",
                 fontsize=9)


def _legend(fig, run: Run, with_sizes: bool) -> None:
    others = [n for n in run.experiment.scene if n != run.experiment.target]
    if run.experiment.clutter:
        others.append("clutter")
    handles = [Patch(facecolor=REGION_COLOUR, alpha=0.6, label="safe region"),
               Line2D([], [], ls="", marker="o", ms=4, color=POSITIVE, label="training: success"),
               Line2D([], [], ls="", marker="o", ms=4, color=NEGATIVE, label="training: failure"),
               Line2D([], [], color=OUTLINE, lw=1.4, label=f"target: {run.experiment.target}")]
    if others:
        handles.append(Line2D([], [], color=SCENE_OUTLINE, label=", ".join(others)))
    if with_sizes:
        handles += [Line2D([], [], ls=style, color=colour, label=f"{size} region")
                    for size, (style, colour) in SIZE_STYLES.items()]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 8), fontsize=8,
               frameon=False)


def _fixed_at(file: SafeRegionDocument, cut: Sequence[str]) -> dict[str, float]:
    """Where to cut: the centre of the intersection's largest box, else of the limits."""
    big = file.all.largest_box()
    centre = {} if big is None else big.centre()
    return {d: centre.get(d, sum(file.limits[d]) / 2) for d in cut}


def _fmt_cut(fixed: Mapping[str, float]) -> str:
    return ", ".join(f"{d} = {number(x)} {_unit(d)}" for d, x in fixed.items())


def _size_name(run: Run, name: str) -> str:
    extent = run.world.geometry(run.experiment.object, name).largest_extent
    return f"{name} {run.experiment.object} ({extent * 1000:.3g} mm)"


def region_figure(run: Run, file: SafeRegionDocument, samples: Mapping[str, dict | None],
                  path: Path, fixed: Mapping[str, float] | None = None,
                  points: int = 20000) -> Path:
    """Four panels: small, middle, large and their intersection."""
    (h, v), cut = plot_axes(file)
    fixed = _fixed_at(file, cut) if fixed is None else fixed
    fig, axes = plt.subplots(2, 2, figsize=(10, 11.2))
    for ax, name in zip(axes.ravel(), REGION_NAMES):
        outlines = {s: file.regions[s] for s in SIZES} if name == "all" else None
        data = _pooled(samples, points) if name == "all" else samples.get(name)
        title = "intersection of all sizes" if name == "all" else _size_name(run, name)
        _panel(ax, run, file.regions[name], h, v, fixed, data, title, outlines)
    sup = (f"Safe region of {file.operator}({file.object}, {file.target}), "
           f"threshold {file.threshold}")
    if fixed:
        sup += f"\nslice at {_fmt_cut(fixed)} (training samples within ±{SLAB * 100:.0f} % of its span)"
    fig.suptitle(sup, fontsize=11)
    _legend(fig, run, with_sizes=True)
    fig.tight_layout(rect=(0, 0.03, 1, 0.97))
    _save(fig, path, dpi=110)
    plt.close(fig)
    return path


def slices_figure(run: Run, file: SafeRegionDocument, samples: Mapping[str, dict | None],
                  path: Path, points: int = 20000) -> Path:
    """For regions over three or more dims: three cuts along the first further dim."""
    (h, v), cut = plot_axes(file)
    first = cut[0]
    base = _fixed_at(file, cut)
    lo, hi = file.limits[first]
    values = [lo + (hi - lo) * q for q in (0.2, 0.5, 0.8)]
    fig, axes = plt.subplots(len(values), 4, figsize=(16, 4.3 * len(values) + 0.8))
    for row, value in zip(axes, values):
        fixed = {**base, first: value}
        for ax, name in zip(row, REGION_NAMES):
            data = _pooled(samples, points) if name == "all" else samples.get(name)
            _panel(ax, run, file.regions[name], h, v, fixed, data, f"{name}: {_fmt_cut(fixed)}")
    fig.suptitle(f"Safe regions of {file.experiment} cut along {first}", fontsize=12)
    _legend(fig, run, with_sizes=False)
    fig.tight_layout(rect=(0, 0.03, 1, 0.97))
    _save(fig, path, dpi=90)
    plt.close(fig)
    return path


def footprint(region: Region) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The region projected onto the x-y plane (where above the target one may release)."""
    if "x" not in region.limits or "y" not in region.limits:
        return []
    return [tuple(box[d] if d in region.dims else region.limits[d] for d in ("x", "y"))
            for box in region.boxes]


def scene_figure(run: Run, file: SafeRegionDocument, path: Path) -> Path:
    """The rendered scene from a corner and from above, the intersection painted in red."""
    from sbaes.sim.render import default_cameras, render

    ox, oy, _ = run.frame.origin
    rects = [((a + ox, b + ox), (c + oy, d + oy)) for (a, b), (c, d) in footprint(file.all)]
    cameras = default_cameras(run.setup)
    fig, axes = plt.subplots(1, 2, figsize=(13, 6.2), gridspec_kw={"width_ratios": [4, 3]})
    axes[0].imshow(render(run.setup, rects, cameras["perspective"]))
    axes[0].set_axis_off()
    axes[0].set_title(f"from a corner (the {run.experiment.object} at the example's release)",
                      fontsize=10)
    top = cameras["top"]
    half = math.dist(top.eye, top.target) * math.tan(math.radians(top.fov) / 2)
    cx, cy = top.target[0], top.target[1]
    axes[1].imshow(render(run.setup, rects, top), extent=(cx - half, cx + half, cy - half, cy + half))
    axes[1].set_xlabel("x (m)")
    axes[1].set_ylabel("y (m)")
    axes[1].set_title("from above", fontsize=10)
    if rects:
        sup = (f"{file.experiment}: safe region for all graspable sizes (red, projected "
               f"onto x-y) on the {file.target}")
    else:
        sup = f"{file.experiment}: the safe region for all graspable sizes is empty (nothing painted)"
    fig.suptitle(sup, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    _save(fig, path, dpi=100)
    plt.close(fig)
    return path


def _save(fig, path: Path, dpi: int) -> None:
    """The figure as a PNG, written atomically (never through a link at ``path``)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    atomic_write(path, buffer.getvalue())


def plot_run(run: Run, out_dir: Path | None = None, *, points: int = 20000,
             seed: int = 0) -> list[Path]:
    """Write the run's figures (PNG) to ``out_dir`` (default ``RUN/figures``)."""
    run_dir = run.dir
    path = run_dir / "safe_region.json"
    if not path.exists():
        raise InputError(f"no learned safe region to plot; run 'sbaes run {run.experiment.name} "
                         f"--samples 60000' first", path=run_dir)
    file = run.region()
    out_dir = run_dir / "figures" if out_dir is None else out_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    (h, v), cut = plot_axes(file)
    rng = np.random.default_rng(seed)
    samples = {s: load_samples(run_dir, s, (h, v, *cut), points, rng) for s in SIZES}
    written = [region_figure(run, file, samples, out_dir / "safe_region.png", points=points)]
    if cut:
        written.append(slices_figure(run, file, samples, out_dir / "safe_region_slices.png",
                                     points=points))
    written.append(scene_figure(run, file, out_dir / "scene.png"))
    return written
