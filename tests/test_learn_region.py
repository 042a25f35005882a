"""Region algebra: unit cases and hypothesis properties."""
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sbaes.errors import SbaesValueError
from sbaes.model.region import Box, Region, intersect_all

LIM = {"x": (0.0, 1.0), "y": (0.0, 1.0), "z": (0.0, 2.0)}
PARAMS = ("x", "y", "z")


def R(dims, *boxes, limits=LIM):
    return Region(tuple(dims), tuple(Box(dict(zip(dims, b))) for b in boxes), limits)


# ------------------------------------------------------------------ strategies

edge = st.sampled_from([i / 8 for i in range(9)])


@st.composite
def intervals(draw, lo=0.0, hi=1.0):
    a, b = draw(edge), draw(edge)
    a, b = min(a, b) * (hi - lo) + lo, max(a, b) * (hi - lo) + lo
    if a == b:
        b = min(hi, a + (hi - lo) / 8)
        a = b - (hi - lo) / 8
    return (a, b)


@st.composite
def regions(draw):
    dims = draw(st.sampled_from([("x",), ("y",), ("x", "y"), ("y", "z"), ("x", "y", "z")]))
    k = draw(st.integers(0, 4))
    boxes = []
    for _ in range(k):
        boxes.append(Box({d: draw(intervals(*LIM[d])) for d in dims}))
    return Region(dims, tuple(boxes), LIM)


def points(n=4000, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(*LIM[p], n) for p in PARAMS])


PTS = points()
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(regions(), regions())
def test_intersection_commutative_and_inside_both(a, b):
    ab, ba = a.intersect(b), b.intersect(a)
    ina, inb = a.contains(PTS, PARAMS), b.contains(PTS, PARAMS)
    inab, inba = ab.contains(PTS, PARAMS), ba.contains(PTS, PARAMS)
    np.testing.assert_array_equal(inab, inba)
    np.testing.assert_array_equal(inab, ina & inb)
    assert set(ab.dims) == set(a.dims) | set(b.dims)
    assert ab.volume() == pytest.approx(ba.volume(), abs=1e-12)
    assert ab.volume() <= min(a.volume(), b.volume()) + 1e-12


@FAST
@given(regions())
def test_membership_agrees_with_volume(r):
    frac = r.contains(PTS, PARAMS).mean()
    # 4000 uniform points: 4 sigma of a binomial share
    assert abs(frac - r.fraction()) < 4 * np.sqrt(0.25 / PTS.shape[0]) + 1e-9


@FAST
@given(regions())
def test_simplify_dict_roundtrip_and_components_keep_the_set(r):
    inside = r.contains(PTS, PARAMS)
    np.testing.assert_array_equal(r.simplified().contains(PTS, PARAMS), inside)
    back = Region.from_dict(json.loads(json.dumps(r.to_dict())), LIM)
    np.testing.assert_array_equal(back.contains(PTS, PARAMS), inside)
    comps = r.components()
    assert sum(c.volume() for c in comps) == pytest.approx(r.volume(), abs=1e-12)
    union = np.zeros(PTS.shape[0], bool)
    for c in comps:
        union |= c.contains(PTS, PARAMS)
    np.testing.assert_array_equal(union, inside)


@FAST
@given(regions())
def test_largest_box_inside_and_maximal_among_boxes(r):
    box = r.largest_box()
    if r.is_empty():
        assert box is None
        return
    single = Region(r.dims, (box,), LIM)
    inside = r.contains(PTS, PARAMS)
    assert not np.any(single.contains(PTS, PARAMS) & ~inside)
    assert box.volume() >= max(b.volume() for b in r.boxes) - 1e-12


@FAST
@given(regions(), st.tuples(st.floats(-1, 2), st.floats(-1, 2), st.floats(-1, 3)))
def test_nearest_point_is_inside_and_distance_consistent(r, p):
    near = r.nearest_point(p, PARAMS)
    dist = r.distance(p, PARAMS)
    if r.is_empty():
        assert near is None and dist.distance == np.inf
        return
    assert r.contains(np.array([[near[q] for q in PARAMS]]), PARAMS)[0]
    inside = r.contains(np.array([p]), PARAMS)[0]
    assert (dist.distance == 0.0) == bool(inside)
    moved = np.array([p]) + np.array([[dist.shift[q] for q in PARAMS]])
    np.testing.assert_allclose(moved[0], [near[q] for q in PARAMS])


