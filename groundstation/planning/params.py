"""B2 model and planner parameters: frozen dataclasses, a TOML loader and a validator.

Every number has a unit in its name (``mass_kg``, ``amplitude_deg``) and a ``doc`` that says
where it comes from: the paper (``paper: ...``) or an assumption we had to make
(``assumed: ...``). :func:`default_toml` renders the documented defaults; the shipped
``b2_params.toml`` is that rendering (a test keeps the two identical).

Loading is layered: the defaults, then an optional override file holding only the keys to
change (``[pronation] amplitude_deg = 31.5``), then optional in-code overrides. Unknown
sections or keys and nonsensical values (negative masses, zero chord, a bound whose lower
value exceeds its upper value) raise :class:`~groundstation.errors.ParameterError` naming
the field, before any model is built.

The sections are grouped by physical part so the 3D banked-turn model can add its own
(``[fold]`` for the wing lengths q_FO,r/l, ``[tail_rotation]`` for q_RO, roll/yaw bounds)
without touching the longitudinal ones: add a dataclass, a field on :class:`B2Params`.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from groundstation.errors import ParameterError
from groundstation.fileio import write_atomic
from groundstation.planning.sections import (
    Aero,
    Body,
    Bounds,
    Environment,
    Fit,
    Flapping,
    FlightComputer,
    Fold,
    LaunchAccuracy,
    Motor,
    Pronation,
    Servo,
    Tail,
    TailRotation,
    Turn,
    TurnAccuracy,
    Wing,
)

__all__ = [
    "AERO_SCALES", "DEFAULT_FILE", "Aero", "B2Params", "Body", "Bounds", "Environment",
    "Fit", "Flapping", "FlightComputer", "Fold", "LaunchAccuracy", "Motor", "Pronation",
    "Servo", "Tail", "TailRotation", "Turn", "TurnAccuracy", "Wing", "default_toml",
    "load_params", "to_toml", "validate", "write_params",
]  # fmt: skip

DEFAULT_FILE = Path(__file__).with_name("b2_params.toml")
#: The aerodynamic scale factors (``[aero]`` keys, bounds in ``[fit]``): what ``b2gs
#: fit-model`` estimates, in the order of the longitudinal model's ``full_accel_scaled`` k.
AERO_SCALES: tuple[str, ...] = ("thrust_scale", "lift_scale", "drag_scale")


@dataclass(frozen=True)
class B2Params:
    body: Body = field(default_factory=Body)
    wing: Wing = field(default_factory=Wing)
    tail: Tail = field(default_factory=Tail)
    flapping: Flapping = field(default_factory=Flapping)
    pronation: Pronation = field(default_factory=Pronation)
    environment: Environment = field(default_factory=Environment)
    aero: Aero = field(default_factory=Aero)
    bounds: Bounds = field(default_factory=Bounds)
    fold: Fold = field(default_factory=Fold)
    tail_rotation: TailRotation = field(default_factory=TailRotation)
    turn: Turn = field(default_factory=Turn)
    flight_computer: FlightComputer = field(default_factory=FlightComputer)
    launch_accuracy: LaunchAccuracy = field(default_factory=LaunchAccuracy)
    turn_accuracy: TurnAccuracy = field(default_factory=TurnAccuracy)
    servo: Servo = field(default_factory=Servo)
    motor: Motor = field(default_factory=Motor)
    fit: Fit = field(default_factory=Fit)

    def __post_init__(self) -> None:
        validate(self)

    @property
    def total_mass_kg(self) -> float:
        return self.body.mass_kg + 2 * self.wing.mass_kg + self.tail.mass_kg

    @property
    def omega(self) -> float:
        """Flapping angular frequency (rad/s)."""
        return 2 * math.pi * self.flapping.frequency_hz

    @property
    def flap_period_s(self) -> float:
        return 1.0 / self.flapping.frequency_hz

    def with_values(self, **sections: Mapping[str, float]) -> B2Params:
        """A copy with some values changed: ``p.with_values(pronation={"amplitude_deg": 25})``."""
        return _merge(self, sections, "overrides")

    def to_dict(self) -> dict[str, dict[str, float]]:
        return {f.name: dataclasses.asdict(getattr(self, f.name)) for f in fields(self)}


def _sections() -> dict[str, type]:
    return {f.name: f.default_factory for f in fields(B2Params)}  # type: ignore[misc]


def validate(params: B2Params) -> None:
    """Refuse nonsensical values, naming the field. Called by the constructor."""
    for sec in fields(params):
        part = getattr(params, sec.name)
        for f in fields(part):
            value = getattr(part, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(f"{sec.name}.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"{sec.name}.{f.name} must be finite, got {value!r}")
            text, ok = f.metadata["check"]
            if not ok(value):
                raise ParameterError(f"{sec.name}.{f.name} {text}, got {value!r}")
    b = params.bounds
    for lo, hi in (
        ("pitch_min_deg", "pitch_max_deg"),
        ("tail_min_deg", "tail_max_deg"),
        ("tf_min_s", "tf_max_s"),
    ):
        if getattr(b, lo) >= getattr(b, hi):
            raise ParameterError(
                f"bounds.{lo} ({getattr(b, lo)}) must be below bounds.{hi} ({getattr(b, hi)})"
            )
    tr, tu = params.tail_rotation, params.turn
    if not tr.min_deg <= 0.0 <= tr.max_deg:
        raise ParameterError("tail_rotation.min_deg..max_deg must contain 0 (launch tail)")
    if tu.tf_min_s >= tu.tf_max_s:
        raise ParameterError(f"turn.tf_min_s ({tu.tf_min_s}) must be below turn.tf_max_s")
    if not tu.altitude_min_m <= 0.0 <= tu.altitude_max_m:
        raise ParameterError(
            f"turn.altitude_min_m..altitude_max_m ({tu.altitude_min_m}..{tu.altitude_max_m}) "
            "must contain the release point, 0"
        )
    fc = params.flight_computer
    if fc.pitch_abort_deg - fc.pitch_ripple_margin_deg - fc.tracking_margin_deg <= 0:
        raise ParameterError(
            "flight_computer.pitch_abort_deg leaves no pitch to plan with after "
            "pitch_ripple_margin_deg and tracking_margin_deg"
        )
    if fc.roll_abort_deg - fc.bank_margin_deg <= abs(tu.roll0_deg):
        raise ParameterError(
            f"turn.roll0_deg ({tu.roll0_deg}) is beyond flight_computer.roll_abort_deg less "
            "bank_margin_deg: the turn would abort at its start"
        )
    if not b.tail_min_deg <= 0.0 <= b.tail_max_deg:
        raise ParameterError("bounds.tail_min_deg..tail_max_deg must contain 0 (launch tail)")
    for name in AERO_SCALES:
        lo, hi = getattr(params.fit, f"{name}_min"), getattr(params.fit, f"{name}_max")
        value = getattr(params.aero, name)
        if not lo < hi:
            raise ParameterError(f"fit.{name}_min ({lo}) must be below fit.{name}_max ({hi})")
        if not lo <= value <= hi:
            raise ParameterError(f"aero.{name} ({value}) must be within fit.{name}_min..max")
    if b.tf_min_s < params.flap_period_s:
        raise ParameterError(
            f"bounds.tf_min_s ({b.tf_min_s}) must cover one flap cycle ({params.flap_period_s:g} s)"
        )


def _merge(base: B2Params, data: Mapping[str, Any], origin: str) -> B2Params:
    known = _sections()
    changes: dict[str, Any] = {}
    for sec_name, values in data.items():
        if sec_name not in known:
            raise ParameterError(f"{origin}: unknown section [{sec_name}]; known: {list(known)}")
        if not isinstance(values, Mapping):
            raise ParameterError(f"{origin}: [{sec_name}] must be a table of values")
        part = getattr(base, sec_name)
        names = {f.name for f in fields(part)}
        for key, val in values.items():
            if key not in names:
                raise ParameterError(
                    f"{origin}: unknown key {sec_name}.{key}; known: {sorted(names)}"
                )
            if isinstance(val, bool) or not isinstance(val, int | float):
                raise ParameterError(f"{origin}: {sec_name}.{key} must be a number, got {val!r}")
            try:
                as_float = float(val)
            except OverflowError:  # a TOML integer of 400 digits parses; no float holds it
                raise ParameterError(
                    f"{origin}: {sec_name}.{key} = an integer of {len(str(abs(val)))} digits is "
                    "too large"
                ) from None
            if not math.isfinite(as_float):
                raise ParameterError(f"{origin}: {sec_name}.{key} must be finite, got {val!r}")
        changes[sec_name] = replace(part, **{k: float(v) for k, v in values.items()})
    return replace(base, **changes)


def load_params(
    path: str | Path | None = None, overrides: Mapping[str, Mapping[str, float]] | None = None
) -> B2Params:
    """Defaults, then the override file ``path`` (partial TOML), then ``overrides``."""
    params = B2Params()
    if path is not None:
        p = Path(path)
        try:
            raw = p.read_bytes()
        except FileNotFoundError:
            raise ParameterError(f"parameter file {p} does not exist") from None
        except IsADirectoryError:
            raise ParameterError(f"parameter file {p} is a directory") from None
        except OSError as exc:
            raise ParameterError(f"parameter file {p} cannot be read: {exc.strerror}") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ParameterError(
                f"parameter file {p} is not UTF-8 text (byte {exc.start}: {raw[exc.start]:#04x})"
            ) from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ParameterError(f"parameter file {p} is not valid TOML: {exc}") from None
        params = _merge(params, data, str(p))
    if overrides:
        params = _merge(params, overrides, "overrides")
    return params


def _fmt(value: float) -> str:
    text = repr(float(value))
    return text if ("e" in text or "." in text) else text + ".0"


def to_toml(params: B2Params, *, comments: bool = True, header: str = "") -> str:
    """TOML text for ``params``; with ``comments`` each value carries its documented source."""
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    for sec in fields(params):
        part = getattr(params, sec.name)
        if lines:
            lines.append("")
        lines.append(f"[{sec.name}]")
        for f in fields(part):
            entry = f"{f.name} = {_fmt(getattr(part, f.name))}"
            if comments:
                entry = f"{entry:<34} # {f.metadata['doc']}"
            lines.append(entry)
    return "\n".join(lines) + "\n"


def default_toml() -> str:
    """The documented default parameter file (what ``b2_params.toml`` holds)."""
    return to_toml(
        B2Params(),
        header=(
            "B2 (Bat Bot) model and planner parameters.\n"
            "Each value says where it comes from: 'paper' (Trajectory planning for a bat-like\n"
            "flapping wing robot), 'derived', 'fitted' or 'assumed' (not in the paper; change\n"
            "it when measured). Angles in degrees, SI elsewhere. An override file needs only\n"
            "the keys it changes. Frames: x forward, z up, pitch positive nose up."
        ),
    )


def write_params(params: B2Params, path: str | Path, *, header: str = "") -> Path:
    """Write ``params`` as a complete, commented TOML file atomically."""
    return write_atomic(path, to_toml(params, header=header))
