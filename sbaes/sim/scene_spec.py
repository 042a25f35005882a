"""The ``scene`` block of ``safe_region.json``: the simulation written out for a third party.

Everything the engine tells pybullet, and every rule by which it turns a
simulated release into an end state, so that the stored labels can be
reproduced with plain pybullet from the document alone (``docs/formats.md``,
"The scene block"; ``tests/test_resimulate.py`` does exactly that).  The
values come from the same functions and constants the engine uses, so the
block cannot drift from what is simulated.
"""
from __future__ import annotations

import dataclasses
import math
from importlib import metadata
from typing import Any

from sbaes.model.frame import Frame
from sbaes.model.streams import PERTURBATION_STREAM, VALIDATION_PERTURBATION_STREAM
from sbaes.model.uncertainty import Nominal
from sbaes.model.world import Geometry, Material, World, body_file
from sbaes.sim.clutter import clutter_pose as _clutter_pose
from sbaes.sim.engine import (DIVERGED_SPEED, FALL_MARGIN, EngineSettings, check_steps_for,
                              rest_checks_for, time_step_for)
from sbaes.sim.physics import ANGULAR_DAMPING, LINEAR_DAMPING, engine_parameters, material_dynamics

RECIPE = (
    "Per size: pybullet.connect(DIRECT); setGravity(*gravity); setPhysicsEngineParameter("
    "**physics_engine_parameters[size]); create the bodies in "
    "list order, each with createCollisionShape (or createCollisionShapeArray), "
    "createMultiBody(baseMass=mass, basePosition=position, baseOrientation="
    "getQuaternionFromEuler(orientation_rpy), useMaximalCoordinates=True) and changeDynamics"
    "(body, -1, **dynamics); the released object last. Per release: the steps in 'release'.")

RELEASE_STEPS = (
    "0. The releasing state (x, y, z, roll, pitch, yaw) is in 'frame' (release.frame): in the "
    "world frame it is the world pose of the centre of mass; in the target frame the centre is "
    "at (O_x + x, O_y + y, O_z + z + h), O the frame's origin and h the centre's height above "
    "the object's lowest point (release.frame.h), orientation unchanged.",
    "1. Put every free body (kind obstacle) back at its position and orientation with zero "
    "velocity.",
    "2. overlap: if the object at the releasing pose interpenetrates any body but the floor "
    "(getClosestPoints(object, body, 0) has a point with distance < 0), the release fails; "
    "nothing is simulated.",
    "3. skip_misses (if enabled): if no body's AABB (getAABB, after building) comes within "
    "half_diagonal of the release's (x, y) in the horizontal plane, the object falls past "
    "everything and the release fails without simulation.",
    "4. free_fall (if enabled): the fall to just above the bodies below is computed ahead "
    "(free_fall.rule) and the object starts from its end with that downward speed; those "
    "steps count as elapsed.  Otherwise it starts at the releasing pose at rest.",
    "5. Step the world check_every_steps[size] steps at a time.  After each batch: speed = "
    "|v| + |w| * half_diagonal[size] (getBaseVelocity).  Not finite or > diverged_speed: "
    "failure.  A counter of consecutive checks with speed <= rest_speed reaching "
    "rest_checks[size]: at rest, the release ends.  early_failure: the release ends "
    "(a failure).  Elapsed steps * time_step >= max_time: timed out, a failure.",
    "Under 'uncertainty' a release also carries its drawn perturbation (stored with the "
    "sample): its pose offset is added to the releasing state before step 2, the target's "
    "and the object's lateral friction and restitution and the object's mass are set by "
    "changeDynamics before step 4, and it starts with the drawn linear and angular "
    "velocity; the free fall then also moves x, y by the horizontal velocity each step, "
    "the ground is taken under the whole drift, and a spinning release is not shortcut.",
    "6. The end state is read right after the last batch; success is decided by 'success' "
    "with the definitions in 'predicates'.")