def test_volume_of_overlapping_boxes():
    r = R("xy", ((0, 0.5), (0, 0.5)), ((0.25, 0.75), (0.25, 0.75)))
    assert r.volume() == pytest.approx((0.25 + 0.25 - 0.0625) * 2.0)   # z free, span 2
    assert r.fraction() == pytest.approx(0.4375)


def test_intersection_across_dims_and_limits():
    a = R("x", ((0.0, 0.6),))
    b = Region(("y",), (Box({"y": (0.5, 1.0)}),), {"x": (0.0, 1.0), "y": (0.0, 1.0), "z": (0.5, 2.0)})
    ab = a & b
    assert ab.dims == ("x", "y")
    assert ab.limits["z"] == (0.5, 2.0)
    assert ab.volume() == pytest.approx(0.6 * 0.5 * 1.5)
    assert intersect_all([a, b, Region.whole(LIM)]).volume() == pytest.approx(ab.volume())


def test_two_whole_boxes_intersect_in_the_tighter_limits():
    a = Region.whole({"x": (0.0, 1.0), "y": (0.0, 1.0)})
    b = Region.whole({"x": (0.5, 2.0), "y": (0.0, 1.0)})
    ab = a & b
    assert ab.dims == () and not ab.is_empty() and ab.limits["x"] == (0.5, 1.0)
    assert (a & Region.empty(a.limits)).is_empty()


def test_disjoint_limits_give_empty():
    a = Region.whole({"x": (0.0, 1.0)})
    b = Region.whole({"x": (2.0, 3.0)})
    assert (a & b).is_empty()


def test_components_and_corner_contact():
    r = R("xy", ((0, 0.25), (0, 0.25)), ((0.25, 0.5), (0, 0.25)), ((0.5, 0.75), (0.25, 0.5)),
          ((0.9, 1.0), (0.9, 1.0)))
    comps = r.components()
    assert [len(c.boxes) for c in comps] == [2, 1, 1]     # corner contact is not adjacency


def test_largest_box_L_shape():
    # L shape: bottom strip 1 x 0.25 and left strip 0.25 x 1
    r = R("xy", ((0, 1), (0, 0.25)), ((0, 0.25), (0, 1)))
    box = r.largest_box()
    assert box.volume() == pytest.approx(0.25)
    r = R("xy", ((0, 0.5), (0, 0.5)), ((0.5, 1.0), (0, 0.5)))
    assert r.largest_box().bounds == {"x": (0.0, 1.0), "y": (0.0, 0.5)}


def test_from_cells_merges():
    mask = np.zeros((4, 4), bool)
    mask[1:3, :] = True
    edges = {"x": np.linspace(0, 1, 5), "y": np.linspace(0, 1, 5)}
    r = Region.from_cells(("x", "y"), edges, mask, LIM)
    assert len(r.boxes) == 1 and r.boxes[0].bounds == {"x": (0.25, 0.75), "y": (0.0, 1.0)}


def test_dict_shape_and_dict_of_arrays():
    r = R("xy", ((0.1, 0.2), (0.3, 0.4)))
    assert r.to_dict() == {"dims": ["x", "y"], "boxes": [{"x": [0.1, 0.2], "y": [0.3, 0.4]}]}
    got = r.contains({"x": np.array([0.15, 0.5]), "y": np.array([0.35, 0.35])})
    assert got.tolist() == [True, False]
    assert {"x": 0.15, "y": 0.35} in r


