"""Read an ``uncertainty:`` block (domain default or an experiment's own)."""
from __future__ import annotations

from sbaes.errors import SbaesValueError
from sbaes.io.fields import Fields
from sbaes.model.uncertainty import QUANTITIES, Uncertainty


def read_uncertainty(f: Fields, key: str, base: Uncertainty | None = None) -> Uncertainty:
    """The mapping at ``key``: each quantity ``h`` (meaning [-h, h]) or ``[lo, hi]``.

    Quantities the mapping leaves out keep ``base``'s interval (none: [0, 0])."""
    block = f.mapping(key)
    ranges = {}
    for name in block:
        if name not in QUANTITIES:
            raise f.error(f"{key}.{name}", f"unknown quantity; expected one of {', '.join(QUANTITIES)}")
        value = f.raw(f"{key}.{name}")
        if isinstance(value, list):
            ranges[name] = f.interval(f"{key}.{name}")
        else:
            half = f.number(f"{key}.{name}", minimum=0.0)
            ranges[name] = (-half, half)
    values = {name: getattr(base, name) for name in QUANTITIES} if base is not None else {}
    values.update(ranges)
    try:
        return Uncertainty(**values)
    except SbaesValueError as exc:
        raise f.error(key, str(exc)) from None


def experiment_uncertainty(f: Fields, default: Uncertainty | None) -> Uncertainty | None:
    """An experiment's ``uncertainty:``: absent or ``none`` (nominal physics), ``default``
    (the domain's), or a mapping that overrides the domain's default quantity by quantity."""
    raw = f.raw("uncertainty", None)
    if raw is None or raw == "none":
        return None
    if raw == "default" or isinstance(raw, dict):
        if default is None and raw == "default":
            raise f.error("uncertainty", "the domain defines no default 'uncertainty' section")
        model = default if raw == "default" else read_uncertainty(f, "uncertainty", default)
        return None if model.is_nominal else model
    raise f.error("uncertainty", f"expected 'none', 'default' or a mapping of quantities, got {raw!r}")
