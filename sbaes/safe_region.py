"""The ``safe_region.json`` document and the human-readable ``report.md``.

The document is self-contained: its ``scene`` block holds every body, the
object at each size, the physics settings and the success rule, so a third
party can re-simulate the region without sbaes.
"""
from __future__ import annotations

import dataclasses
from typing import Any

from sbaes.io.experiments import Setup
from sbaes.logic.postconditions import Postcondition
from sbaes.model.uncertainty import PERTURBATION_STREAM, VALIDATION_PERTURBATION_STREAM, Nominal
from sbaes.model.world import Geometry
from sbaes.sim.engine import EngineSettings

FORMAT = "sbaes.safe_region/1"


def _geometry(g: Geometry) -> dict:
    if g.shape == "cylinder":
        return {"radius": g.radius, "length": g.length, "axis": "local z"}
    return {"half_extents": list(g.half_extents)}


def scene_block(setup: Setup, post: Postcondition, engine: EngineSettings,
                extra_sizes: dict[str, Geometry]) -> dict[str, Any]:
    world, exp = setup.world, setup.experiment
    phys = world.physics
    bodies: list[dict[str, Any]] = [{
        "name": "floor", "shape": "plane", "normal": [0, 0, 1], "position": [0, 0, 0], "mass": 0,
        "lateral_friction": world.floor.lateral_friction, "restitution": world.floor.restitution}]
    for name in exp.scene:
        if name in world.surfaces:
            s = world.surfaces[name]
            bodies.append({"name": name, "shape": "box", "half_extents": list(s.half_extents),
                           "position": list(s.body_position), "orientation_rpy": list(s.tilt_rpy),
                           "mass": 0, "lateral_friction": s.material.lateral_friction,
                           "restitution": s.material.restitution})
        else:
            c = world.containers[name]
            bodies.append({"name": name, "shape": "compound", "mass": 0,
                           "parts": [{"shape": "box", "half_extents": list(h), "position": list(p),
                                      "orientation_rpy": [0, 0, 0]} for h, p in c.parts()],
                           "cavity": [list(a) for a in c.cavity],
                           "lateral_friction": c.material.lateral_friction,
                           "restitution": c.material.restitution})
    spec = world.objects[exp.object]
    sizes = {**world.sizes(exp.object), **extra_sizes}
    return {
        "engine": "pybullet (Bullet), maximal-coordinate rigid bodies, DIRECT client",
        "gravity": list(phys.gravity),
        "time_step": {k: phys.time_step(g) for k, g in sizes.items()},
        "solver_iterations": engine.solver_iterations or phys.solver_iterations,
        "contact_pairs": "Bullet multiplies the two bodies' friction and restitution",
        "settle": {"max_time": exp.max_time, "rest_speed": phys.rest_speed,
                   "rest_window": phys.rest_window, "check_interval": engine.check_interval,
                   "rest_rule": "the object's maximum point speed, |v| + |w| * half diagonal, "
                                "sampled every check_interval, stays <= rest_speed over "
                                "rest_window; not at rest by max_time: timed out (a failure)"},
        "bodies": bodies,
        "object": {"name": spec.name, "shape": spec.geometry.shape, "symmetry": spec.symmetry,
                   "sizes": {k: _geometry(g) for k, g in sizes.items()},
                   "density": spec.density, "mass": {k: spec.mass(g) for k, g in sizes.items()},
                   "lateral_friction": spec.material.lateral_friction,
                   "restitution": spec.material.restitution,
                   "rolling_friction": spec.material.rolling_friction,
                   "spinning_friction": spec.material.spinning_friction,
                   "collision_margin": phys.collision_margin, "linear_damping": 0.0,
                   "release": "pose of the centre of mass, zero velocity (unless "
                              "'uncertainty' perturbs it); orientation "
                              "getQuaternionFromEuler([roll, pitch, yaw])"},
        "uncertainty": None if exp.uncertainty is None else {
            **exp.uncertainty.to_dict(),
            "nominal": dataclasses.asdict(Nominal.of(world, exp.object, exp.target)),
            "streams": {"training": [PERTURBATION_STREAM, "size index (small 0, middle 1, large 2)"],
                        "validation": [VALIDATION_PERTURBATION_STREAM, "validated size's position"]}},
        "success": {"required": list(post.required), "forbidden": list(post.forbidden),
                    "vocabulary": "sbaes/logic/programs/vocabulary.lp (docs/formats.md)",
                    "contact_tolerance": phys.contact_tolerance,
                    "upright_tolerance": phys.upright_tolerance,
                    "support_normal": phys.support_normal},
    }


