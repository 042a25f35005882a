"""report.md tells what the adaptive confirmation's face strips did to the boxes."""
from __future__ import annotations

from sbaes.stages.report import _face_strips


def _face(n, s, below=False):
    return {"parameter": "x", "side": "upper", "n": n, "successes": s, "shown_below": below}


def test_the_face_strips_line_counts_each_box_once_and_names_the_lowest_strip_that_passed():
    strips = [
        {"round": 0, "box": {"x": [0, 1]}, "verdict": "unplanned"},
        {"round": 0, "box": {"x": [2, 3]}, "verdict": "kept", "faces": [_face(20, 19), _face(20, 20)]},
        {"round": 0, "box": {"x": [4, 5]}, "verdict": "shrunk", "to": {"x": [4, 4.99]},
         "faces": [_face(20, 6, True)]},
        {"round": 1, "box": {"x": [4, 4.99]}, "verdict": "kept", "faces": [_face(20, 17)]},
    ]
    strips[1]["faces"].append(_face(10, 8))            # a first look that was not its last
    doc = {"adaptive": {"small": {"strips": strips, "options": {"strip_samples": 20}},
                        "large": {"strips": []}}}
    (line,) = [line for line in _face_strips(doc) if line]
    assert "small: 2 boxes kept after 1 cuts, 0 dropped, 1 not worth a test" in line
    assert "lowest face strip not shown below 17/20" in line and "large" not in line
    assert _face_strips({"adaptive": {"small": {"strips": []}}}) == []