PREDICATES = {
    "rounding": "every quantity below is rounded to an integer number of thousandths of its "
                "SI unit (mm, mrad, mm/s, thousandths of a unit vector; half away from zero) "
                "before it is compared, thresholds included",
    "touching(O,B)": "pybullet.getContactPoints(bodyA=O) after the last step has a point on B "
                     "with contactDistance <= contact_tolerance",
    "on(O,B)": "B is not the floor and, among those points on B, the largest z component of "
               "contactNormalOnB (from B towards O) is >= support_normal",
    "on_floor(O)": "touching(O,floor)",
    "above(O,B)": "B, not the floor, is the first body hit by rayTest from O's centre straight "
                  "down; the gap is 0 if O touches B, else centre z - half_diagonal - hit z "
                  "(at least 0); above needs gap > 0",
    "inside(O,C)": "O's centre of mass lies in C's cavity box, bounds included",
    "at_rest(O)": "the release ended at rest by the rest rule (every check of the last "
                  "rest_checks was <= rest_speed)",
    "stays(B)": "the free body B ends at most stay_tolerance (Euclidean distance of its "
                "centre) from its start position",
    "upright(O)": "tilt <= upright_tolerance; tilt is the angle between the vertical and the "
                  "symmetry axis, either end up: acos(max_i |R[2][i]|) for symmetry cube (any "
                  "face down), acos(|R[2][2]|) (local z) for every other symmetry, R = "
                  "getMatrixFromQuaternion(orientation) as a 3x3 row-major matrix",
    "lying(O)": "tilt >= pi/2 - upright_tolerance",
    "held(O)": "never, after a release",
}


# An object of no symmetry has one up: its local +z (the tilt runs to pi upside down).
ONE_WAY_UP = {"upright(O)": "tilt <= upright_tolerance; tilt is the angle between the vertical "
                            "and the local z axis, +z up (the object has no symmetry): "
                            "acos(R[2][2]), R = getMatrixFromQuaternion(orientation) as a 3x3 "
                            "row-major matrix",
              "lying(O)": "tilt >= pi/2 - upright_tolerance (upside down included)"}


# A mesh object may be hollow (a mug's centre lies above its own inner bottom).
HOLLOW_ABOVE = {"above(O,B)": PREDICATES["above(O,B)"] + "; a hit on O itself does not count: "
                                                       "the ray goes on from 1e-6 m below that hit "
                                                       "(at most 8 times)"}


FRAME_HEIGHT = ("R = the rotation matrix of getQuaternionFromEuler([roll, pitch, yaw]), "
                "R_2i its world-z row; a box of half extents a: h = sum_i |R_2i| a_i; a "
                "cylinder of radius r and length 2 l along its local z: "
                "h = l |R_22| + r sqrt(1 - R_22^2)")


FRAME_HEIGHT_MESH = ("R = the rotation matrix of getQuaternionFromEuler([roll, pitch, yaw]), "
                     "R_2 its world-z row; h = scale * max_v (-R_2 . v) over the vertices v of "
                     "object.model.hull (the convex hull of the collision pieces about the "
                     "centre of mass, at scale 1)")


def _geometry(g: Geometry) -> dict:
    if g.shape == "mesh":
        return {"scale": g.scale, "half_extents": list(g.half_extents),
                "half_extents_note": "half the sides of the hull's box in the body axes"}
    if g.shape == "cylinder":
        return {"radius": g.radius, "length": g.length, "axis": "local z"}
    return {"half_extents": list(g.half_extents)}


def _shape(g: Geometry) -> str:
    if g.shape == "mesh":
        return ("createCollisionShape(GEOM_MESH, fileName=<run directory>/model.collision.file, "
                "meshScale=[scale] * 3): a compound of one convex hull per OBJ object")
    if g.shape == "cylinder":
        return "createCollisionShape(GEOM_CYLINDER, radius=radius, height=length)"
    return "createCollisionShape(GEOM_BOX, halfExtents=half_extents)"


def _mesh_block(g: Geometry, sizes: dict[str, Geometry], density: float,
                margin: float) -> dict:
    """What a mesh object adds: its files by content hash, its mass properties per size."""
    if g.shape != "mesh":
        return {}
    mesh = g.mesh
    return {"model": {
        **mesh.model,
        "collision": {"file": mesh.collision_run_path, "sha256": mesh.collision_sha256,
                      "pieces": mesh.pieces, "made": mesh.collision,
                      "frame": "the file's axes, origin at the centre of mass, scale 1"},
        "hull": mesh.hull.tolist(),
        "volume": mesh.volume, "centre_of_mass_in_file": list(mesh.centre_of_mass),
        "inertia_per_density": [list(r) for r in mesh.inertia],
        "mass_from": mesh.mass_from},
        "inertia_diagonal": {k: list(s.inertia_diagonal(density)) for k, s in sizes.items()},
        "inertia_frame": "the body axes (the file's) at the centre of mass; products of "
                         "inertia are left out",
        "mesh_dynamics": "after createMultiBody: changeDynamics(body, -1, mass=mass[size], "
                         "localInertiaDiagonal=inertia_diagonal[size], plus dynamics without "
                         "collisionMargin), then changeDynamics(body, -1, collisionMargin="
                         f"{margin!r}) (a compound's pieces keep Bullet's 0.001 m)"}


