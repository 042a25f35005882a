"""The batched simulation engine: many independent releases in one pybullet world.

One world holds ``cells`` copies of the experiment's static bodies, all at the
same place and kept apart by collision filter groups: the object of cell ``c``
collides only with the bodies of cell ``c`` and the shared floor.  Every cell is
therefore bit-for-bit the same scene, so a release ends the same whichever
cell it runs in and whatever ran there before (``tests/test_engine.py``).

A cell is freed as soon as its object is at rest, has plainly failed (fallen
past the target, or come down beside a container) or timed out, and the next
release is spawned into it at once.  The fall from the releasing state to just
above the highest body beneath it is computed ahead, with the integrator's own
semi-implicit Euler steps, and simulated from there.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from sbaes.model.world import Geometry, World
from sbaes.model.world import Physics as WorldPhysics
from sbaes.sim._bullet import pybullet as bullet
from sbaes.sim.physics import Physics, quaternion, tilt
from sbaes.sim.settle import WINDOW_PARTS
from sbaes.sim.state import BodyState, Contact, SimState

FLOOR_GROUP = 1 << 30
MAX_CELLS = 30
FALL_MARGIN = 0.005        # m: simulate the fall from this far above the highest body below
DIVERGED_SPEED = 50.0      # m/s: a released object this fast has left physics behind
PARK_HEIGHT = 100.0        # m: an idle cell's object waits this high (plus the cell index)

STATUS = ("ok", "timeout", "diverged", "skipped", "overlap")


@dataclass(frozen=True, slots=True)
class EngineSettings:
    cells: int = 8                          # more share one broadphase: slower per release
    time_step: float | None = None          # default: the world's step for the object's size
    solver_iterations: int | None = None    # default: the world's
    check_interval: float = 0.01            # s between rest and failure checks (5 per rest window)
    free_fall: bool = True
    skip_misses: bool = True                # releases that fall past every body: no simulation

    def __post_init__(self) -> None:
        if not 1 <= self.cells <= MAX_CELLS:
            raise ValueError(f"cells must be in [1, {MAX_CELLS}], got {self.cells}")


def time_step_for(physics: WorldPhysics, geometry: Geometry, settings: EngineSettings) -> float:
    """The integration step of a release of an object of this size."""
    return settings.time_step or physics.time_step(geometry)


def check_steps_for(settings: EngineSettings, time_step: float) -> int:
    """Steps between two rest and failure checks."""
    return max(1, round(settings.check_interval / time_step))


def rest_checks_for(physics: WorldPhysics, check_steps: int, time_step: float) -> int:
    """Consecutive quiet checks that make the rest window."""
    return max(WINDOW_PARTS, round(physics.rest_window / (check_steps * time_step)))


@dataclass(slots=True)
class BatchResult:
    """Per release: final pose (x y z qx qy qz qw), settle time, status, end state."""

    final: np.ndarray
    settle_time: np.ndarray
    status: list[str]
    end_states: list[SimState | None]


@dataclass(slots=True)
class _Slot:
    index: int = -1
    body: int = -1
    group: int = 0
    start_step: int = 0         # world step at which this release began (free fall included)
    speeds: deque = field(default_factory=deque)
    quiet: int = 0              # consecutive checks at or below the rest speed


class BatchEngine:
    """Simulates releases of one object at one size in a shared world."""

    def __init__(self, world: World, scene: tuple[str, ...], object_name: str,
                 size: str | float, settings: EngineSettings = EngineSettings(),
                 *, max_time: float | None = None, target: str | None = None,
                 clutter: tuple = ()) -> None:
        self.world = world
        self.spec = world.objects[object_name]
        self.geometry: Geometry = world.geometry(object_name, size)
        phys = world.physics
        self.settings = settings
        self.time_step = time_step_for(phys, self.geometry, settings)
        self.max_time = max_time or phys.max_time
        self.physics = Physics(self.time_step, settings.solver_iterations or phys.solver_iterations,
                               phys.gravity)
        self.gravity_z = phys.gravity[2]
        self.check_steps = check_steps_for(settings, self.time_step)
        self.window_checks = rest_checks_for(phys, self.check_steps, self.time_step)
        self.radius = self.geometry.half_diagonal
        self.target = target
        self._build(scene, clutter)

    # -- the world ----------------------------------------------------------------
    def _build(self, scene: tuple[str, ...], clutter: tuple) -> None:
        ph, world = self.physics, self.world
        self.floor = ph.add_plane(world.floor)
        ph.filter_collisions(self.floor, FLOOR_GROUP, 0x7FFFFFFF)
        self.names = {self.floor: "floor"}
        self.static_boxes: list[tuple[str, np.ndarray, np.ndarray]] = []  # name, aabb lo, hi
        self.cavities = {}
        self.slots: list[_Slot] = []
        self.cell_bodies: list[list[int]] = []
        self.cell_clutter: list[list[tuple[str, int, tuple, tuple]]] = []
        for c in range(self.settings.cells):
            group = 1 << c
            self.cell_bodies.append([])
            self.cell_clutter.append([])
            for name in scene:
                if name in world.surfaces:
                    s = world.surfaces[name]
                    body = ph.add_box(s.half_extents, s.body_position, quaternion(s.tilt_rpy),
                                      material=s.material)
                else:
                    body = ph.add_compound(world.containers[name].parts(),
                                           material=world.containers[name].material)
                    self.cavities[name] = world.containers[name].cavity
                ph.filter_collisions(body, group, group)
                self.names[body] = name
                self.cell_bodies[c].append(body)
                if c == 0:
                    lo, hi = ph.aabb(body)
                    self.static_boxes.append((name, np.asarray(lo), np.asarray(hi)))
            for item in clutter:
                other = world.objects[item.object]
                position, rpy = world.clutter_pose(item)
                orn = quaternion(rpy)
                body = ph.add_object(other.geometry, position, orn, mass=other.mass(),
                                     material=other.material,
                                     margin=world.physics.collision_margin)
                ph.filter_collisions(body, group, group | FLOOR_GROUP)
                self.names[body] = item.name
                self.cell_bodies[c].append(body)
                self.cell_clutter[c].append((item.name, body, position, orn))
                if c == 0:
                    lo, hi = ph.aabb(body)
                    self.static_boxes.append((item.name, np.asarray(lo), np.asarray(hi)))
            obj = ph.add_object(self.geometry, (0, 0, PARK_HEIGHT + c), (0, 0, 0, 1),
                                mass=self.spec.mass(self.geometry), material=self.spec.material,
                                margin=world.physics.collision_margin)
            ph.filter_collisions(obj, group, group | FLOOR_GROUP)
            self.names[obj] = self.spec.name
            self.slots.append(_Slot(body=obj, group=group))
        self.kinds = {"floor": "floor", self.spec.name: "object"}
        for name in scene:
            self.kinds[name] = "container" if name in world.containers else "surface"
        for item in clutter:
            self.kinds[item.name] = "obstacle"
        self._target_floor = self._target_low()
        self._container = self.target in self.cavities
        self._rest_speed = world.physics.rest_speed

    def _target_low(self) -> float:
        """Height below which the object's centre has plainly fallen past the target."""
        if self.target in self.cavities:
            return self.cavities[self.target][2][0] - self.radius
        boxes = [lo[2] for name, lo, _ in self.static_boxes if name == self.target] or \
                [lo[2] for _, lo, _ in self.static_boxes] or [0.0]
        return min(boxes) - self.radius

    def scene_state(self) -> SimState:
        """A state carrying the scene's kinds and cavities (for the static facts)."""
        bodies = tuple(BodyState(n, k, (0, 0, 0), (0, 0, 0, 1), ((0, 0, 0), (0, 0, 0)))
                       for n, k in self.kinds.items())
        return SimState(0.0, self.spec.name, bodies, (), None, 0.0, cavities=dict(self.cavities))

    # -- planning a release -------------------------------------------------------
    def _ground(self, xy: np.ndarray) -> np.ndarray:
        """Highest static top under each release's bounding disk (the floor: 0)."""
        ground = np.zeros(len(xy))
        for _, lo, hi in self.static_boxes:
            dx = np.maximum(np.maximum(lo[0] - xy[:, 0], xy[:, 0] - hi[0]), 0.0)
            dy = np.maximum(np.maximum(lo[1] - xy[:, 1], xy[:, 1] - hi[1]), 0.0)
            over = dx * dx + dy * dy < self.radius * self.radius
            ground = np.where(over, np.maximum(ground, hi[2]), ground)
        return ground

    def _free_fall(self, z0: np.ndarray, ground: np.ndarray):
        """Steps of unobstructed fall, and the height and speed after them.

        The loop repeats Bullet's update (v += g dt; z += v dt) in the same
        float64 operations, so the hand-over is the state Bullet would reach."""
        dt, g = self.time_step, self.gravity_z
        z, v = z0.copy(), np.zeros_like(z0)
        steps = np.zeros(len(z0), dtype=np.int64)
        stop = ground + self.radius + FALL_MARGIN
        active = z > stop
        while active.any():
            v_next = v + g * dt
            z_next = z + v_next * dt
            go = active & (z_next > stop)
            z = np.where(go, z_next, z)
            v = np.where(go, v_next, v)
            steps += go
            active = go
        return steps, z, v

    # -- running ------------------------------------------------------------------
    def run(self, states: np.ndarray) -> BatchResult:
        """Simulate each releasing state (rows x y z roll pitch yaw) to its end."""
        states = np.asarray(states, dtype=np.float64)
        n = len(states)
        final = np.zeros((n, 7))
        settle_time = np.zeros(n)
        status = ["ok"] * n
        end_states: list[SimState | None] = [None] * n
        ground = self._ground(states[:, :2])
        if self.settings.free_fall:
            steps, z_start, v_start = self._free_fall(states[:, 2], ground)
        else:
            steps, z_start, v_start = np.zeros(n, np.int64), states[:, 2].copy(), np.zeros(n)
        queue = deque()
        for i in range(n):
            if self.settings.skip_misses and ground[i] == 0.0:
                status[i] = "skipped"
                final[i, :3] = (states[i, 0], states[i, 1], self.geometry.half_extents[2])
                final[i, 3:] = (0, 0, 0, 1)
                continue
            queue.append(i)
        ph = self.physics
        free = list(range(len(self.slots)))
        busy: list[int] = []

        def spawn(cell: int) -> bool:
            while queue:
                i = queue.popleft()
                slot = self.slots[cell]
                x, y = states[i, 0], states[i, 1]
                orn = quaternion(states[i, 3:6])
                for _, body, position, rest in self.cell_clutter[cell]:
                    ph.reset_pose(body, position, rest)   # knocked over by the last release
                ph.reset_pose(slot.body, (x, y, states[i, 2]), orn)
                if any(ph.overlaps(slot.body, b) for b in self.cell_bodies[cell]):
                    status[i] = "overlap"
                    final[i] = (x, y, states[i, 2], *orn)
                    continue
                ph.reset_pose(slot.body, (x, y, z_start[i]), orn, (0.0, 0.0, v_start[i]))
                slot.index = i
                slot.start_step = ph.steps - int(steps[i])
                slot.speeds = deque(maxlen=self.window_checks)
                slot.quiet = 0
                return True
            return False

        for cell in list(free):
            if spawn(cell):
                free.remove(cell)
                busy.append(cell)
        while busy:
            ph.step(self.check_steps)
            still = []
            for cell in busy:
                slot = self.slots[cell]
                outcome = self._check(slot)
                if outcome is None:
                    still.append(cell)
                    continue
                i = slot.index
                status[i] = outcome
                pos, orn = ph.pose(slot.body) if outcome != "diverged" else ((np.nan,) * 3, (np.nan,) * 4)
                final[i] = (*pos, *orn)
                settle_time[i] = (ph.steps - slot.start_step) * self.time_step
                if outcome != "diverged":
                    end_states[i] = self._end_state(slot)
                ph.reset_pose(slot.body, (0, 0, PARK_HEIGHT + cell), (0, 0, 0, 1))
                if spawn(cell):
                    still.append(cell)
            busy = still
        return BatchResult(final, settle_time, status, end_states)

    def _check(self, slot: _Slot) -> str | None:
        # The hot loop: pybullet is called directly to spare the wrapper's checks.
        client = self.physics.client
        lin, ang = bullet.getBaseVelocity(slot.body, physicsClientId=client)
        speed = math.hypot(*lin) + math.hypot(*ang) * self.radius
        if not speed <= DIVERGED_SPEED:     # also catches NaN
            return "diverged"
        pos = bullet.getBasePositionAndOrientation(slot.body, physicsClientId=client)[0]
        slot.speeds.append(speed)
        slot.quiet = slot.quiet + 1 if speed <= self._rest_speed else 0
        if slot.quiet >= self.window_checks:
            return "ok"
        if pos[2] < self._target_floor or (self._container and self._beside_container(pos)):
            return "ok"            # plainly failed; the check sees it still moving
        if (self.physics.steps - slot.start_step) * self.time_step >= self.max_time:
            return "timeout"
        return None

    def _beside_container(self, pos) -> bool:
        if self.target not in self.cavities:
            return False
        (x1, x2), (y1, y2), (_, rim) = self.cavities[self.target]
        r = self.radius
        return pos[2] < rim and not (x1 - r <= pos[0] <= x2 + r and y1 - r <= pos[1] <= y2 + r)

    def _end_state(self, slot: _Slot) -> SimState:
        ph = self.physics
        pos, orn = ph.pose(slot.body)
        tol = self.world.physics.contact_tolerance
        best: dict[str, tuple[float, float]] = {}
        for other, normal, distance in ph.contacts(slot.body):
            if distance > tol or other not in self.names:
                continue
            name = self.names[other]
            nz, d = best.get(name, (-2.0, math.inf))
            best[name] = (max(nz, normal[2]), min(d, distance))
        contacts = tuple(Contact(name, nz, d) for name, (nz, d) in sorted(best.items()))
        support = None
        hit = ph.ray_down(pos, mask=slot.group | FLOOR_GROUP)
        if hit is not None and hit[0] in self.names and hit[0] != slot.body:
            name = self.names[hit[0]]
            gap = 0.0 if name in best else max(0.0, pos[2] - self.radius - hit[1])
            support = (name, gap)
        speeds = list(slot.speeds)
        part = max(1, len(speeds) // WINDOW_PARTS)
        window = tuple(max(speeds[k:k + part]) for k in range(0, len(speeds), part))[:WINDOW_PARTS] \
            if speeds else ()
        body = BodyState(self.spec.name, "object", tuple(pos), tuple(orn), ((0, 0, 0), (0, 0, 0)))
        cell = self.slots.index(slot)
        moved = tuple((name, float(np.linalg.norm(np.subtract(ph.pose(b)[0], start))))
                      for name, b, start, _ in self.cell_clutter[cell])
        return SimState(time=(ph.steps - slot.start_step) * self.time_step, object=self.spec.name,
                        bodies=(body,),
                        contacts=contacts, support=support, tilt=tilt(orn, self.spec.symmetry),
                        window_speeds=window, displacements=moved)

    def close(self) -> None:
        self.physics.close()

    def __enter__(self) -> "BatchEngine":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
