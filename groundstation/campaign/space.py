"""The sweep: axes of launch conditions and parameters, each point flown ``runs`` times.

An axis is given as a range ``START:STOP:STEP`` (both ends included, ``7:11:0.5`` is nine
values), a list ``7,8,9.5`` or one value. Launch axes (:data:`LAUNCH_AXES`) are ``speed``
(m/s), ``angle`` (deg, added to the plan's launch pitch), ``throw`` (the throw's duration,
s) and ``delay`` (the hold in the hand after the arm command, s); a flight computer parameter
is ``fc.NAME`` and a plant parameter ``plant.NAME`` (:mod:`plants`). Every point of the grid
(the product of the axes, in the order given) is flown with seeds ``seed .. seed + runs - 1``:
the same seeds at every point, so points differ by their inputs and not by their luck.

:class:`FlightSpec` is everything a flight depends on; its :attr:`~FlightSpec.key` (a hash of
all of it, not of the seed alone) is how the table knows a flight is recorded.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from groundstation.errors import InputError
from groundstation.hil.flight import FlightConfig

#: name -> (FlightConfig field, unit, what)
LAUNCH_AXES: dict[str, tuple[str, str, str]] = {
    "speed": ("speed_ms", "m/s", "hand-launch speed"),
    "angle": ("angle_offset_deg", "deg", "launch angle added to the plan's first pitch"),
    "throw": ("throw_duration_s", "s", "duration of the throw"),
    "delay": ("delay_s", "s", "hold in the hand after the arm command"),
}
FC_PREFIX, PLANT_PREFIX = "fc.", "plant."
#: FlightConfig fields that change how a flight is run, not what it does (not in the key)
_NOT_INPUTS = ("b2fc", "reply_timeout_s", "setup_timeout_s")
MAX_AXIS_VALUES = 10_000


def parse_values(text: str, what: str) -> tuple[float, ...]:
    """``START:STOP:STEP`` (ends included), ``A,B,C`` or ``A``; InputError naming ``what``."""
    text = text.strip()
    parts = text.split(":") if ":" in text else text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if not values or (":" in text and len(values) != 3):
        raise InputError(f"{what} {text!r}: give START:STOP:STEP, a list A,B,C or one number")
    if ":" in text:
        return _range(*values, what=what)
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{what} {text!r}: values must be finite")
    if len(set(values)) != len(values):
        raise InputError(f"{what} {text!r}: a value is given twice")
    return values


def _range(start: float, stop: float, step: float, *, what: str) -> tuple[float, ...]:
    if not all(math.isfinite(v) for v in (start, stop, step)):
        raise InputError(f"{what} {start:g}:{stop:g}:{step:g}: values must be finite")
    if step <= 0:
        raise InputError(f"{what} {start:g}:{stop:g}:{step:g}: the step must be > 0")
    if stop < start:
        raise InputError(
            f"{what} {start:g}:{stop:g}:{step:g} is inverted (stop below start): "
            f"write {stop:g}:{start:g}:{step:g}"
        )
    n = math.floor((stop - start) / step + 1e-9) + 1
    if n > MAX_AXIS_VALUES:
        raise InputError(
            f"{what} {start:g}:{stop:g}:{step:g} has {n} values (at most {MAX_AXIS_VALUES})"
        )
    # rounded so 7 + 3 * 0.1 is 7.3, the number the user meant (and the same in every key)
    return tuple(round(start + k * step, 12) for k in range(n))


@dataclass(frozen=True)
class Axis:
    name: str  # "speed", "fc.TRIG_COUNT", "plant.servo_tau_pos_s"
    values: tuple[float, ...]

    @property
    def unit(self) -> str:
        return LAUNCH_AXES[self.name][1] if self.name in LAUNCH_AXES else ""

    @property
    def label(self) -> str:
        return f"{self.name} ({self.unit})" if self.unit else self.name


def parse_axis(name: str, text: str) -> Axis:
    """An axis of the sweep: a launch axis by name, or ``fc.NAME`` / ``plant.NAME``."""
    if name not in LAUNCH_AXES and not name.startswith((FC_PREFIX, PLANT_PREFIX)):
        known = ", ".join(LAUNCH_AXES)
        raise InputError(f"unknown sweep axis {name!r}: use {known}, fc.NAME or plant.NAME")
    if name.startswith((FC_PREFIX, PLANT_PREFIX)) and name.endswith("."):
        raise InputError(f"sweep axis {name!r} names no parameter")
    return Axis(name, parse_values(text, name))


def parse_assignment(text: str, prefix: str) -> Axis:
    """``NAME=SPEC`` of ``--fc`` / ``--plant`` as the axis ``prefix + NAME``."""
    name, sep, spec = text.partition("=")
    if not sep or not name.strip():
        raise InputError(f"{prefix.rstrip('.')} parameter {text!r}: write NAME=VALUES")
    return parse_axis(prefix + name.strip(), spec)


def _canonical(value: Any) -> Any:
    """JSON-ready, with every number a float (5 and 5.0 are the same input)."""
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    return float(value)


@dataclass(frozen=True)
class FlightSpec:
    """Every input of one flight: the reference, the flight's configuration (seed, launch,
    spread, sensors, flight computer parameters), the plant's parameters; and where in the
    sweep it is (``point``: axis name -> value)."""

    reference: int  # the table's identity (protocols.b2r.identity)
    config: FlightConfig
    plant: tuple[tuple[str, float], ...] = ()
    point: tuple[tuple[str, float], ...] = ()

    def inputs(self) -> dict[str, Any]:
        cfg = dataclasses.asdict(self.config)
        for name in _NOT_INPUTS:
            del cfg[name]
        cfg["fc_params"] = dict(self.config.fc_params)
        return _canonical({"reference": self.reference, "config": cfg, "plant": dict(self.plant)})

    @cached_property
    def key(self) -> str:
        text = json.dumps(self.inputs(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    @property
    def seed(self) -> int:
        return self.config.seed


@dataclass(frozen=True)
class Sweep:
    """The grid (``axes``, product in their order) times ``runs`` seeds from ``seed``, around
    the ``base`` configuration."""

    axes: tuple[Axis, ...]
    runs: int
    seed: int = 0
    base: FlightConfig = dataclasses.field(default_factory=FlightConfig)

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise InputError(f"runs must be >= 1, got {self.runs}")
        names = [a.name for a in self.axes]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise InputError(f"sweep axis {', '.join(twice)} given twice")

    @property
    def n_points(self) -> int:
        return math.prod(len(a.values) for a in self.axes)

    @property
    def n_flights(self) -> int:
        return self.n_points * self.runs

    @property
    def main_axes(self) -> tuple[Axis, ...]:
        """The first two axes with more than one value (the maps' x and y)."""
        return tuple(a for a in self.axes if len(a.values) > 1)[:2]

    def points(self) -> Iterator[dict[str, float]]:
        for values in itertools.product(*(a.values for a in self.axes)):
            yield dict(zip((a.name for a in self.axes), values, strict=True))

    def spec(self, reference: int, point: dict[str, float], seed: int) -> FlightSpec:
        launch: dict[str, Any] = {
            LAUNCH_AXES[n][0]: v for n, v in point.items() if n in LAUNCH_AXES
        }
        fc = dict(self.base.fc_params)
        fc.update({n[len(FC_PREFIX) :]: v for n, v in point.items() if n.startswith(FC_PREFIX)})
        plant = {n[len(PLANT_PREFIX) :]: v for n, v in point.items() if n.startswith(PLANT_PREFIX)}
        cfg = dataclasses.replace(
            self.base, seed=seed, fc_params=tuple(sorted(fc.items())), **launch
        )
        return FlightSpec(reference, cfg, tuple(sorted(plant.items())), tuple(point.items()))

    def flights(self, reference: int) -> list[FlightSpec]:
        """Every flight, point by point, seed by seed."""
        seeds = range(self.seed, self.seed + self.runs)
        return [self.spec(reference, p, s) for p in self.points() for s in seeds]

    def names(self, prefix: str) -> list[str]:
        return [a.name[len(prefix) :] for a in self.axes if a.name.startswith(prefix)]


def nearest_point(sweep: Sweep, wanted: dict[str, float]) -> dict[str, float]:
    """The grid point closest to ``wanted`` on each axis it names (others: the middle)."""
    out = {}
    for a in sweep.axes:
        target = wanted.get(a.name)
        values: Sequence[float] = a.values
        if target is None:
            out[a.name] = values[len(values) // 2]
        else:
            out[a.name] = min(values, key=lambda v: abs(v - target))
    return out
