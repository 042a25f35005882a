"""Releases simulated in MuJoCo by the rules of sbaes's engine, labelled by sbaes's logic.

One :class:`WitnessEngine` holds one MuJoCo model of a scene block at one object size.
A release runs as ``release.steps`` of the block say (``sbaes.sim.scene_spec``):
the state is taken to the world by the block's frame, a release that starts inside
a body fails unsimulated (``overlap``), one above no body is skipped as a miss, the
fall to just above the bodies below is taken ahead (closed form: MuJoCo has no
step-for-step twin of Bullet's fall to repeat), and then the world is stepped one
check interval at a time with the same rest rule, divergence bound, early failure
and time limit.  The end state becomes a :class:`~sbaes.model.state.SimState` that
:class:`~sbaes.logic.postconditions.Postcondition` labels, so ``on``, ``inside``,
``upright``, ``at_rest`` mean exactly what they mean for Bullet's labels.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from clingo import Function, parse_term

from sbaes.logic.postconditions import Postcondition
from sbaes.model.state import BodyState, Contact, SimState
from sbaes.model.world import Physics as WorldPhysics
from sbaes.sim.physics import quaternion, tilt
from sbaes.sim.settle import WINDOW_PARTS
from sbaes.witness.block import Body, SceneSpec
from sbaes.witness.mapping import Options, bullet_target, calibrate, combine
from sbaes.witness.mjcf import Contact as PairContact
from sbaes.witness.mjcf import scene_model, touching_pairs

NO_AABB = ((0, 0, 0), (0, 0, 0))


def _rotation(rpy) -> np.ndarray:
    x, y, z, w = quaternion(rpy)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _box_aabb(half, position, rpy) -> tuple[np.ndarray, np.ndarray]:
    reach = np.abs(_rotation(rpy)) @ np.asarray(half, dtype=float)
    return np.asarray(position) - reach, np.asarray(position) + reach


def body_aabb(body: Body) -> tuple[np.ndarray, np.ndarray]:
    """The body's axis-aligned box as built (a free body at its start pose)."""
    if body.geometry is not None:
        g = body.geometry
        if g.shape == "cylinder":
            axis = np.abs(_rotation(body.rpy)[:, 2])
            reach = g.radius * np.sqrt(np.clip(1 - axis * axis, 0, 1)) + g.half_extents[2] * axis
            return np.asarray(body.position) - reach, np.asarray(body.position) + reach
        return _box_aabb(g.half_extents, body.position, body.rpy)
    if body.solids:
        return _solids_aabb(body)
    boxes = [_box_aabb(p.half_extents, p.position, p.rpy) for p in body.parts]
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def _solids_aabb(body: Body) -> tuple[np.ndarray, np.ndarray]:
    """A URDF body's box in the world: its shapes' corners (a mesh piece's vertices,
    a cylinder's or sphere's bounding box) through the body's pose."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    points = []
    for solid in body.solids:
        if solid.kind == "mesh":
            local = solid.vertices
        else:
            size = solid.size
            half = {"box": size, "cylinder": (size[0], size[0], size[1]),
                    "sphere": (size[0],) * 3}[solid.kind]
            local = signs * np.asarray(half)
        points.append(local @ _rotation(solid.rpy).T + np.asarray(solid.position))
    world = np.vstack(points) @ _rotation(body.rpy).T + np.asarray(body.position)
    return world.min(axis=0), world.max(axis=0)


def postcondition(spec: SceneSpec) -> Postcondition:
    """The block's success rule as sbaes's logic evaluates it: every required atom
    must hold and no forbidden one (``end`` and ``effect_not`` facts say just that)."""
    th, st = spec.thresholds, spec.settle
    physics = WorldPhysics(gravity=spec.gravity, solver_iterations=1,
                           time_steps=((math.inf, min(st.time_step.values())),),
                           collision_margin=0.0, contact_tolerance=th["contact_tolerance"],
                           rest_speed=th["rest_speed"], rest_window=st.rest_window,
                           max_time=st.max_time, upright_tolerance=th["upright_tolerance"],
                           support_normal=th["support_normal"],
                           stay_tolerance=th["stay_tolerance"])
    facts = tuple([Function("end", [parse_term(a)]) for a in spec.required] +
                  [Function("effect_not", [parse_term(a)]) for a in spec.forbidden])
    return Postcondition(spec.required, spec.forbidden, facts, physics)


@dataclass(slots=True)
class Outcome:
    """How each release ended in the witness, its label, and its deepest penetration."""

    status: list[str]
    labels: np.ndarray
    settle_time: np.ndarray
    penetration: np.ndarray       # m, the deepest contact seen at the checks (0: none)
    end_states: list[SimState | None]


class WitnessEngine:
    """One scene block at one size in MuJoCo (``docs/witness.md``)."""

    def __init__(self, spec: SceneSpec, size: str, options: Options = Options()) -> None:
        import mujoco

        self.mj = mujoco
        self.spec, self.size, self.options = spec, size, options
        self.geometry = spec.object.sizes[size]
        bullet_step = spec.settle.time_step[size]
        self.time_step = options.time_step(bullet_step)
        self.contacts = self._contacts(bullet_step, spec.solver_iterations, spec.object_margin)
        xml = scene_model(spec, size, self.contacts, time_step=self.time_step,
                          timeconst=options.timeconst(bullet_step), impratio=options.impratio,
                          rolling_scale=options.rolling_scale)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        st = spec.settle
        self.check_steps = max(1, round(st.check_interval / self.time_step))
        self.rest_checks = max(WINDOW_PARTS, round(st.rest_window / (self.check_steps * self.time_step)))
        self.radius = st.half_diagonal[size]
        self._index()

    def _bodies(self):
        """Every body's material, and the shape and mass of each free one (the object's
        at this size): what a calibration drop needs."""
        spec = self.spec
        materials = {b.name: b.material for b in spec.bodies}
        materials[spec.object.name] = spec.object.material
        shapes = {b.name: (b.geometry, b.mass) for b in spec.bodies if b.free}
        shapes[spec.object.name] = (spec.object.calibration_geometry(self.size),
                                    spec.object.mass[self.size])
        return materials, shapes

    def _contacts(self, bullet_step: float, iterations: int, margin: float
                  ) -> dict[tuple[str, str], PairContact]:
        """Bullet's combined material of every pair, and the damping ratio at which
        MuJoCo's flat drop of the pair's first body rebounds as Bullet's does."""
        spec, opts = self.spec, self.options
        materials, shapes = self._bodies()
        out = {}
        for a, b in touching_pairs(spec):
            pair = combine(materials[a], materials[b])
            geometry, mass = shapes[a]
            target = bullet_target(materials[a], materials[b], geometry, mass, bullet_step,
                                   iterations, margin, spec.gravity)
            damp = calibrate(pair, target * opts.restitution_scale, geometry, mass,
                             opts.time_step(bullet_step), opts.timeconst(bullet_step),
                             spec.gravity, opts.impratio)
            out[a, b] = PairContact(pair, damp)
        return out

    def mapping_table(self, speeds=(1.0, 2.4)) -> list[dict]:
        """Per pair of this size: Bullet's combined material, Bullet's and the witness's
        mean flat-drop rebound, the calibrated damping ratio and the witness's deepest
        penetration at ``speeds`` (m/s; 2.4 is a 30 cm drop) (docs/witness.md)."""
        from sbaes.witness.mapping import mean_mujoco_rebound, mujoco_penetration
        spec, opts = self.spec, self.options
        bullet_step = spec.settle.time_step[self.size]
        dt, tc = opts.time_step(bullet_step), opts.timeconst(bullet_step)
        materials, shapes = self._bodies()
        rows = []
        for (a, b), contact in self.contacts.items():
            geometry, mass = shapes[a]
            m = contact.material
            target = bullet_target(materials[a], materials[b], geometry, mass, bullet_step,
                                   spec.solver_iterations, spec.object_margin, spec.gravity)
            rows.append({
                "size": self.size, "pair": [a, b], "sliding": m.sliding, "rolling": m.rolling,
                "spinning": m.spinning, "restitution": m.restitution, "condim": m.condim,
                "bullet_rebound": target, "dampratio": contact.dampratio,
                "witness_rebound": mean_mujoco_rebound(m, geometry, mass, dt, tc,
                                                       contact.dampratio, spec.gravity,
                                                       opts.impratio),
                "penetration": {repr(v): mujoco_penetration(m, geometry, mass, dt, tc,
                                                            contact.dampratio, spec.gravity,
                                                            opts.impratio, v)[0]
                                for v in speeds}})
        return rows

    def _index(self) -> None:
        m, mj, spec = self.model, self.mj, self.spec
        self.body_id = {b.name: mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, b.name) for b in spec.bodies}
        self.object_id = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, spec.object.name)
        self.names = {i: n for n, i in self.body_id.items()}
        self.geom_body = np.asarray(m.geom_bodyid)
        self.object_qpos = int(m.jnt_qposadr[m.body_jntadr[self.object_id]])
        self.object_qvel = int(m.jnt_dofadr[m.body_jntadr[self.object_id]])
        self.object_geoms = [int(g) for g in np.flatnonzero(self.geom_body == self.object_id)]
        self.other_geoms = [(g, self.names[int(b)]) for g, b in enumerate(self.geom_body)
                            if int(b) in self.names]
        self.free = [(b, int(m.jnt_qposadr[m.body_jntadr[self.body_id[b.name]]]))
                     for b in spec.bodies if b.free]
        self.boxes = [(b.name, *body_aabb(b)) for b in spec.bodies if b.kind != "floor"]
        target = spec.early_failure_target
        tb = spec.body(target) if target != spec.object.name else None
        self.cavity = tb.cavity if tb is not None else None
        lows = [lo[2] for name, lo, _ in self.boxes if name == target] or \
               [lo[2] for _, lo, _ in self.boxes] or [0.0]
        self.target_low = self.cavity[2][0] if self.cavity is not None else min(lows)
        self.floor = next(b.name for b in spec.bodies if b.kind == "floor")

    @cached_property
    def scene_state(self) -> SimState:
        """Kinds and cavities: the static facts of the postcondition check."""
        bodies = tuple(BodyState(b.name, b.kind, (0, 0, 0), (0, 0, 0, 1), NO_AABB)
                       for b in self.spec.bodies)
        bodies += (BodyState(self.spec.object.name, "object", (0, 0, 0), (0, 0, 0, 1), NO_AABB),)
        cavities = {b.name: b.cavity for b in self.spec.bodies if b.cavity is not None}
        return SimState(0.0, self.spec.object.name, bodies, (), None, 0.0, cavities=cavities)

    # -- one release ----------------------------------------------------------------------
    def world_pose(self, state: np.ndarray) -> np.ndarray:
        return self.spec.frame.to_world(np.asarray(state, dtype=float)[None, :], self.geometry)[0]

    def _ground(self, x: float, y: float) -> float:
        ground, r2 = 0.0, self.radius * self.radius
        for _, lo, hi in self.boxes:
            dx = max(lo[0] - x, x - hi[0], 0.0)
            dy = max(lo[1] - y, y - hi[1], 0.0)
            if dx * dx + dy * dy < r2:
                ground = max(ground, hi[2])
        return ground

    def _place(self, pose, velocity=(0.0, 0.0, 0.0)) -> None:
        d, m = self.data, self.model
        self.mj.mj_resetData(m, d)
        for body, adr in self.free:
            x, y, z, w = quaternion(body.rpy)
            d.qpos[adr:adr + 7] = (*body.position, w, x, y, z)
        x, y, z, w = quaternion(pose[3:6])
        a = self.object_qpos
        d.qpos[a:a + 7] = (*pose[:3], w, x, y, z)
        d.qvel[self.object_qvel:self.object_qvel + 3] = velocity
        self.mj.mj_forward(m, d)

    def _object_contacts(self):
        """(other body name, normal z from the other towards the object, distance) of each
        contact of the object MuJoCo holds."""
        d = self.data
        n = d.ncon
        if not n:
            return []
        con = d.contact
        b1 = self.geom_body[con.geom1[:n]]
        b2 = self.geom_body[con.geom2[:n]]
        out = []
        for k in range(n):
            if b1[k] == self.object_id and b2[k] in self.names:
                out.append((self.names[b2[k]], -float(con.frame[k, 2]), float(con.dist[k])))
            elif b2[k] == self.object_id and b1[k] in self.names:
                out.append((self.names[b1[k]], float(con.frame[k, 2]), float(con.dist[k])))
        return out

    def _deepest(self) -> float:
        n = self.data.ncon
        return float(max(0.0, -np.min(self.data.contact.dist[:n]))) if n else 0.0

    def release(self, state: np.ndarray) -> tuple[str, SimState | None, float, float]:
        """Simulate one release (x y z roll pitch yaw in the block's frame): its status,
        end state (None unless it came to rest or stopped plainly failing), settle time
        and deepest penetration."""
        spec, st = self.spec, self.spec.settle
        pose = self.world_pose(state)
        self._place(pose)
        if any(name != self.floor and dist < 0 for name, _, dist in self._object_contacts()):
            return "overlap", None, 0.0, 0.0
        ground = self._ground(pose[0], pose[1])
        if spec.skip_misses and ground == 0.0:
            return "skipped", None, 0.0, 0.0
        g = -spec.gravity[2]
        stop = ground + self.radius + spec.free_fall_margin
        elapsed = 0.0
        if pose[2] > stop and g > 0:
            drop = pose[2] - stop
            elapsed = math.sqrt(2 * drop / g)
            pose = np.array([pose[0], pose[1], stop, *pose[3:6]])
            self._place(pose, (0.0, 0.0, -g * elapsed))
        d, m, mj = self.data, self.model, self.mj
        v = self.object_qvel
        speeds: list[float] = []
        quiet, deepest = 0, 0.0
        start = d.time
        while True:
            mj.mj_step(m, d, nstep=self.check_steps)
            deepest = max(deepest, self._deepest())
            lin, ang = d.qvel[v:v + 3], d.qvel[v + 3:v + 6]
            speed = math.hypot(*lin) + math.hypot(*ang) * self.radius
            t = elapsed + d.time - start
            if not speed <= st.diverged_speed:
                return "diverged", None, t, deepest
            speeds.append(speed)
            quiet = quiet + 1 if speed <= st.rest_speed else 0
            pos = d.qpos[self.object_qpos:self.object_qpos + 3]
            if quiet >= self.rest_checks:
                return "ok", self._end_state(speeds, t), t, deepest
            if pos[2] < self.target_low - self.radius or self._beside_container(pos):
                return "ok", self._end_state(speeds, t), t, deepest   # plainly failed, moving
            if t >= st.max_time - 1e-12:
                return "timeout", None, t, deepest

    def _beside_container(self, pos) -> bool:
        if self.cavity is None:
            return False
        (x1, x2), (y1, y2), (_, rim) = self.cavity
        r = self.radius
        return pos[2] < rim and not (x1 - r <= pos[0] <= x2 + r and y1 - r <= pos[1] <= y2 + r)

    def _end_state(self, speeds: list[float], time: float) -> SimState:
        d, spec = self.data, self.spec
        recent = speeds[-self.rest_checks:]
        part = max(1, len(recent) // WINDOW_PARTS)
        window = tuple(max(recent[k:k + part]) for k in range(0, len(recent), part))[:WINDOW_PARTS]
        best = self._touching()
        contacts = tuple(Contact(n, z, dd) for n, (z, dd) in sorted(best.items()))
        a = self.object_qpos
        pos = tuple(float(v) for v in d.qpos[a:a + 3])
        w, x, y, z = (float(v) for v in d.qpos[a + 3:a + 7])
        orn = (x, y, z, w)
        moved = tuple((b.name, float(np.linalg.norm(d.qpos[adr:adr + 3] - np.asarray(b.position))))
                      for b, adr in self.free)
        body = BodyState(spec.object.name, "object", pos, orn, NO_AABB)
        return SimState(time=time, object=spec.object.name, bodies=(body,), contacts=contacts,
                        support=self._support(pos, best), tilt=tilt(orn, spec.object.symmetry),
                        window_speeds=window, displacements=moved)

    def _touching(self) -> dict[str, tuple[float, float]]:
        """Per body within the contact tolerance of the object: the most upright normal
        (from the body towards the object) and the smallest distance.  MuJoCo's contacts
        give the touching ones; a distance query finds those a hair apart, which
        Bullet's manifold keeps as points of positive distance."""
        tol = self.spec.thresholds["contact_tolerance"]
        best: dict[str, tuple[float, float]] = {}
        for name, nz, dist in self._object_contacts():
            z0, d0 = best.get(name, (-2.0, math.inf))
            best[name] = (max(z0, nz), min(d0, dist))
        fromto = np.zeros(6)
        for own, (geom, name) in ((o, g) for o in self.object_geoms for g in self.other_geoms):
            dist = self.mj.mj_geomDistance(self.model, self.data, own, geom, tol, fromto)
            if dist > tol or dist <= 0.0:
                continue
            gap = fromto[:3] - fromto[3:]
            length = float(np.linalg.norm(gap))
            if length <= 1e-12:
                continue
            z0, d0 = best.get(name, (-2.0, math.inf))
            best[name] = (max(z0, float(gap[2]) / length), min(d0, float(dist)))
        return best

    def _support(self, pos, touching) -> tuple[str, float] | None:
        """The first body straight below the centre, and the gap to it (as the engine's)."""
        geom = np.zeros(1, dtype=np.int32)
        dist = self.mj.mj_ray(self.model, self.data, np.asarray(pos, dtype=float),
                              np.array([0.0, 0.0, -1.0]), None, 1, self.object_id, geom)
        if geom[0] < 0 or dist < 0:
            return None
        body = int(self.geom_body[geom[0]])
        if body not in self.names:
            return None
        name = self.names[body]
        hit = pos[2] - dist
        return name, 0.0 if name in touching else max(0.0, pos[2] - self.radius - hit)

    def run(self, states: np.ndarray) -> Outcome:
        """Every release of ``states`` ((n, 6) in the block's frame), labelled in one solve."""
        states = np.asarray(states, dtype=float)
        n = len(states)
        status, ends = [], []
        times, deep = np.zeros(n), np.zeros(n)
        for i, state in enumerate(states):
            s, end, times[i], deep[i] = self.release(state)
            status.append(s)
            ends.append(end)
        labels, _ = postcondition(self.spec).check(ends, self.scene_state) if n else \
            (np.zeros(0, np.int8), {})
        return Outcome(status, labels, times, deep, ends)
