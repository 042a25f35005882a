"""MJCF text of a scene block at one size: a dispatch on body kind, explicit contact pairs.

Every geom has ``contype = conaffinity = 0``: MuJoCo's own collision filter and
material mixing are off, and only the ``<pair>`` elements written here collide,
each with Bullet's combined friction (``sbaes.witness.mapping``).  Names in the
text are the block's identifiers (checked by ``sbaes.witness.block``) and
``name.k`` for the k-th geom of a body (and for its mesh asset, a mesh object's
convex piece or a URDF body's), which no identifier can spell; every number is a
finite float written by ``repr``, a mesh's vertices included.  Nothing of the user's text reaches
the XML otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

from sbaes.model.world import Geometry
from sbaes.witness.block import Body, SceneSpec
from sbaes.witness.mapping import PairMaterial

PARK_HEIGHT = 50.0          # m: where the object waits before its release
IMPEDANCE = "0.95 0.99 0.0001 0.5 2"   # solimp: stiff from the first 0.1 mm of penetration


def _f(*values: float) -> str:
    return " ".join(repr(float(v)) for v in values)


def _quat(rpy) -> tuple[float, float, float, float]:
    """MuJoCo's (w, x, y, z) of pybullet's extrinsic x-y-z Euler angles."""
    from sbaes.sim.physics import quaternion
    x, y, z, w = quaternion(rpy)
    return (w, x, y, z)


def _shape(geometry: Geometry) -> str:
    if geometry.shape == "cylinder":
        return f'type="cylinder" size="{_f(geometry.radius, geometry.half_extents[2])}"'
    return f'type="box" size="{_f(*geometry.half_extents)}"'


@dataclass(frozen=True, slots=True)
class Contact:
    """One pair's MuJoCo contact: Bullet's combined material and the calibrated damping."""

    material: PairMaterial
    dampratio: float


def _floor(body: Body) -> tuple[str, list[str]]:
    name = f"{body.name}.0"
    return f'<body name="{body.name}"><geom name="{name}" type="plane" size="0 0 1"/></body>', [name]


def _solid(solid, name: str) -> tuple[str, str]:
    """A URDF collision shape as a geom in its body's frame, and its mesh asset (if any)."""
    at = f'pos="{_f(*solid.position)}" quat="{_f(*_quat(solid.rpy))}"'
    if solid.kind == "mesh":
        return (f'<geom name="{name}" type="mesh" mesh="{name}" {at}/>',
                f'<mesh name="{name}" vertex="{_f(*solid.vertices.ravel())}"/>')
    kind = {"box": "box", "cylinder": "cylinder", "sphere": "sphere"}[solid.kind]
    return f'<geom name="{name}" type="{kind}" size="{_f(*solid.size)}" {at}/>', ""


def _statics(body: Body) -> tuple[str, list[str]]:
    if body.solids:
        return _urdf(body)
    names, geoms = [], []
    for k, part in enumerate(body.parts):
        name = f"{body.name}.{k}"
        names.append(name)
        geoms.append(f'<geom name="{name}" type="box" size="{_f(*part.half_extents)}" '
                     f'pos="{_f(*part.position)}" quat="{_f(*_quat(part.rpy))}"/>')
    return f'<body name="{body.name}">{"".join(geoms)}</body>', names


def _urdf(body: Body) -> tuple[str, list[str], str]:
    names, geoms, assets = [], [], []
    for k, solid in enumerate(body.solids):
        name = f"{body.name}.{k}"
        geom, asset = _solid(solid, name)
        names.append(name)
        geoms.append(geom)
        assets.append(asset)
    return (f'<body name="{body.name}" pos="{_f(*body.position)}" quat="{_f(*_quat(body.rpy))}">'
            f'{"".join(geoms)}</body>'), names, "".join(assets)


def _object(spec: SceneSpec, size: str) -> tuple[str, list[str], str]:
    """The released object parked out of the way: a primitive with the block's mass (and
    MuJoCo's uniform-solid inertia, as Bullet's), or a mesh object's convex pieces scaled
    to the size with the block's mass and moments about the centre of mass (explicit:
    the pieces only collide)."""
    obj, geometry = spec.object, spec.object.sizes[size]
    head = f'<body name="{obj.name}" pos="0 0 {PARK_HEIGHT!r}"><freejoint/>'
    if geometry.shape != "mesh":
        name = f"{obj.name}.0"
        return (f'{head}<geom name="{name}" {_shape(geometry)} mass="{_f(obj.mass[size])}"/>'
                f'</body>'), [name], ""
    names, geoms, assets = [], [], []
    for k, piece in enumerate(obj.pieces):
        name = f"{obj.name}.{k}"
        names.append(name)
        geoms.append(f'<geom name="{name}" type="mesh" mesh="{name}"/>')
        assets.append(f'<mesh name="{name}" vertex="{_f(*(piece * geometry.scale).ravel())}"/>')
    inertial = (f'<inertial pos="0 0 0" mass="{_f(obj.mass[size])}" '
                f'diaginertia="{_f(*obj.inertia[size])}"/>')
    return f'{head}{inertial}{"".join(geoms)}</body>', names, "".join(assets)


