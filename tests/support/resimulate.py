"""Re-simulate releases from the ``scene`` block of a safe_region.json alone.

What a third party would write after reading docs/formats.md ("The scene
block"): plain pybullet and plain Python, nothing of sbaes.  It rebuilds the
world, runs each release as the block's ``release.steps`` say and decides
success by the block's ``success`` and ``predicates``.  A release of a
continuous-size run carries its own extent: its size, mass and time step are
then derived as the block's ``size_range`` says.  A mesh object's collision pieces
are read from the run directory (``object.model.collision.file``, relative to it).
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import pybullet as p

ATOM = re.compile(r"^([a-z_]+)\(([a-z0-9_,]+)\)$")


def fact(value: float) -> int:
    """Thousandths of the SI unit, rounded half away from zero (the block's ``rounding``)."""
    return int(math.floor(value * 1000 + 0.5)) if value >= 0 else -int(math.floor(-value * 1000 + 0.5))


def _shape(client: int, body: dict, run_dir: Path | None = None) -> int:
    if body["shape"] == "mesh":
        scale = body["scale"]
        return p.createCollisionShape(p.GEOM_MESH, fileName=str(run_dir / body["file"]),
                                      meshScale=[scale] * 3, physicsClientId=client)
    if body["shape"] == "plane":
        return p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    if body["shape"] == "box":
        return p.createCollisionShape(p.GEOM_BOX, halfExtents=body["half_extents"],
                                      physicsClientId=client)
    if body["shape"] == "cylinder":
        return p.createCollisionShape(p.GEOM_CYLINDER, radius=body["radius"],
                                      height=body["length"], physicsClientId=client)
    if body["shape"] == "compound":
        parts = body["parts"]
        return p.createCollisionShapeArray(
            shapeTypes=[p.GEOM_BOX] * len(parts), halfExtents=[q["half_extents"] for q in parts],
            collisionFramePositions=[q["position"] for q in parts], physicsClientId=client)
    raise ValueError(f"unknown shape {body['shape']!r}")


def _dynamics(spec: dict) -> dict:
    out = dict(spec)
    if "activationState" in out:
        out["activationState"] = getattr(p, out["activationState"])
    return out


def sized(scene: dict, extent: float) -> dict:
    """What the block says of an object of largest extent ``extent`` (its ``size_range``):
    geometry, mass, half diagonal, time step and what follows from the step."""
    obj, rule = scene["object"], scene["size_range"]
    middle = obj["sizes"]["middle"]
    if obj["shape"] == "mesh":
        model = obj["model"]
        scale = middle["scale"] * extent / (2 * max(middle["half_extents"]))
        geometry = {"scale": scale, "half_extents": [h * scale / middle["scale"]
                                                     for h in middle["half_extents"]]}
        volume = model["volume"] * scale ** 3
        half_diagonal = scale * max(math.sqrt(sum(c * c for c in v)) for v in model["hull"])
    elif obj["shape"] == "cylinder":
        factor = extent / max(2 * middle["radius"], middle["length"])
        geometry = {"radius": middle["radius"] * factor, "length": middle["length"] * factor}
        r, l = geometry["radius"], geometry["length"] / 2
        volume, half_diagonal = math.pi * r * r * 2 * l, math.hypot(r, l)
    else:
        factor = extent / (2 * max(middle["half_extents"]))
        geometry = {"half_extents": [h * factor for h in middle["half_extents"]]}
        a = geometry["half_extents"]
        volume, half_diagonal = 8 * a[0] * a[1] * a[2], math.sqrt(sum(h * h for h in a))
    dt = next(step for bound, step in rule["time_step"]["tiers"] if bound is None or extent <= bound)
    per = rule["time_step"]["per_step"][repr(dt)]
    return {"geometry": geometry, "mass": obj["density"] * volume, "half_diagonal": half_diagonal,
            "time_step": dt, **per}


class World:
    """The scene of one object size, reused release after release (``extent``: an object
    of that largest extent, as a continuous-size run's ``size_range`` says)."""

    def __init__(self, scene: dict, size: str, extent: float | None = None,
                 run_dir: Path | None = None) -> None:
        self.scene, self.size = scene, size
        own = None if extent is None else sized(scene, extent)
        self.client = c = p.connect(p.DIRECT)
        p.setGravity(*scene["gravity"], physicsClientId=c)
        p.setPhysicsEngineParameter(**(scene["physics_engine_parameters"][size] if own is None
                                       else own["physics_engine_parameters"]), physicsClientId=c)
        self.dt = scene["time_step"][size] if own is None else own["time_step"]
        self.ids: dict[str, int] = {}
        self.kinds: dict[str, str] = {}
        self.free: list[tuple[int, list, tuple]] = []     # id, start position, orientation
        for body in scene["bodies"]:
            orn = p.getQuaternionFromEuler(body["orientation_rpy"])
            if body["shape"] == "urdf":       # a file of the run directory
                bid = p.loadURDF(str(run_dir / body["file"]), basePosition=body["position"],
                                 baseOrientation=orn, globalScaling=body["global_scaling"],
                                 useFixedBase=True, useMaximalCoordinates=True,
                                 physicsClientId=c)
            else:
                bid = p.createMultiBody(baseMass=body["mass"],
                                        baseCollisionShapeIndex=_shape(c, body),
                                        basePosition=body["position"], baseOrientation=orn,
                                        useMaximalCoordinates=True, physicsClientId=c)
            p.changeDynamics(bid, -1, **_dynamics(body["dynamics"]), physicsClientId=c)
            self.ids[body["name"]], self.kinds[body["name"]] = bid, body["kind"]
            if body.get("free"):
                self.free.append((bid, body["position"], orn))
        obj = scene["object"]
        self.name = obj["name"]
        self.geometry = obj["sizes"][size] if own is None else own["geometry"]
        geometry = {"shape": obj["shape"], **self.geometry}
        if obj["shape"] == "mesh":
            geometry["file"] = obj["model"]["collision"]["file"]
        mass = obj["mass"][size] if own is None else own["mass"]
        self.body = p.createMultiBody(baseMass=mass,
                                      baseCollisionShapeIndex=_shape(c, geometry, run_dir),
                                      basePosition=[0, 0, 100], useMaximalCoordinates=True,
                                      physicsClientId=c)
        if obj["shape"] == "mesh":
            # The block's mesh_dynamics: the inertia with the mass, the margin last.
            dynamics = _dynamics(obj["dynamics"])
            margin = dynamics.pop("collisionMargin")
            per_kg = [v / obj["mass"]["middle"] for v in obj["inertia_diagonal"]["middle"]]
            p.changeDynamics(self.body, -1, **dynamics, mass=mass,
                             localInertiaDiagonal=[v * mass * (self.geometry["scale"] /
                                                               obj["sizes"]["middle"]["scale"]) ** 2
                                                   for v in per_kg], physicsClientId=c)
            p.changeDynamics(self.body, -1, collisionMargin=margin, physicsClientId=c)
        else:
            p.changeDynamics(self.body, -1, **_dynamics(obj["dynamics"]), physicsClientId=c)
        self.ids[self.name], self.kinds[self.name] = self.body, "object"
        # AABBs of everything but the floor, as built (free bodies at their start).
        self.boxes = [(name, p.getAABB(bid, physicsClientId=c)) for name, bid in self.ids.items()
                      if self.kinds[name] not in ("floor", "object")]
        self.cavities = {b["name"]: b["cavity"] for b in scene["bodies"] if "cavity" in b}
        settle = scene["settle"]
        if own is None:
            self.radius = settle["half_diagonal"][size]
            self.check_steps = settle["check_every_steps"][size]
            self.rest_checks = settle["rest_checks"][size]
        else:
            self.radius = own["half_diagonal"]
            self.check_steps, self.rest_checks = own["check_every_steps"], own["rest_checks"]

    def close(self) -> None:
        p.disconnect(physicsClientId=self.client)

    # -- one release ---------------------------------------------------------------
    def _ground(self, x: float, y: float) -> float:
        ground = 0.0
        for _, (lo, hi) in self.boxes:
            dx = max(lo[0] - x, x - hi[0], 0.0)
            dy = max(lo[1] - y, y - hi[1], 0.0)
            if dx * dx + dy * dy < self.radius * self.radius:
                ground = max(ground, hi[2])
        return ground

    def _free_fall(self, z: float, ground: float) -> tuple[int, float, float]:
        g = self.scene["gravity"][2]
        stop = ground + self.radius + self.scene["release"]["free_fall"]["margin"]
        v, n = 0.0, 0
        while True:
            v_next = v + g * self.dt
            z_next = z + v_next * self.dt
            if not z_next > stop:
                return n, z, v
            z, v, n = z_next, v_next, n + 1

    def _early_failure(self, pos, target: str) -> bool:
        lows = [lo[2] for name, (lo, _) in self.boxes if name == target] or \
               [lo[2] for _, (lo, _) in self.boxes] or [0.0]
        if pos[2] < min(lows) - self.radius:
            return True
        if target in self.cavities:
            (x1, x2), (y1, y2), (_, rim) = self.cavities[target]
            r = self.radius
            return pos[2] < rim and not (x1 - r <= pos[0] <= x2 + r and y1 - r <= pos[1] <= y2 + r)
        return False

    def world_pose(self, state) -> tuple[float, float, float]:
        """The centre's world position of a releasing state in the block's frame."""
        frame = self.scene["release"]["frame"]
        x, y, z = (float(v) for v in state[:3])
        if frame["name"] == "world":
            return x, y, z
        orn = p.getQuaternionFromEuler([float(v) for v in state[3:6]])
        row = p.getMatrixFromQuaternion(orn)[6:9]
        obj = self.scene["object"]
        size = self.geometry
        if obj["shape"] == "mesh":
            h = size["scale"] * max(-sum(r * v for r, v in zip(row, vertex))
                                    for vertex in obj["model"]["hull"])
        elif obj["shape"] == "cylinder":
            c = abs(row[2])
            h = size["length"] / 2 * c + size["radius"] * math.sqrt(max(0.0, 1 - c * c))
        else:
            h = sum(abs(r) * a for r, a in zip(row, size["half_extents"]))
        ox, oy, oz = frame["origin"]
        return ox + x, oy + y, oz + z + h

    def release(self, state) -> tuple[str, dict | None]:
        """Simulate one release (x y z roll pitch yaw, in the block's frame): status and end state."""
        c, body, scene = self.client, self.body, self.scene
        x, y, z = self.world_pose(state)
        orn = p.getQuaternionFromEuler([float(v) for v in state[3:6]])
        for bid, position, rest in self.free:
            p.resetBasePositionAndOrientation(bid, position, rest, physicsClientId=c)
            p.resetBaseVelocity(bid, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        p.resetBasePositionAndOrientation(body, [x, y, z], orn, physicsClientId=c)
        p.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        try:
            for name, bid in self.ids.items():
                if self.kinds[name] in ("floor", "object"):
                    continue
                if any(pt[8] < 0 for pt in p.getClosestPoints(body, bid, 0.0, physicsClientId=c)):
                    return "overlap", None
            ground = self._ground(x, y)
            if scene["release"]["skip_misses"] and ground == 0.0:
                return "skipped", None
            steps, z0, v0 = (self._free_fall(z, ground) if scene["release"]["free_fall"]["enabled"]
                             else (0, z, 0.0))
            p.resetBasePositionAndOrientation(body, [x, y, z0], orn, physicsClientId=c)
            p.resetBaseVelocity(body, [0, 0, v0], [0, 0, 0], physicsClientId=c)
            settle = scene["settle"]
            quiet = 0
            while True:
                for _ in range(self.check_steps):
                    p.stepSimulation(physicsClientId=c)
                steps += self.check_steps
                lin, ang = p.getBaseVelocity(body, physicsClientId=c)
                speed = math.hypot(*lin) + math.hypot(*ang) * self.radius
                if not speed <= settle["diverged_speed"]:
                    return "diverged", None
                pos = p.getBasePositionAndOrientation(body, physicsClientId=c)[0]
                quiet = quiet + 1 if speed <= settle["rest_speed"] else 0
                if quiet >= self.rest_checks:
                    return "at_rest", self._end_state()
                if self._early_failure(pos, scene["release"]["early_failure"]["target"]):
                    return "failed", None
                if steps * self.dt >= settle["max_time"]:
                    return "timeout", None
        finally:
            p.resetBasePositionAndOrientation(body, [0, 0, 100], [0, 0, 0, 1], physicsClientId=c)

    def _end_state(self) -> dict:
        c, body = self.client, self.body
        tol = self.scene["predicates"]["thresholds"]["contact_tolerance"]
        names = {bid: name for name, bid in self.ids.items()}
        normals: dict[str, float] = {}
        for pt in p.getContactPoints(bodyA=body, physicsClientId=c):
            if pt[8] <= tol and pt[2] in names:
                normals[names[pt[2]]] = max(normals.get(names[pt[2]], -2.0), pt[7][2])
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
        bottom = pos[2] - 10.0
        hit = p.rayTestBatch([pos], [(pos[0], pos[1], bottom)], physicsClientId=c)[0]
        for _ in range(8):            # past the object itself (a hollow one), as the block says
            if hit[0] != body or hit[3][2] - 1e-6 <= bottom:
                break
            hit = p.rayTestBatch([(pos[0], pos[1], hit[3][2] - 1e-6)], [(pos[0], pos[1], bottom)],
                                 physicsClientId=c)[0]
        support = None
        if hit[0] in names and hit[0] != body:
            name = names[hit[0]]
            support = (name, 0.0 if name in normals else max(0.0, pos[2] - self.radius - hit[3][2]))
        moved = {name: math.dist(p.getBasePositionAndOrientation(bid, physicsClientId=c)[0], start)
                 for (bid, start, _), name in ((f, names[f[0]]) for f in self.free)}
        return {"position": pos, "orientation": orn, "normals": normals, "support": support,
                "moved": moved}


def tilt(orientation, symmetry: str) -> float:
    r = p.getMatrixFromQuaternion(orientation)       # row-major 3x3
    row = (r[6], r[7], r[8])
    cos = max(abs(v) for v in row) if symmetry == "cube" else \
        row[2] if symmetry == "none" else abs(row[2])
    return math.acos(max(-1.0, min(1.0, cos)))


def holds(atom: str, end: dict, scene: dict, kinds: dict[str, str]) -> bool:
    """Whether an atom of the block's ``success`` holds in an end state at rest."""
    match = ATOM.match(atom)
    if not match:
        raise ValueError(f"not an atom: {atom!r}")
    name, args = match.group(1), match.group(2).split(",")
    th = scene["predicates"]["thresholds"]
    if name == "touching":
        return args[1] in end["normals"]
    if name == "on":
        return (kinds.get(args[1]) != "floor" and args[1] in end["normals"]
                and fact(end["normals"][args[1]]) >= fact(th["support_normal"]))
    if name == "on_floor":
        return any(kinds[b] == "floor" for b in end["normals"])
    if name == "above":
        s = end["support"]
        return s is not None and s[0] == args[1] and kinds[s[0]] != "floor" and fact(s[1]) > 0
    if name == "inside":
        cavity = next(b["cavity"] for b in scene["bodies"] if b["name"] == args[1])
        return all(fact(lo) <= fact(v) <= fact(hi) for v, (lo, hi) in zip(end["position"], cavity))
    if name == "at_rest":
        return True                       # the release ended by the rest rule
    if name == "stays":
        return args[0] in end["moved"] and fact(end["moved"][args[0]]) <= fact(th["stay_tolerance"])
    if name in ("upright", "lying"):
        t = fact(tilt(end["orientation"], scene["object"]["symmetry"]))
        tol = fact(th["upright_tolerance"])
        return t <= tol if name == "upright" else t >= fact(th["right_angle"]) - tol
    if name == "held":
        return False
    raise ValueError(f"no definition of {name!r} in the scene block")


def _label(world: World, scene: dict, state) -> int:
    success = scene["success"]
    status, end = world.release(state)
    ok = (status == "at_rest"
          and all(holds(a, end, scene, world.kinds) for a in success["required"])
          and not any(holds(a, end, scene, world.kinds) for a in success["forbidden"]))
    return 1 if ok else -1


def labels(scene: dict, size: str, states, extents=None, run_dir=None) -> list[int]:
    """+1 / -1 per releasing state, decided from the block alone (``extents``: each
    release's own size, a world of that size per release; ``run_dir``: where a mesh
    object's files are)."""
    run_dir = None if run_dir is None else Path(run_dir)
    if extents is not None:
        out = []
        for state, extent in zip(states, extents):
            world = World(scene, "middle", float(extent), run_dir)
            try:
                out.append(_label(world, scene, state))
            finally:
                world.close()
        return out
    world = World(scene, size, run_dir=run_dir)
    try:
        return [_label(world, scene, state) for state in states]
    finally:
        world.close()