def test_sample_is_uniform_in_union():
    r = R("xy", ((0, 0.5), (0, 0.5)), ((0.25, 0.75), (0.25, 0.75)))
    s = r.sample(20_000, np.random.default_rng(0), PARAMS)
    assert r.contains(s, PARAMS).all()
    in_overlap = (s[:, 0] > 0.25) & (s[:, 0] < 0.5) & (s[:, 1] > 0.25) & (s[:, 1] < 0.5)
    assert in_overlap.mean() == pytest.approx(0.0625 / 0.4375, abs=0.015)
    assert s[:, 2].min() >= 0 and s[:, 2].max() <= 2 and s[:, 2].mean() == pytest.approx(1, abs=0.05)


@pytest.mark.parametrize("data, message", [
    ({"dims": ["x"]}, r'keys "dims" and "boxes"'),
    ({"dims": "x", "boxes": []}, r'"dims" must be a list'),
    ({"dims": ["x"], "boxes": [{"x": [0.5, 0.1]}]}, r"boxes\[0\]\.x must satisfy lo <= hi"),
    ({"dims": ["x"], "boxes": [{"y": [0.1, 0.5]}]}, r"box 0 has intervals for \['y'\]"),
    ({"dims": ["w"], "boxes": []}, r"Region limits lack its dims \['w'\]"),
    ({"dims": ["x"], "boxes": [{"x": "a"}]}, r"must be a pair"),
])
def test_from_dict_errors(data, message):
    with pytest.raises(SbaesValueError, match=message):
        Region.from_dict(data, LIM)


def test_largest_box_of_two_overlapping_boxes_and_its_fallback():
    a = R("x", ((0.0, 0.25),))
    b = R("y", ((0.5, 1.0),))
    dims = ("x", "y")
    u = Region(dims, a.extended(dims).boxes + b.extended(dims).boxes, a.limits)
    assert u.dims == ("x", "y")
    inside = u.contains(PTS, PARAMS)
    np.testing.assert_array_equal(inside, a.contains(PTS, PARAMS) | b.contains(PTS, PARAMS))
    assert u.fraction() == pytest.approx(0.25 + 0.5 - 0.125)
    assert u.largest_box(max_work=1).volume() == pytest.approx(0.5)   # a listed box
    assert u.largest_box().volume() == pytest.approx(0.5)


def test_the_boundary_strip_lies_inside_the_outer_faces_and_skips_a_shared_one():
    import numpy as np
    from sbaes.model.region import Box, Region
    limits = {"x": (-1, 1), "y": (-1, 1), "z": (0, 1), "roll": (-3, 3), "pitch": (-3, 3),
              "yaw": (-3, 3)}
    # two boxes sharing the face x = 0: together the square [-0.5, 0.5]^2
    region = Region(("x", "y"), (Box({"x": (-0.5, 0.0), "y": (-0.5, 0.5)}),
                                 Box({"x": (0.0, 0.5), "y": (-0.5, 0.5)})), limits)
    points = region.sample_strip(4000, np.random.default_rng(0), {"x": 0.05, "y": 0.05})
    x, y = points[:, 0], points[:, 1]
    assert region.contains(points).all()
    assert ((np.abs(np.abs(x) - 0.5) <= 0.05) | (np.abs(np.abs(y) - 0.5) <= 0.05)).all()
    # the shared face is no boundary: near x = 0 only the strips along y = +-0.5 reach
    near_shared = np.abs(x) < 0.05
    assert (np.abs(np.abs(y[near_shared]) - 0.5) <= 0.05).all()
    assert 0.03 < near_shared.mean() < 0.07
    # the free parameters stay uniform in their limits
    assert points[:, 2].min() >= 0 and points[:, 2].max() <= 1 and points[:, 2].std() > 0.25


def test_regions_that_constrain_nothing_intersect_to_the_tighter_limits():
    """Every size's region is its whole sampling box (every release succeeded): the
    intersection is the whole of the common limits, not an error."""
    a = Region((), (Box({}),), {"x": (0.0, 1.0), "y": (0.0, 1.0)})
    b = Region((), (Box({}),), {"x": (0.2, 1.0), "y": (0.0, 0.5)})
    both = intersect_all([a, b])
    assert both.dims == () and len(both.boxes) == 1
    assert both.limits == {"x": (0.2, 1.0), "y": (0.0, 0.5)}
    assert both.contains(np.array([[0.5, 0.25]]), ("x", "y")).all()
