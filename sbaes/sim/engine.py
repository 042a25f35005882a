"""The batched simulation engine: many independent releases in one pybullet world.

One world holds ``cells`` copies of the experiment's static bodies, all at the
same place and kept apart by collision filter groups: the object of cell ``c``
collides only with the bodies of cell ``c`` and the shared floor.  Every cell is
therefore bit-for-bit the same scene, so a release ends the same whichever
cell it runs in and whatever ran there before (``tests/test_engine.py``).  The
cells are built by ``sbaes.sim.bodies``, as the example's scene is, and each end
state is read by ``sbaes.sim.scene.object_state`` from the contact points of the
last step (``ContactRule.MANIFOLD``).

A cell is freed as soon as its object is at rest, has plainly failed (fallen
past the target, or come down beside a container) or timed out, and the next
release is spawned into it at once.  The fall from the releasing state to just
above the highest body beneath it is computed ahead, with the integrator's own
semi-implicit Euler steps, and simulated from there.

A release may carry a perturbation (``sbaes.model.uncertainty``): a pose
offset, an initial velocity, and the friction and restitution of the target
and of the object and the object's density, set on that cell's bodies just
before the release spawns.  An initial linear velocity is part of the fall
computed ahead (each axis by the same update Bullet makes); a spinning release
is simulated from the gripper on, as Bullet's angular damping and gyroscopic
term are not worth repeating bit for bit.  Without a perturbation nothing of
this runs and the labels are those of the nominal world.

A release may also carry its own size (the object's largest extent, for a run
over the continuous graspable range).  Its geometry, mass and time step are
then those of that size: the releases are run in groups of one time step (the
world's tier for their size), and a cell's object body is replaced by one of
the release's size only when the size differs from the last one the cell ran.
A release keeps the outcome it has in an engine built for its size alone.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from sbaes.errors import SbaesValueError
from sbaes.model.uncertainty import ANGULAR_VELOCITY, LINEAR_VELOCITY, PERTURBATION, POSE_ERROR
from sbaes.model.world import Geometry, World
from sbaes.model.world import Physics as WorldPhysics
from sbaes.sim._bullet import pybullet as bullet
from sbaes.sim.physics import Physics, quaternion
from sbaes.sim.bodies import Cell, add_cell, add_floor, add_object, body_kinds, cavities
from sbaes.sim.clutter import clutter_poses
from sbaes.sim.scene import ContactRule, object_state
from sbaes.sim.settle import WINDOW_PARTS
from sbaes.model.state import BodyState, SimState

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
    # Levers for the slow (cylinder) scenes, each off by default: with all of them at
    # their defaults the engine runs and labels exactly as without them, and they stay
    # out of a run's configuration hash (``identity``).  Measured in
    # docs/studies/labelling-throughput.md; none is reachable from the command line.
    contact_processing_threshold: float | None = None   # m, the released object's
    split_impulse: bool | None = None                   # Bullet's useSplitImpulse
    restitution_velocity_threshold: float | None = None  # m/s, Bullet's (0.2)
    object_margin: float | None = None      # m, the released object's collision margin
    stall_window: float | None = None       # s: at rest once every check of this long a span
    stall_tolerance: float = 0.001          # ... stays within this (m, point displacement)
    tip_angle: float | None = None          # rad: a cylinder leaning more than this has failed
    clutter_sleep: bool = False             # clutter restored asleep; Bullet wakes it on contact
    energy_decision: float | None = None    # a standing cylinder on a level target whose energy
                                            # stays below this share of its tipping barrier: at rest

    def __post_init__(self) -> None:
        if not 1 <= self.cells <= MAX_CELLS:
            raise SbaesValueError(f"The 'cells' parameter of EngineSettings must be an int in "
                                  f"[1, {MAX_CELLS}]. Got {self.cells!r} instead.")

    def identity(self) -> dict:
        """The settings as a run's configuration records them: every lever left at its
        default is left out, so stores labelled before the levers existed keep their hash."""
        default = EngineSettings()
        return {name: getattr(self, name) for name in self.__dataclass_fields__
                if name not in LEVERS or getattr(self, name) != getattr(default, name)}


LEVERS = ("contact_processing_threshold", "split_impulse", "restitution_velocity_threshold",
          "object_margin", "stall_window", "stall_tolerance", "tip_angle", "clutter_sleep",
          "energy_decision")


def _park(cell: int) -> tuple[float, float, float]:
    """Where the object of an idle ``cell`` waits (apart from every other cell's)."""
    return (0, 0, PARK_HEIGHT + cell)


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

    @classmethod
    def empty(cls, n: int) -> "BatchResult":
        return cls(np.zeros((n, 7)), np.zeros(n), ["ok"] * n, [None] * n)


@dataclass(slots=True)
class _Slot:
    """One cell of the engine: its bodies, and the release it runs."""

    cell: Cell
    mass: float                 # nominal mass of the cell's object (of its last release's size)
    index: int = -1             # the running release
    radius: float = 0.0         # ... its half diagonal
    floor: float = 0.0          # ... the height below which its centre has plainly failed
    start_step: int = 0         # ... the world step at which it began (free fall included)
    speeds: deque = field(default_factory=deque)   # ... its speed at each check
    quiet: int = 0              # ... consecutive checks at or below the rest speed
    poses: deque = field(default_factory=deque)    # ... its pose at each check (stall_window only)
    stalled: float | None = None  # ... its largest displacement over the stall window, if it stalled
    decided: bool = False       # ... ended by energy_decision


@dataclass(slots=True)
class _Batch:
    """The releases of one ``_run``, planned before any is simulated."""

    states: np.ndarray              # releasing poses (x y z roll pitch yaw), perturbed
    perturbation: np.ndarray | None
    geometries: list[Geometry]
    radius: np.ndarray              # half diagonals
    mass: list[float]               # nominal masses
    start: np.ndarray               # where the simulation takes over from the fall computed ahead
    velocity: np.ndarray            # ... the linear velocity there
    angular: np.ndarray             # angular velocity at release
    fall_steps: np.ndarray          # steps of the fall computed ahead
    queue: deque                    # releases still to spawn, in order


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
        self._use_time_step(self.time_step)
        self.radius = self.geometry.half_diagonal
        self.mass = self.spec.mass(self.geometry)
        self.target = target
        self._build(scene, clutter)
        self._apply_levers()

    # -- the world ----------------------------------------------------------------
    def _build(self, scene: tuple[str, ...], clutter: tuple) -> None:
        ph, world = self.physics, self.world
        floor = add_floor(ph, world, cells=True)
        poses = [(position, rpy) for _, position, rpy in clutter_poses(world, scene, clutter)]
        # A cell that never runs a release keeps the nominal mass: resetting the materials
        # after a perturbed batch must not leave it a static (massless) body.
        self.slots = [_Slot(add_cell(ph, world, floor, scene, clutter, poses, self.spec,
                                     self.geometry, _park(c), group=1 << c), self.mass)
                      for c in range(self.settings.cells)]
        first = self.slots[0].cell
        # Every cell is at the same place: the first one's boxes stand for all.
        self.static_boxes: list[tuple[str, np.ndarray, np.ndarray]] = []  # name, aabb lo, hi
        for name, body in (*first.statics.items(), *((c.name, c.body) for c in first.clutter)):
            lo, hi = ph.aabb(body)
            self.static_boxes.append((name, np.asarray(lo), np.asarray(hi)))
        self.cavities = cavities(world, scene)
        # The kind facts' order as it always was: floor, object, statics, clutter.
        self.kinds = {"floor": "floor", self.spec.name: "object",
                      **body_kinds(world, scene, clutter, self.spec.name)}
        self._target_floor = self._target_low()
        self._container = self.target in self.cavities
        self._rest_speed = world.physics.rest_speed
        self._tolerance = world.physics.contact_tolerance

    def _apply_levers(self) -> None:
        """Tell Bullet the settings' levers (nothing at all when every one is off)."""
        st, client = self.settings, self.physics.client
        params = {}
        if st.split_impulse is not None:
            params["useSplitImpulse"] = int(st.split_impulse)
        if st.restitution_velocity_threshold is not None:
            params["restitutionVelocityThreshold"] = st.restitution_velocity_threshold
        if params:
            bullet.setPhysicsEngineParameter(physicsClientId=client, **params)
        for slot in self.slots:
            self._object_levers(slot.cell.object)
        self._stall_checks = None if st.stall_window is None else \
            max(2, round(st.stall_window / (self.check_steps * self.time_step)))
        self._cos_tip = None if st.tip_angle is None or self.geometry.shape != "cylinder" \
            else math.cos(st.tip_angle)
        self._decide = None
        body = self.world.body(self.target) if self.target in self.kinds else None
        if st.energy_decision is not None and self.geometry.shape == "cylinder" \
                and self.target not in self.cavities and body is not None and not body.tilted:
            lo, hi = next((lo, hi) for name, lo, hi in self.static_boxes if name == self.target)
            self._decide = (lo, hi)
            self._cos_upright = math.cos(self.world.physics.upright_tolerance)

    def _object_levers(self, body: int) -> None:
        st, kwargs = self.settings, {}
        if st.contact_processing_threshold is not None:
            kwargs["contactProcessingThreshold"] = st.contact_processing_threshold
        if st.object_margin is not None:
            kwargs["collisionMargin"] = st.object_margin
        if kwargs:
            bullet.changeDynamics(body, -1, physicsClientId=self.physics.client, **kwargs)

    def _target_low(self) -> float:
        """Height below which the centre of an object of half diagonal 0 has plainly fallen
        past the target (an object's own: this minus its half diagonal)."""
        if self.target in self.cavities:
            return self.cavities[self.target][2][0]
        boxes = [lo[2] for name, lo, _ in self.static_boxes if name == self.target] or \
                [lo[2] for _, lo, _ in self.static_boxes] or [0.0]
        return min(boxes)

    def _use_time_step(self, time_step: float) -> None:
        """Step at ``time_step``, with the check interval and rest window it implies."""
        phys = self.world.physics
        self.time_step = time_step
        self.physics.set_time_step(time_step)
        self.check_steps = check_steps_for(self.settings, time_step)
        self.window_checks = rest_checks_for(phys, self.check_steps, time_step)
        if getattr(self, "_stall_checks", None) is not None:
            self._stall_checks = max(2, round(self.settings.stall_window / (self.check_steps * time_step)))

    def _replace_object(self, cell: int, geometry: Geometry, mass: float) -> None:
        """Give ``cell`` an object body of another size (parked, like the one it replaces)."""
        bodies = self.slots[cell].cell
        self.physics.remove_object(bodies.object)
        bodies.object = add_object(self.physics, self.world, self.spec, geometry,
                                   _park(cell), bodies.group, mass)
        bodies.geometry = geometry
        self._object_levers(bodies.object)

    def scene_state(self) -> SimState:
        """A state carrying the scene's kinds and cavities (for the static facts)."""
        bodies = tuple(BodyState(n, k, (0, 0, 0), (0, 0, 0, 1), ((0, 0, 0), (0, 0, 0)))
                       for n, k in self.kinds.items())
        return SimState(0.0, self.spec.name, bodies, (), None, 0.0, cavities=dict(self.cavities))

    # -- planning a release -------------------------------------------------------
    def _ground(self, xy: np.ndarray, radius: np.ndarray | float) -> np.ndarray:
        """Highest static top under each release's disk of ``radius`` (the floor: 0)."""
        ground = np.zeros(len(xy))
        for _, lo, hi in self.static_boxes:
            dx = np.maximum(np.maximum(lo[0] - xy[:, 0], xy[:, 0] - hi[0]), 0.0)
            dy = np.maximum(np.maximum(lo[1] - xy[:, 1], xy[:, 1] - hi[1]), 0.0)
            over = dx * dx + dy * dy < radius * radius
            ground = np.where(over, np.maximum(ground, hi[2]), ground)
        return ground

    def _reach(self, z0: np.ndarray, velocity: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """Bounding radius of each release's whole fall to the floor: drifting sideways
        at its initial horizontal speed, the object stays within this of its start."""
        drift = np.hypot(velocity[:, 0], velocity[:, 1])
        if not drift.any():
            return radius.copy()
        g = -self.gravity_z
        vz = velocity[:, 2]
        height = np.maximum(z0 - radius, 0.0)
        # The continuous fall lasts longest; Bullet's semi-implicit steps land sooner.
        t = (vz + np.sqrt(vz * vz + 2.0 * g * height)) / g if g > 0 else np.full(len(z0), self.max_time)
        return radius + drift * np.minimum(t, self.max_time) + 1e-6

    def _free_fall(self, xy0: np.ndarray, z0: np.ndarray, velocity: np.ndarray, ground: np.ndarray,
                   radius: np.ndarray | None = None):
        """Steps of unobstructed fall, and the position and vertical speed after them.

        The loop repeats Bullet's update (v += g dt; p += v dt, the horizontal
        velocity constant as the object has no damping) in the same float64
        operations, so the hand-over is the state Bullet would reach."""
        dt, g = self.time_step, self.gravity_z
        xy, z, v = xy0.copy(), z0.copy(), velocity[:, 2].copy()
        vxy = velocity[:, :2]
        steps = np.zeros(len(z0), dtype=np.int64)
        stop = ground + (self.radius if radius is None else radius) + FALL_MARGIN
        # A fall that outlasts max_time is handed over then, and times out at once: an
        # upward jerk must not keep the loop going (bounded by max_time, as every release).
        limit = math.ceil(self.max_time / dt)
        active = (z > stop) & (steps < limit)
        while active.any():
            v_next = v + g * dt
            z_next = z + v_next * dt
            go = active & (z_next > stop) & (steps < limit)
            z = np.where(go, z_next, z)
            v = np.where(go, v_next, v)
            xy = np.where(go[:, None], xy + vxy * dt, xy)
            steps += go
            active = go
        return steps, xy, z, v

    # -- running ------------------------------------------------------------------
    def run(self, states: np.ndarray, perturbation: np.ndarray | None = None,
            sizes: np.ndarray | None = None) -> BatchResult:
        """Simulate each releasing state (rows x y z roll pitch yaw) to its end.

        ``perturbation``: per release the applied values in ``PERTURBATION`` order
        (pose offset, initial velocity, materials); ``None`` is the nominal world.
        ``sizes``: per release the object's largest extent (m); ``None`` is the
        engine's own size for every release."""
        states = np.asarray(states, dtype=np.float64)
        n = len(states)
        if perturbation is not None:
            perturbation = np.asarray(perturbation, dtype=np.float64)
            if perturbation.shape != (n, len(PERTURBATION)) or not np.isfinite(perturbation).all():
                raise SbaesValueError(f"a perturbation must be a finite ({n}, {len(PERTURBATION)}) "
                                      f"array; got shape {perturbation.shape}")
        if sizes is None:
            return self._run(states, perturbation, [self.geometry] * n)
        sizes = np.asarray(sizes, dtype=np.float64)
        if sizes.shape != (n,) or not np.isfinite(sizes).all() or not (sizes > 0).all():
            raise SbaesValueError(f"sizes must be ({n},) finite largest extents > 0 (m); "
                                  f"got shape {sizes.shape}")
        shape = {float(e): self.world.geometry(self.spec.name, float(e)) for e in np.unique(sizes)}
        geometries = [shape[float(e)] for e in sizes]
        steps = np.array([time_step_for(self.world.physics, g, self.settings) for g in geometries])
        out = BatchResult.empty(n)
        own = self.time_step
        try:
            for dt in sorted(set(steps.tolist())):
                idx = np.flatnonzero(steps == dt)
                self._use_time_step(dt)
                part = self._run(states[idx], None if perturbation is None else perturbation[idx],
                                 [geometries[i] for i in idx])
                out.final[idx], out.settle_time[idx] = part.final, part.settle_time
                for k, i in enumerate(idx):
                    out.status[i], out.end_states[i] = part.status[k], part.end_states[k]
        finally:
            self._use_time_step(own)
        return out

    def _run(self, states: np.ndarray, perturbation: np.ndarray | None,
             geometries: list[Geometry]) -> BatchResult:
        """``run`` for releases of one time step, each of its own geometry.

        Every cell runs one release; at each check the cells whose release ended take
        the next one, until none is left."""
        out = BatchResult.empty(len(states))
        batch = self._plan(states, perturbation, geometries, out)
        busy = [cell for cell in range(len(self.slots)) if self._spawn(cell, batch, out)]
        while busy:
            self.physics.step(self.check_steps)
            still = []
            for cell in busy:
                outcome = self._check(self.slots[cell])
                if outcome is not None:
                    self._finish(cell, outcome, out)
                if outcome is None or self._spawn(cell, batch, out):
                    still.append(cell)
            busy = still
        if perturbation is not None:
            for cell, slot in enumerate(self.slots):
                self._set_materials(cell, None, slot.mass)
        return out

    def _plan(self, states: np.ndarray, perturbation: np.ndarray | None,
              geometries: list[Geometry], out: BatchResult) -> _Batch:
        """Perturb the releases, compute their falls ahead, and queue those to simulate
        (one that falls past every body is ``skipped``, at rest on the floor)."""
        n = len(states)
        same = all(g is self.geometry for g in geometries)
        radius = np.full(n, self.radius) if same else np.array([g.half_diagonal for g in geometries])
        mass = [self.mass if g is self.geometry else self.spec.mass(g) for g in geometries]
        linear = angular = np.zeros((n, 3))
        if perturbation is not None:
            states = states + perturbation[:, POSE_ERROR]
            linear, angular = perturbation[:, LINEAR_VELOCITY], perturbation[:, ANGULAR_VELOCITY]
        ground = self._ground(states[:, :2], self._reach(states[:, 2], linear, radius))
        start = states[:, :3].copy()
        velocity = linear.copy()
        steps = np.zeros(n, np.int64)
        if self.settings.free_fall:
            ahead = ~np.any(angular != 0.0, axis=1)    # a spinning release is simulated throughout
            k, xy, z, vz = self._free_fall(start[ahead, :2], start[ahead, 2], linear[ahead],
                                           ground[ahead], radius[ahead])
            steps[ahead], start[ahead, :2], start[ahead, 2], velocity[ahead, 2] = k, xy, z, vz
        queue = deque()
        for i in range(n):
            if self.settings.skip_misses and ground[i] == 0.0:
                out.status[i] = "skipped"
                out.final[i, :3] = (states[i, 0], states[i, 1], geometries[i].half_extents[2])
                out.final[i, 3:] = (0, 0, 0, 1)
            else:
                queue.append(i)
        return _Batch(states, perturbation, geometries, radius, mass, start, velocity, angular,
                      steps, queue)

    def _spawn(self, cell: int, batch: _Batch, out: BatchResult) -> bool:
        """Start the next queued release in ``cell``; False when none is left.  A release
        that starts inside a body ends at once as ``overlap``, and the next is tried."""
        ph, slot = self.physics, self.slots[cell]
        while batch.queue:
            i = batch.queue.popleft()
            if batch.geometries[i] != slot.cell.geometry:
                self._replace_object(cell, batch.geometries[i], batch.mass[i])
            body = slot.cell.object
            slot.radius, slot.mass = float(batch.radius[i]), batch.mass[i]
            slot.floor = self._target_floor - slot.radius
            state = batch.states[i]
            orn = quaternion(state[3:6])
            for clutter in slot.cell.clutter:    # knocked over by the last release
                ph.reset_pose(clutter.body, clutter.position, clutter.orientation)
                if self.settings.clutter_sleep:
                    bullet.changeDynamics(clutter.body, -1, physicsClientId=ph.client,
                                          activationState=bullet.ACTIVATION_STATE_SLEEP)
            ph.reset_pose(body, (state[0], state[1], state[2]), orn)
            if any(ph.overlaps(body, b) for b in slot.cell.obstacles):
                out.status[i] = "overlap"
                out.final[i] = (state[0], state[1], state[2], *orn)
                continue
            if batch.perturbation is not None:
                self._set_materials(cell, batch.perturbation[i], slot.mass)
            ph.reset_pose(body, tuple(batch.start[i]), orn, tuple(batch.velocity[i]),
                          tuple(batch.angular[i]))
            slot.index = i
            slot.start_step = ph.steps - int(batch.fall_steps[i])
            slot.speeds = deque(maxlen=self.window_checks)
            slot.quiet = 0
            slot.stalled = None
            slot.decided = False
            if self._stall_checks is not None:
                slot.poses = deque(maxlen=self._stall_checks)
            return True
        return False

    def _finish(self, cell: int, outcome: str, out: BatchResult) -> None:
        """Record how the release running in ``cell`` ended, and park its object."""
        ph, slot = self.physics, self.slots[cell]
        i, body = slot.index, slot.cell.object
        out.status[i] = outcome
        pos, orn = ph.pose(body) if outcome != "diverged" else ((np.nan,) * 3, (np.nan,) * 4)
        out.final[i] = (*pos, *orn)
        out.settle_time[i] = (ph.steps - slot.start_step) * self.time_step
        if outcome != "diverged":
            out.end_states[i] = self._end_state(slot)
        ph.reset_pose(body, _park(cell), (0, 0, 0, 1))

    def _set_materials(self, cell: int, values: np.ndarray | None, mass: float) -> None:
        """A release's target and object materials and mass in ``cell`` (None: nominal);
        ``mass`` is the nominal mass of the cell's object."""
        ph, spec, bodies = self.physics, self.spec, self.slots[cell].cell
        target = bodies.statics.get(self.target)
        if values is None:
            if target is not None:
                m = self.world.body(self.target).material
                ph.set_material(target, m.lateral_friction, m.restitution)
            ph.set_material(bodies.object, spec.material.lateral_friction,
                            spec.material.restitution, mass=mass)
            return
        if target is not None:
            ph.set_material(target, float(values[0]), float(values[1]))
        ph.set_material(bodies.object, float(values[2]), float(values[3]),
                        mass=mass * float(values[4]) / spec.density)

    def _check(self, slot: _Slot) -> str | None:
        # The hot loop: pybullet is called directly to spare the wrapper's checks.
        client, body = self.physics.client, slot.cell.object
        lin, ang = bullet.getBaseVelocity(body, physicsClientId=client)
        speed = math.hypot(*lin) + math.hypot(*ang) * slot.radius
        if not speed <= DIVERGED_SPEED:     # also catches NaN
            return "diverged"
        pos, orn = bullet.getBasePositionAndOrientation(body, physicsClientId=client)
        slot.speeds.append(speed)
        slot.quiet = slot.quiet + 1 if speed <= self._rest_speed else 0
        if slot.quiet >= self.window_checks:
            return "ok"
        if pos[2] < slot.floor or (self._container and self._beside_container(pos, slot.radius)):
            return "ok"            # plainly failed; the check sees it still moving
        if self._cos_tip is not None and 1.0 - 2.0 * (orn[0] ** 2 + orn[1] ** 2) < self._cos_tip:
            return "ok"            # leaning past tip_angle: plainly failed, still moving
        if self._stall_checks is not None and self._stalled(slot, pos, orn):
            return "ok"
        if self._decide is not None and self._trapped_upright(slot, pos, orn, lin, ang):
            slot.decided = True
            return "ok"
        if (self.physics.steps - slot.start_step) * self.time_step >= self.max_time:
            return "timeout"
        return None

    def _stalled(self, slot: _Slot, pos, orn) -> bool:
        """Whether every pose of the last stall window stays within stall_tolerance of
        its first one (a rocking body that has stopped making progress)."""
        slot.poses.append((pos, orn))
        if len(slot.poses) < slot.poses.maxlen:
            return False
        p0, q0 = slot.poses[0]
        worst = 0.0
        for p, q in slot.poses:
            dot = min(1.0, abs(q0[0] * q[0] + q0[1] * q[1] + q0[2] * q[2] + q0[3] * q[3]))
            moved = math.dist(p0, p) + 2.0 * math.acos(dot) * slot.radius
            if moved > self.settings.stall_tolerance:
                return False
            worst = max(worst, moved)
        slot.stalled = worst
        return True

    def _trapped_upright(self, slot: _Slot, pos, orn, lin, ang) -> bool:
        """Whether a cylinder standing on the (level) target, touching nothing else and
        leaning less than its tipping angle (about the nearer of its rim and the target's
        edge) and than the upright tolerance, has too little energy left to tip over: it
        can only come to rest standing where it is."""
        (lo, hi), geometry = self._decide, slot.cell.geometry
        r, half = geometry.radius, geometry.half_extents[2]
        # Near an edge it tips about the edge: the pivot is the nearer of its rim and the
        # edge, 2 cm allowed for sliding and for the centre's sway while it rocks.
        edge = min(pos[0] - lo[0], hi[0] - pos[0], pos[1] - lo[1], hi[1] - pos[1]) - 0.02
        if edge <= 0.0:
            return False
        pivot = min(r, edge)
        qx, qy, qz, qw = orn
        axis = (2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
        if axis[2] * math.hypot(pivot, half) < half or axis[2] < self._cos_upright:
            return False                                     # leaning past the tipping angle
        g = -self.gravity_z
        w_axis = sum(a * w for a, w in zip(axis, ang))
        w_perp2 = max(0.0, sum(w * w for w in ang) - w_axis * w_axis)
        energy = 0.5 * sum(v * v for v in lin) + 0.5 * (0.5 * r * r * w_axis * w_axis
                                                          + (3 * r * r + 4 * half * half) / 12 * w_perp2)
        top = hi[2]
        barrier = math.hypot(pivot, half) - half
        if energy + g * (pos[2] - top - half) >= self.settings.energy_decision * g * barrier:
            return False
        points = bullet.getContactPoints(bodyA=slot.cell.object, physicsClientId=self.physics.client)
        target = slot.cell.statics[self.target]
        return bool(points) and all(pt[2] == target for pt in points)

    def _beside_container(self, pos, r: float) -> bool:
        if self.target not in self.cavities:
            return False
        (x1, x2), (y1, y2), (_, rim) = self.cavities[self.target]
        return pos[2] < rim and not (x1 - r <= pos[0] <= x2 + r and y1 - r <= pos[1] <= y2 + r)

    def _end_state(self, slot: _Slot) -> SimState:
        speeds = list(slot.speeds)
        if slot.decided:
            speeds = [0.0] * WINDOW_PARTS     # decided: it can only come to rest where it stands
        elif slot.stalled is not None:
            # A stalled release reports its net speed over the stall window in every part.
            speeds = [slot.stalled / self.settings.stall_window] * WINDOW_PARTS
        part = max(1, len(speeds) // WINDOW_PARTS)
        window = tuple(max(speeds[k:k + part]) for k in range(0, len(speeds), part))[:WINDOW_PARTS] \
            if speeds else ()
        return object_state(self.physics, slot.cell, self.spec, self._tolerance,
                            rule=ContactRule.MANIFOLD,
                            time=(self.physics.steps - slot.start_step) * self.time_step,
                            window_speeds=window)

    def close(self) -> None:
        self.physics.close()

    def __enter__(self) -> "BatchEngine":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
