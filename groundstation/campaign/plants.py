"""The one seam through which a campaign flight gets its plant: :func:`plant_for`.

A plant parameter is named ``SECTION.FIELD``: a section of the planner's B2 parameters
(``body.mass_kg``, ``aero.lift_scale``, ...; :mod:`groundstation.planning.params`, validated
there), or the actuators the plant adds, ``servo.rate_max_rads`` / ``servo.tau_pos_s`` /
``servo.tau_vel_s`` and ``motor.tau_s`` / ``motor.deadband`` (:mod:`groundstation.hil.servo`).

Today a plant is built and compiled for each distinct set of values (the compiled tick is
cached on disk by its generated C, so a set costs its compile once per machine, ~2 s) and kept
per worker thread. The plant with physical parameters as inputs of the compiled function
(a sweep point then costs no compile) replaces the body of :func:`plant_for` and nothing else.
"""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict
from collections.abc import Iterable, Mapping

from groundstation.errors import InputError, ParameterError
from groundstation.hil.model import planning_model
from groundstation.hil.plant import Plant
from groundstation.hil.servo import MotorParams, ServoParams
from groundstation.planning.params import B2Params, load_params

_ACTUATORS: dict[str, type] = {"servo": ServoParams, "motor": MotorParams}
#: plants kept per thread (each holds its compiled tick and its own state)
KEEP = 8
_local = threading.local()


def known_names() -> list[str]:
    names = [f"{s}.{f.name}" for s, cls in _ACTUATORS.items() for f in dataclasses.fields(cls)]
    for sec in dataclasses.fields(B2Params):
        cls = type(getattr(B2Params(), sec.name))
        names += [f"{sec.name}.{f.name}" for f in dataclasses.fields(cls)]
    return sorted(names)


def _split(values: Mapping[str, float]) -> tuple[dict[str, dict[str, float]], dict[str, object]]:
    planner: dict[str, dict[str, float]] = {}
    actuators: dict[str, dict[str, float]] = {}
    for name, value in values.items():
        section, dot, field = name.partition(".")
        if not dot or not field:
            raise InputError(f"plant parameter {name!r}: write SECTION.FIELD (body.mass_kg)")
        target = actuators if section in _ACTUATORS else planner
        target.setdefault(section, {})[field] = value
    built: dict[str, object] = {}
    for section, fields in actuators.items():
        cls = _ACTUATORS[section]
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(fields) - known)
        if unknown:
            raise InputError(
                f"plant parameter {section}.{unknown[0]} does not exist "
                f"({section} has {', '.join(sorted(known))})"
            )
        try:
            built[section] = cls(**fields)
        except ValueError as exc:
            raise InputError(f"plant parameter {section}: {exc}") from exc
    return planner, built


def check(points: Iterable[Mapping[str, float]]) -> None:
    """Refuse unknown names and nonsensical values (InputError naming them), before any
    flight: every point's parameters must make a plant."""
    for values in points:
        planner, _ = _split(values)
        try:
            load_params(overrides=planner)
        except ParameterError as exc:
            raise InputError(f"plant parameters: {exc}") from exc


def plant_for(values: Mapping[str, float], integrator: str = "auto") -> Plant:
    """The plant with these parameter values (the others at their defaults), one per thread
    and set of values (the least recently used beyond :data:`KEEP` dropped)."""
    cache: OrderedDict[tuple[object, ...], Plant] | None = getattr(_local, "plants", None)
    if cache is None:
        cache = _local.plants = OrderedDict()
    key = (integrator, *sorted(values.items()))
    plant = cache.get(key)
    if plant is None:
        planner, actuators = _split(values)
        model = planning_model(load_params(overrides=planner) if planner else None)
        plant = Plant(
            model,
            servo=actuators.get("servo"),  # type: ignore[arg-type]
            motor=actuators.get("motor"),  # type: ignore[arg-type]
            integrator=integrator,
        )
        cache[key] = plant
        while len(cache) > KEEP:
            cache.popitem(last=False)
    cache.move_to_end(key)
    return plant