def _free(body: Body) -> tuple[str, list[str]]:
    name = f"{body.name}.0"
    return (f'<body name="{body.name}" pos="{_f(*body.position)}" quat="{_f(*_quat(body.rpy))}">'
            f'<freejoint/><geom name="{name}" {_shape(body.geometry)} mass="{_f(body.mass)}"/>'
            f'</body>'), [name]


# One writer per body kind (``sbaes.witness.block.BODY_KINDS`` reads them).
GEOMS = {"floor": _floor, "surface": _statics, "container": _statics, "obstacle": _free}


def _pair(a: str, b: str, contact: Contact, timeconst: float, rolling_scale: float) -> str:
    m = contact.material
    # No margin: a contact pushes only on penetration (the end state's "touching within
    # the tolerance" is measured by distance queries, sbaes.witness.engine).
    return (f'<pair geom1="{a}" geom2="{b}" condim="{m.condim}" '
            f'friction="{_f(*m.friction(rolling_scale))}" '
            f'solref="{_f(timeconst, contact.dampratio)}" solimp="{IMPEDANCE}"/>')



def _option(time_step: float, gravity, impratio: float) -> str:
    return (f'<option timestep="{_f(time_step)}" gravity="{_f(*gravity)}" cone="elliptic" '
            f'impratio="{_f(impratio)}"><flag multiccd="enable"/></option>')


def scene_model(spec: SceneSpec, size: str, contacts: dict[tuple[str, str], Contact], *,
                time_step: float, timeconst: float, impratio: float = 1.0,
                rolling_scale: float = 1.0) -> str:
    """The MJCF of ``spec`` with its object at ``size``; ``contacts`` maps (body, body) of
    every pair that can touch (the object's and the free bodies') to its contact."""
    bodies, geoms, assets = [], {}, []
    for body in spec.bodies:
        text, names, *asset = GEOMS[body.kind](body)
        bodies.append(text)
        geoms[body.name] = names
        assets += asset
    obj = spec.object
    text, names, asset = _object(spec, size)
    bodies.append(text)
    geoms[obj.name] = names
    assets.append(asset)
    pairs = []
    for (a, b), contact in contacts.items():
        for ga in geoms[a]:
            for gb in geoms[b]:
                pairs.append(_pair(ga, gb, contact, timeconst, rolling_scale))
    return (f'<mujoco model="witness">{_option(time_step, spec.gravity, impratio)}'
            f'<default><geom contype="0" conaffinity="0"/></default>'
            f'<asset>{"".join(assets)}</asset>'
            f'<worldbody>{"".join(bodies)}</worldbody><contact>{"".join(pairs)}</contact></mujoco>')


def touching_pairs(spec: SceneSpec) -> list[tuple[str, str]]:
    """Every pair of bodies that may meet: the object with every body, each free body
    with every static body and with every other free body."""
    statics = [b.name for b in spec.bodies if not b.free]
    free = [b.name for b in spec.bodies if b.free]
    out = [(spec.object.name, b.name) for b in spec.bodies]
    out += [(f, s) for f in free for s in statics]
    out += list(combinations(free, 2))
    return out


def drop_model(pair: PairMaterial, geometry: Geometry, mass: float, time_step: float,
               timeconst: float, dampratio: float, gravity, impratio: float = 1.0) -> str:
    """A plane and one free body: the calibration drop (``sbaes.witness.mapping``)."""
    contact = Contact(pair, dampratio)
    return (f'<mujoco model="drop">{_option(time_step, gravity, impratio)}'
            f'<default><geom contype="0" conaffinity="0"/></default><worldbody>'
            f'<geom name="plane" type="plane" size="0 0 1"/>'
            f'<body name="body"><freejoint/><geom name="body.0" {_shape(geometry)} '
            f'mass="{_f(mass)}"/></body></worldbody><contact>'
            f'{_pair("plane", "body.0", contact, timeconst, 1.0)}</contact></mujoco>')
