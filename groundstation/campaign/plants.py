"""The one seam through which a campaign flight gets its plant: :func:`plant_for`.

A campaign's plant parameters are the 3D plant's physical parameters
(:class:`groundstation.hil.plant3d.PlantParameters`: ``payload_kg``, ``flap_amplitude_rad``,
``pronation_amplitude_rad``, ``omega_nominal_rads``, ``wing_aero_scale``,
``tail_aero_scale``, the servo, fold and motor time constants and rate limits), which are
inputs of its compiled tick: a sweep point sets them (:meth:`Plant3D.set_parameters`) and
costs no compile. So a flight that names plant parameters flies on the 3D plant, a launch
with the lateral states at rest included, and so does every flight of a sweep with a
``plant.`` axis (its nominal point too: the points differ by their values only). A flight
that names none flies on the plant its reference is flown on everywhere else
(:func:`groundstation.hil.flight.plant_for`: the longitudinal plant for a launch, the 3D one
for a turn), so a campaign without plant axes reproduces ``b2gs hil`` flight for flight.

Plants are kept per worker thread (each holds its state; building one is the slow part).
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Iterable, Mapping

from groundstation.errors import InputError
from groundstation.hil.model import planning_model
from groundstation.hil.plant import Plant
from groundstation.hil.plant3d import PARAMETERS, Plant3D, PlantParameters, planning_model_3d
from groundstation.hil.reference import Reference

_local = threading.local()


def known_names() -> list[str]:
    return list(PARAMETERS)


def parameters(values: Mapping[str, float], nominal: PlantParameters) -> PlantParameters:
    """``nominal`` with ``values`` (InputError naming an unknown name or a bad value)."""
    unknown = sorted(set(values) - set(PARAMETERS))
    if unknown:
        raise InputError(
            f"plant parameter {unknown[0]} does not exist (the plant has: {', '.join(PARAMETERS)})"
        )
    try:
        return dataclasses.replace(nominal, **values)
    except ValueError as exc:
        raise InputError(str(exc)) from exc


def check(points: Iterable[Mapping[str, float]]) -> None:
    """Every point's plant parameters make a plant (before any flight)."""
    nominal = PlantParameters()
    for values in points:
        parameters(values, nominal)


def _plants() -> dict[tuple[str, str], Plant | Plant3D]:
    cache: dict[tuple[str, str], Plant | Plant3D] | None = getattr(_local, "plants", None)
    if cache is None:
        cache = _local.plants = {}
    return cache


def plant_for(ref: Reference, values: Mapping[str, float], integrator: str = "auto"
              ) -> Plant | Plant3D:  # fmt: skip
    """The plant to fly ``ref`` with these plant parameter values (see the module)."""
    cache = _plants()
    lateral = ref.lateral or bool(values)
    key = ("3d" if lateral else "longitudinal", integrator)
    plant = cache.get(key)
    if plant is None:
        if lateral:
            plant = Plant3D(planning_model_3d(), integrator=integrator)
        else:
            plant = Plant(planning_model(), integrator=integrator)
        cache[key] = plant
    if isinstance(plant, Plant3D):
        plant.set_parameters(parameters(values, plant.model.nominal))
    return plant