def _material(m: Material) -> dict:
    return {"lateral_friction": m.lateral_friction, "restitution": m.restitution,
            "rolling_friction": m.rolling_friction, "spinning_friction": m.spinning_friction}


def _dynamics(m: Material, margin: float | None, free: bool) -> dict:
    """The keyword arguments of ``changeDynamics(body, -1, ...)``, as the engine passes them."""
    out = dict(material_dynamics(m))
    if margin is not None:
        out["collisionMargin"] = margin
    if free:
        out.update(linearDamping=LINEAR_DAMPING, angularDamping=ANGULAR_DAMPING,
                   activationState="ACTIVATION_STATE_DISABLE_SLEEPING")
    return out


URDF_LOAD = ("loadURDF(file (relative to the run directory), basePosition=position, "
             "baseOrientation=getQuaternionFromEuler(orientation_rpy), globalScaling="
             "global_scaling, useFixedBase=True, useMaximalCoordinates=True) instead of "
             "createCollisionShape and createMultiBody")


def _urdf_body(world: World, name: str) -> dict:
    """A static body loaded from a URDF: the file by run-relative path and content hash,
    its pose and scale, and the box the logic reads (its top face or its cavity)."""
    body = world.body(name)
    model = body_file(body)
    out = {"name": name, "kind": "container" if name in world.containers else "surface",
           "shape": "urdf", "file": model.run_path, "sha256": model.digest,
           "source": model.source, "files": {rel: digest for rel, digest in model.files},
           "position": list(model.position), "orientation_rpy": list(model.orientation_rpy),
           "global_scaling": model.scale, "mass": 0, **_material(body.material),
           "collision_margin": None, "collision_shape": URDF_LOAD,
           "dynamics": _dynamics(body.material, None, False)}
    if name in world.containers:
        out["cavity"] = [list(a) for a in body.cavity]
        out["cavity_from"] = GEOMETRY_FROM[model.geometry]
    else:
        out["top"] = {"half_extents": list(body.half_extents), "position": list(body.body_position),
                      "orientation_rpy": list(body.tilt_rpy),
                      "note": "the support face is this box's top face; the file's shapes "
                              "are what pybullet collides with"}
        out["top_from"] = GEOMETRY_FROM[model.geometry]
    return out


GEOMETRY_FROM = {"derived": "derived from the file's collision boxes (docs/formats.md)",
                 "declared": "declared in the domain"}


def _bodies(world: World, scene: tuple[str, ...], clutter: tuple, keep_others: bool) -> list:
    margin = world.physics.collision_margin
    bodies: list[dict[str, Any]] = [{
        "name": "floor", "kind": "floor", "shape": "plane", "normal": [0, 0, 1],
        "position": [0, 0, 0], "orientation_rpy": [0, 0, 0], "mass": 0,
        **_material(world.floor), "collision_margin": None,
        "collision_shape": "createCollisionShape(GEOM_PLANE)",
        "dynamics": _dynamics(world.floor, None, False)}]
    for name in scene:
        if body_file(world.body(name)) is not None:
            bodies.append(_urdf_body(world, name))
        elif name in world.surfaces:
            s = world.surfaces[name]
            bodies.append({"name": name, "kind": "surface", "shape": "box",
                           "half_extents": list(s.half_extents), "position": list(s.body_position),
                           "orientation_rpy": list(s.tilt_rpy), "mass": 0, **_material(s.material),
                           "collision_margin": None,
                           "collision_shape": "createCollisionShape(GEOM_BOX, halfExtents="
                                              "half_extents)",
                           "dynamics": _dynamics(s.material, None, False)})
        else:
            c = world.containers[name]
            bodies.append({"name": name, "kind": "container", "shape": "compound", "mass": 0,
                           "position": [0, 0, 0], "orientation_rpy": [0, 0, 0],
                           "parts": [{"shape": "box", "half_extents": list(h), "position": list(p),
                                      "orientation_rpy": [0, 0, 0]} for h, p in c.parts()],
                           "cavity": [list(a) for a in c.cavity], **_material(c.material),
                           "collision_margin": None,
                           "collision_shape": "createCollisionShapeArray(shapeTypes=[GEOM_BOX] * "
                                              "len(parts), halfExtents=parts' half_extents, "
                                              "collisionFramePositions=parts' positions)",
                           "dynamics": _dynamics(c.material, None, False)})
    for item in clutter:
        other = world.objects[item.object]
        position, rpy = _clutter_pose(world, scene, clutter, item)
        bodies.append({"name": item.name, "kind": "obstacle", "object": item.object,
                       "shape": other.geometry.shape, **_geometry(other.geometry),
                       "standing_on": item.on, "position": list(position),
                       "orientation_rpy": list(rpy), "mass": other.mass(),
                       "density": other.density, **_material(other.material),
                       "collision_margin": margin, "linear_damping": LINEAR_DAMPING,
                       "angular_damping": ANGULAR_DAMPING, "sleeping": "disabled",
                       "collision_shape": _shape(other.geometry),
                       "dynamics": _dynamics(other.material, margin, True),
                       "free": True, "reset_before_each_release": True,
                       "must_stay": keep_others,
                       "stay_tolerance": world.physics.stay_tolerance,
                       **_clutter_mesh(other.geometry, other.density, margin)})
    return bodies