def _fmt(v: float) -> str:
    return "n/a" if v is None or v != v else f"{v:.3f}"


def report(doc: dict, history: dict[str, list], recall: dict[str, float]) -> str:
    """``report.md``: weights, importance order, dims, boxes, validation, verdict."""
    params = doc["parameters"]
    lines = [f"# Safe region of {doc['experiment']}",
             "",
             f"Operator `{doc['operator']}({doc['object']}, {doc['target']})`, threshold "
             f"{doc['threshold']}, {'certified (Wilson 95% lower bound)' if doc['certified'] else 'plain success rate'}, "
             f"grid `{doc['grid']}`.",
             ""]
    failing = [name for name, v in doc["validation"].items() if not v.get("passed")]
    if not failing:
        verdict = "**Validation: PASSED**"
    else:
        advice = ("do not use the intersection as a precondition" if "all" in failing
                  else "the exported intersection itself passed")
        verdict = f"**Validation: FAILED** for {', '.join(failing)}; {advice}."
    lines += [verdict, ""]
    lines += ["## Weights (WEIGHT-INDEXES)", "",
              "| size | " + " | ".join(params) + " | importance order |",
              "|---|" + "---|" * (len(params) + 1)]
    for size, w in doc["weights_by_size"].items():
        order = ", ".join(p for p in sorted(params, key=lambda p: -w[p]) if w[p] > 0)
        lines.append(f"| {size} | " + " | ".join(f"{w[p]:.3f}" for p in params) + f" | {order} |")
    lines += ["", "## FIND-HIST", "", "| size | steps (dims: max trusted F) | final dims | boxes | share of limits |",
              "|---|---|---|---|---|"]
    for size, region in doc["regions"].items():
        steps = "; ".join(f"({', '.join(d)}): {_fmt(f)}" for d, f in history.get(size, []))
        lines.append(f"| {size} | {steps or '-'} | ({', '.join(region['dims'])}) | "
                     f"{len(region['boxes'])} | {_fmt(doc['coverage'].get(size, float('nan')))} |")
    lb = doc.get("largest_box")
    if lb:
        lines += ["", "Largest single box inside the intersection (a conjunctive precondition): "
                  + ", ".join(f"{d} in [{lo:.4f}, {hi:.4f}]" for d, (lo, hi) in lb.items())]
    lines += ["", "## Validation on fresh releases inside the regions", "",
              "| region | size | n | success rate | Wilson 95% | passed |", "|---|---|---|---|---|---|"]
    for name, v in doc["validation"].items():
        for size, r in v.get("by_size", {}).items():
            lines.append(f"| {name} | {size} | {r['n']} | {_fmt(r['success_rate'])} | "
                         f"[{_fmt(r['wilson95'][0])}, {_fmt(r['wilson95'][1])}] | "
                         f"{'yes' if r['passed'] else 'NO'} |")
    if recall:
        lines += ["", "## Recall", "",
                  "Share of the training releases that succeeded which the intersection contains:", ""]
        lines += [f"- {size}: {_fmt(r)}" for size, r in recall.items()]
    lines += ["", f"Samples per size: " + ", ".join(f"{k} {v}" for k, v in doc["samples"].items()), ""]
    return "\n".join(lines)
