"""The blocks of the diagram (Figs. 3.1, 4.1, 6.2), one module per kind: the ground floor of satexp.

Every plant, actuator and tracking law is ONE module here, named
``plant_<name>``, ``actuator_<name>`` or ``law_<name>``, that holds

* its parameters: a plant's dataclass (``TABLE``) with ``validate()``; an
  actuator's or law's ``FIELDS`` of the shared ``actuator`` / ``controller``
  table, and ``validate(table, key, ...)``;
* its metadata: ``NAME``, the C enumerator ``C_ENUM`` and its value
  ``C_VALUE``, the sizes (a plant's ``NJ/NX/NU/NFAST``, an actuator's
  ``NSTATE``, a law's ``NSTATE_PER_JOINT``), the models offered or needed,
  the state labels with units (``LABELS``) and the signals it adds
  (``SIGNALS``);
* its reference ops (the numpy engine's twin of its C ops table).

The registry below finds the modules by name; nothing else lists the kinds.
:mod:`satexp.core.params` builds ``Params`` from it, the reference engine
looks its ops up in it, and :mod:`satexp.engines.cbinding` checks it against
the C core once, at import (enumerators, sizes, state counts, signals).
"""

from __future__ import annotations

import importlib
import pkgutil
from types import ModuleType
from typing import Any

__all__ = ["ACTUATORS", "LAWS", "PLANTS", "SENSORS", "field_owners", "unused_fields"]


def _discover(prefix: str) -> dict[str, ModuleType]:
    """Every ``<prefix><name>`` module of this package, in the order of its C enumerator."""
    mods = [importlib.import_module(f"{__name__}.{m.name}") for m in pkgutil.iter_modules(__path__)
            if m.name.startswith(prefix)]
    mods.sort(key=lambda m: int(m.C_VALUE))
    return {str(m.NAME): m for m in mods}


PLANTS: dict[str, ModuleType] = _discover("plant_")
"""Plant kind -> its module (``TABLE``, sizes, ops)."""
ACTUATORS: dict[str, ModuleType] = _discover("actuator_")
"""Actuator kind -> its module."""
LAWS: dict[str, ModuleType] = _discover("law_")
"""Tracking law -> its module."""
SENSORS: dict[str, ModuleType] = _discover("sensor_")
"""Sensor (measurement-noise) kind -> its module (``none``, ``white``, ``bandlimited``; issue 15 item 4)."""


def field_owners() -> dict[str, tuple[str, str]]:
    """Params path -> (block, kind) of every field that belongs to one kind.

    A plant owns its whole table (``"twolink.m1"`` -> ``("plant", "twolink")``);
    an actuator kind or a law owns the ``FIELDS`` it adds to the shared table
    (``"actuator.backlash"`` -> ``("actuator", "backlash")``).
    """
    import dataclasses

    out: dict[str, tuple[str, str]] = {}
    for name, m in PLANTS.items():
        for f in dataclasses.fields(m.TABLE):
            out[f"{name}.{f.name}"] = ("plant", name)
    for name, m in ACTUATORS.items():
        for fl in m.FIELDS:
            out[f"actuator.{fl.name}"] = ("actuator", name)
    for name, m in LAWS.items():
        for fl in m.FIELDS:
            out[f"controller.{fl.name}"] = ("law", name)
    for name, m in SENSORS.items():
        for fl in m.FIELDS:
            out[f"sensor.{fl.name}"] = ("sensor", name)
    return out


def unused_fields(p: Any) -> set[str]:
    """The Params paths a case does not use: the fields of every kind it does not run.

    Parameters
    ----------
    p : Params

    Returns
    -------
    set of str
        E.g. every ``twolink.*`` and ``actuator.backlash`` for a pendulum case with saturation.
    """
    live = {("plant", p.plant), ("actuator", p.actuator.kind), ("law", p.controller.law),
            ("sensor", getattr(getattr(p, "sensor", None), "kind", "none"))}
    live |= {("plant", u) for u in getattr(PLANTS[p.plant].TABLE, "USES", ())}
    return {path for path, owner in field_owners().items() if owner not in live}