def _clutter_mesh(g: Geometry, density: float, margin: float) -> dict:
    """A mesh clutter object's collision file and inertia (built as the object's are)."""
    if g.shape != "mesh":
        return {}
    block = _mesh_block(g, {"middle": g}, density, margin)
    return {"file": g.mesh.collision_run_path, "model": block["model"],
            "inertia_diagonal": block["inertia_diagonal"]["middle"],
            "mesh_dynamics": block["mesh_dynamics"]}


def size_range_block(world: World, object_name: str, engine: EngineSettings,
                     size_range) -> dict[str, Any]:
    """How a continuous-size run's release gets its size, and everything that depends on it."""
    phys = world.physics
    tiers = [[None, engine.time_step]] if engine.time_step else \
        [[None if math.isinf(up_to) else up_to, step] for up_to, step in phys.time_steps]
    iterations = engine.solver_iterations or phys.solver_iterations
    per_step = {}
    for _, dt in tiers:
        checks = check_steps_for(engine, dt)
        per_step[repr(dt)] = {"physics_engine_parameters": engine_parameters(dt, iterations),
                              "check_every_steps": checks,
                              "rest_checks": rest_checks_for(phys, checks, dt)}
    return {
        **size_range.to_dict(),
        "geometry": "the object's 'middle' geometry (object.sizes.middle) with every length "
                    "multiplied by extent / the middle's largest extent",
        "mass": "object.density * the volume of that geometry",
        "half_diagonal": "of that geometry (the distance from its centre to its farthest point)",
        "time_step": {"tiers": tiers,
                      "rule": "a release of extent e runs at the step of the first tier whose "
                              "bound is >= e (null: no bound)",
                      "per_step": per_step},
        "recipe": "per release: create the object at its own size (collisionShape as "
                  "object.collision_shape, createMultiBody(baseMass=mass, ...), changeDynamics "
                  "as object.dynamics), set physics_engine_parameters of its time step, then "
                  "the release steps with half_diagonal, check_every_steps and rest_checks of "
                  "its size; the extent of each stored release is its 'extent' column",
    }


def scene_block(setup, frame: Frame, success: dict, engine: EngineSettings,
                extra_sizes: dict[str, Geometry], size_range=None) -> dict[str, Any]:
    """The ``scene`` block for ``setup``'s object at its three sizes and ``extra_sizes``
    (and, for a continuous-size run, ``size_range``: how each release's size is drawn).

    ``success`` (what the postcondition requires and forbids, built by the
    document's owner) goes in unchanged; ``predicates`` defines its atoms."""
    world, exp = setup.world, setup.experiment
    phys = world.physics
    spec = world.objects[exp.object]
    sizes = {**world.sizes(exp.object), **extra_sizes}
    steps = {k: time_step_for(phys, g, engine) for k, g in sizes.items()}
    checks = {k: check_steps_for(engine, dt) for k, dt in steps.items()}
    iterations = engine.solver_iterations or phys.solver_iterations
    margin = phys.collision_margin
    container_target = exp.target in world.containers
    return {
        "engine": "pybullet (Bullet), maximal-coordinate rigid bodies, DIRECT client",
        "engine_version": {"pybullet": _version("pybullet")},
        "recipe": RECIPE,
        "gravity": list(phys.gravity),
        "time_step": steps,
        "solver_iterations": iterations,
        "physics_engine_parameters": {k: engine_parameters(dt, iterations)
                                      for k, dt in steps.items()},
        "contact_pairs": "Bullet multiplies the two bodies' friction and restitution",
        "settle": {"max_time": exp.max_time, "rest_speed": phys.rest_speed,
                   "rest_window": phys.rest_window, "check_interval": engine.check_interval,
                   "rest_rule": "the object's maximum point speed, |v| + |w| * half diagonal, "
                                "sampled every check_interval, stays <= rest_speed over "
                                "rest_window; not at rest by max_time: timed out (a failure)",
                   "check_every_steps": checks,
                   "rest_checks": {k: rest_checks_for(phys, checks[k], steps[k]) for k in sizes},
                   "half_diagonal": {k: g.half_diagonal for k, g in sizes.items()},
                   "diverged_speed": DIVERGED_SPEED},
        "release": {
            "frame": {**frame.to_dict(),
                      "h": FRAME_HEIGHT_MESH if spec.geometry.shape == "mesh" else FRAME_HEIGHT},
            "steps": list(RELEASE_STEPS),
            "overlap": "a failure, not simulated",
            "skip_misses": engine.skip_misses,
            "free_fall": {
                "enabled": engine.free_fall, "margin": FALL_MARGIN,
                "rule": "ground = the highest AABB top (getAABB z max) among the bodies but "
                        "the floor whose AABB comes within half_diagonal of (x, y) in the "
                        "horizontal plane (squared distance < half_diagonal^2), else 0; stop = "
                        "ground + half_diagonal + margin; from z = release z, v = 0 repeat "
                        "v' = v + g_z * dt, z' = z + v' * dt while z' > stop, accepting each "
                        "such step (count n); the object starts at (x, y, z) with linear "
                        "velocity (0, 0, v), orientation unchanged, n steps elapsed, and the "
                        "free bodies start moving only then",
                "with_uncertainty": "under 'uncertainty' the release starts at the state plus "
                                    "u_dx..u_dyaw; the disk above widens by |(u_vx, u_vy)| times "
                                    "the continuous fall time to the floor; the loop starts from "
                                    "v = u_vz and also repeats x' = x + u_vx * dt, y' = y + u_vy "
                                    "* dt; the object starts with linear velocity (u_vx, u_vy, v) "
                                    "and angular velocity (u_wx, u_wy, u_wz); a release with any "
                                    "angular velocity is not computed ahead (n = 0); before it "
                                    "starts, the target's and the object's lateral friction and "
                                    "restitution and the object's mass (density ratio) are set "
                                    "with changeDynamics"},
            "early_failure": {
                "target": exp.target,
                "rule": "at a check, the centre is below the target's lowest AABB z minus "
                        "half_diagonal" + (", or below the container's rim while outside its "
                                           "cavity widened by half_diagonal in x and y"
                                           if container_target else ""),
                "note": "ends a release that has plainly failed; it cannot change a label"},
            "cells": engine.cells,
            "cells_note": "the engine runs this many copies of the scene in one world, kept "
                          "apart by collision filters; each gives what a world of its own "
                          "gives"},
        "bodies": _bodies(world, exp.scene, exp.clutter, exp.keep_others),
        "object": {"name": spec.name, "kind": "object", "shape": spec.geometry.shape,
                   "symmetry": spec.symmetry,
                   "sizes": {k: _geometry(g) for k, g in sizes.items()},
                   "density": spec.density, "mass": {k: spec.mass(g) for k, g in sizes.items()},
                   **_material(spec.material),
                   "collision_margin": margin, "linear_damping": LINEAR_DAMPING,
                   "angular_damping": ANGULAR_DAMPING, "sleeping": "disabled",
                   "collision_shape": _shape(spec.geometry),
                   "dynamics": _dynamics(spec.material, margin, True),
                   "release": "pose of the centre of mass, zero velocity (unless "
                              "'uncertainty' perturbs it); orientation "
                              "getQuaternionFromEuler([roll, pitch, yaw])",
                   **_mesh_block(spec.geometry, sizes, spec.density, margin)},
        "uncertainty": None if exp.uncertainty is None else {
            **exp.uncertainty.to_dict(),
            "nominal": dataclasses.asdict(Nominal.of(world, exp.object, exp.target)),
            "streams": {"training": [PERTURBATION_STREAM, "size index (small 0, middle 1, large 2)"],
                        "validation": [VALIDATION_PERTURBATION_STREAM, "validated size's position"]}},
        "size_range": None if size_range is None else
        size_range_block(world, exp.object, engine, size_range),
        "success": success,
        "predicates": {**PREDICATES, **(HOLLOW_ABOVE if spec.geometry.shape == "mesh" else {}),
                       **(ONE_WAY_UP if spec.symmetry == "none" else {}),
                       "thresholds": {"contact_tolerance": phys.contact_tolerance,
                                      "support_normal": phys.support_normal,
                                      "upright_tolerance": phys.upright_tolerance,
                                      "stay_tolerance": phys.stay_tolerance,
                                      "rest_speed": phys.rest_speed,
                                      "right_angle": math.pi / 2}},
    }


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None
