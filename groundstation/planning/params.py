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
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from groundstation.errors import ParameterError

DEFAULT_FILE = Path(__file__).with_name("b2_params.toml")
#: The aerodynamic scale factors (``[aero]`` keys, bounds in ``[fit]``): what ``b2gs
#: fit-model`` estimates, in the order of the longitudinal model's ``full_accel_scaled`` k.
AERO_SCALES: tuple[str, ...] = ("thrust_scale", "lift_scale", "drag_scale")

Check = Callable[[float], bool]
POSITIVE: tuple[str, Check] = ("must be > 0", lambda v: v > 0)
NONNEGATIVE: tuple[str, Check] = ("must be >= 0", lambda v: v >= 0)
ANY: tuple[str, Check] = ("must be finite", lambda v: True)


def _p(default: float, doc: str, check: tuple[str, Check] = POSITIVE) -> Any:
    return field(default=default, metadata={"doc": doc, "check": check})


def _angle(default: float, doc: str, lo: float = -180.0, hi: float = 180.0) -> Any:
    rule = (f"must be within [{lo:g}, {hi:g}] deg", lambda v: lo <= v <= hi)
    return field(default=default, metadata={"doc": doc, "check": rule})


@dataclass(frozen=True)
class Body:
    """The fuselage link (everything that is not a wing or the tail)."""

    mass_kg: float = _p(
        0.084, "derived: total about 100 g (paper) minus two 7 g wings and the 2 g tail"
    )
    ixx_kgm2: float = _p(
        4.0e-5, "assumed: roll inertia of a 0.16 x 0.05 m slender body (3D model only)"
    )
    iyy_kgm2: float = _p(
        1.8e-4, "assumed: pitch inertia, 84 g as a uniform 0.16 m rod (m L^2 / 12)"
    )
    izz_kgm2: float = _p(1.8e-4, "assumed: yaw inertia, same as pitch (3D model only)")


@dataclass(frozen=True)
class Wing:
    """One wing as a flat rigid plate; the two wings mirror each other."""

    mass_kg: float = _p(0.007, "paper: each wing weighs about 7 g")
    span_m: float = _p(0.22, "paper: wingspan w_s = 0.22 m (one wing, shoulder to tip)")
    chord_m: float = _p(0.24, "paper: wing chord w_c = 0.24 m")
    shoulder_x_m: float = _p(
        0.06,
        "assumed: shoulder 6 cm ahead of the body CoM, which puts the wing quarter chord "
        "(aerodynamic centre) over the body CoM",
        ANY,
    )
    shoulder_y_m: float = _p(
        0.02, "assumed: half the body width; the plates start at the shoulders", NONNEGATIVE
    )
    shoulder_z_m: float = _p(0.0, "assumed: shoulders level with the body CoM", ANY)
    com_chord_fraction: float = field(
        default=0.25,
        metadata={
            "doc": "assumed: most of the wing mass is in the forelimb bones near the leading "
            "edge (0 = leading edge, 1 = trailing edge); at 0.5 pronation shakes the body "
            "by +-14 deg",
            "check": ("must be within [0, 1]", lambda v: 0.0 <= v <= 1.0),
        },
    )


@dataclass(frozen=True)
class Tail:
    """The hindlimbs and tail membrane as one flat plate hinged behind the body (q_DV)."""

    mass_kg: float = _p(0.002, "paper: the tail weighs 2 g")
    chord_m: float = _p(0.10, "assumed: hindlimb membrane chord, hip to trailing edge")
    span_m: float = _p(0.15, "assumed: tail plate width between the feet")
    hinge_x_m: float = _p(
        -0.10, "assumed: hip hinge 10 cm behind the body CoM (rear of a 16 cm body)", ANY
    )
    hinge_z_m: float = _p(0.0, "assumed: hinge level with the body CoM", ANY)


@dataclass(frozen=True)
class Flapping:
    """q_FL^r(t) = a sin(2 pi f t + b) + c, both wings (positive = wings up)."""

    frequency_hz: float = _p(10.0, "paper: roughly 10 Hz at full throttle")
    amplitude_deg: float = _angle(
        40.0,
        "assumed: +-40 deg stroke (80 deg peak to peak); with less the model cannot hold "
        "level flight at full throttle",
        0.0,
        90.0,
    )
    phase_deg: float = _angle(0.0, "assumed: flapping phase origin at launch")
    offset_deg: float = _angle(
        0.0, "assumed: zero; the paper notes a slightly positive bias in flight", -45.0, 45.0
    )


@dataclass(frozen=True)
class Pronation:
    """q_PS^r(t) = a sin(2 pi f t + b) + c about the leading edge (positive = nose down)."""

    amplitude_deg: float = _angle(
        30.0,
        "fitted: load-cell thrust (b2gs fit-thrust on the shipped synthetic data set; "
        "refit on real data)",
        0.0,
        90.0,
    )
    phase_deg: float = _angle(
        -90.0,
        "assumed: a quarter cycle behind flapping, so the wing is most pronated (nose down) "
        "at the fastest downstroke and most supinated at the fastest upstroke",
    )
    offset_deg: float = _angle(0.0, "assumed: no mean twist", -45.0, 45.0)


@dataclass(frozen=True)
class Environment:
    rho_kgm3: float = _p(1.1839, "paper: density of air")
    gravity_ms2: float = _p(9.81, "standard gravity")


@dataclass(frozen=True)
class Aero:
    """Quasi-steady aerodynamics (Dickinson's fits) and the smoothing IPOPT needs."""

    wing_span_factor: float = _p(
        4.0 / 3.0, "paper eq. 3: strip integration over the span (tip moves faster)"
    )
    speed_epsilon_ms: float = _p(
        1e-3, "numerical: |v| ~ sqrt(v^2 + eps^2) keeps forces smooth at zero airspeed"
    )
    sign_epsilon: float = _p(
        0.01,
        "numerical: width d of the smooth sign tanh(x/d) folding the angle of attack at 0 "
        "and +-90 deg (the lift jump C_L(0) = 0.027 is spread over about +-2 deg)",
    )
    thrust_scale: float = _p(
        1.0,
        "the thrust amplitude: scale on the wings' aerodynamic force along the body x axis "
        "(the load cell's axis; 1 = the model as the load-cell fit left it); b2gs fit-model",
    )
    lift_scale: float = _p(
        1.0, "scale on the lift coefficient C_L of every plate (1 = Dickinson's fit); fit-model"
    )
    drag_scale: float = _p(
        1.0, "scale on the drag coefficient C_D of every plate (1 = Dickinson's fit); fit-model"
    )


@dataclass(frozen=True)
class Servo:
    """The hindlimb servos (one per hindlimb): a position loop whose speed saturates, driving
    a fast speed lag (``groundstation.hil.servo``). The plant flies it and the fit replays the
    logged commands through it; the paper does not name its servos."""

    rate_max_rads: float = _p(
        math.radians(60.0) / 0.10,
        "assumed: the usual micro-servo datasheet figure, 0.10 s per 60 deg (at 4.8-6 V)",
    )
    tau_pos_s: float = _p(
        0.020, "assumed: small-signal lag of an analog micro servo (one 20 ms PWM frame)"
    )
    tau_vel_s: float = _p(
        0.002, "assumed: motor and gear speed lag (keeps the tail rate continuous)"
    )


@dataclass(frozen=True)
class Motor:
    """The flapping motor (BLDC, gearbox, crank): the flapping frequency follows the throttle
    as a critically damped second-order lag (``groundstation.hil.servo``)."""

    tau_s: float = _p(
        0.030, "assumed: about 90 % of full flapping speed within 0.12 s of a throttle step"
    )
    deadband: float = field(
        default=0.02,
        metadata={
            "doc": "assumed: ESC dead band, below this throttle (0..1) the motor is off",
            "check": ("must be within [0, 1)", lambda v: 0.0 <= v < 1.0),
        },
    )


@dataclass(frozen=True)
class Fit:
    """Bounds of the parameters ``b2gs fit-model`` estimates from flights (a value outside
    is not physical for B2; a fit that ends on one says so)."""

    thrust_scale_min: float = _p(0.5, "assumed: half the load-cell thrust")
    thrust_scale_max: float = _p(2.0, "assumed: twice the load-cell thrust")
    lift_scale_min: float = _p(0.5, "assumed: half Dickinson's lift")
    lift_scale_max: float = _p(2.0, "assumed: twice Dickinson's lift")
    drag_scale_min: float = _p(0.5, "assumed: half Dickinson's drag")
    drag_scale_max: float = _p(2.0, "assumed: twice Dickinson's drag")


@dataclass(frozen=True)
class Bounds:
    """Planner bounds (f1-f3 of eq. 9): actuator limits and a forward, upward launch."""

    pitch_min_deg: float = _angle(-45.0, "assumed: keep the plan away from stalls", -90, 90)
    pitch_max_deg: float = _angle(75.0, "assumed: keep the plan away from stalls", -90, 90)
    pitch_rate_max_rads: float = _p(30.0, "assumed: generous; flapping ripple is a few rad/s")
    tail_min_deg: float = _angle(-30.0, "assumed: hindlimb servo travel", -90, 90)
    tail_max_deg: float = _angle(30.0, "assumed: hindlimb servo travel", -90, 90)
    tail_rate_max_rads: float = _p(10.0, "assumed: micro servo, about 0.1 s per 60 deg")
    tail_accel_max_rads2: float = _p(400.0, "assumed: servo torque limit, as nu_DV bound")
    px_min_m: float = _p(0.0, "paper: the launch is forward (p_x >= 0)", ANY)
    pz_min_m: float = _p(0.0, "paper: the launch is upward (p_z >= 0)", ANY)
    tf_min_s: float = _p(0.3, "assumed: at least three flap cycles (averaging window)")
    tf_max_s: float = _p(2.0, "assumed: t_max, the length of the flight arena run")


@dataclass(frozen=True)
class Fold:
    """Wing folding q_FO,r / q_FO,l (3D model): each wing's length, shoulder to tip, in metres.

    Retracting a wing shortens its span and area (the 4/3 strip integration runs over the
    current length) and moves its mass inward (uniform plate over the current length)."""

    min_span_fraction: float = field(
        default=0.6,
        metadata={
            "doc": "assumed: a wing retracts to 60% of its span (forelimb folding travel)",
            "check": ("must be within (0, 1]", lambda v: 0.0 < v <= 1.0),
        },
    )
    rate_max_ms: float = _p(0.5, "assumed: fold actuator, full travel (9 cm) in about 0.2 s")
    accel_max_ms2: float = _p(20.0, "assumed: fold actuator force limit, as nu_FO bound")


@dataclass(frozen=True)
class TailRotation:
    """Tail rotation q_RO (3D model): the hindlimbs moving oppositely, a rotation of the tail
    plate about its chordwise axis (positive = left foot up, right foot down)."""

    min_deg: float = _angle(-30.0, "assumed: same servo travel as the tail pitch", -90, 90)
    max_deg: float = _angle(30.0, "assumed: same servo travel as the tail pitch", -90, 90)
    rate_max_rads: float = _p(10.0, "assumed: micro servo, about 0.1 s per 60 deg")
    accel_max_rads2: float = _p(400.0, "assumed: servo torque limit, as nu_RO bound")


@dataclass(frozen=True)
class Turn:
    """Banked-turn planner bounds and targets (paper section III.D)."""

    launch_speed_ms: float = _p(9.0, "paper: hand launch at about 9 m/s")
    roll0_deg: float = _angle(20.0, "paper: initial roll q_x0 = 20 deg starts the bank", -90, 90)
    yaw_final_deg: float = _angle(90.0, "paper: the turn changes the yaw by 90 deg", -360, 360)
    yaw_tolerance_deg: float = _p(1.0, "assumed: epsilon of the final-yaw condition (f4)")
    sideslip_tolerance_ms: float = _p(
        0.5, "assumed: at the end the robot flies along its new heading (|lateral speed|)"
    )
    roll_max_deg: float = _angle(75.0, "assumed: bank limit |q_x|", 0, 90)
    angular_rate_max_rads: float = _p(30.0, "assumed: roll and yaw rate bounds, like pitch")
    tf_min_s: float = _p(0.3, "assumed: at least three flap cycles")
    tf_max_s: float = _p(3.0, "assumed: t_max of the turn (the paper's turn took 2 s)")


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
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ParameterError(f"parameter file {p} does not exist") from None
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
    """Write ``params`` as a complete, commented TOML file atomically (temp + rename)."""
    target = Path(path)
    tmp = target.with_name(f".{target.name}.tmp")
    tmp.write_text(to_toml(params, header=header), encoding="utf-8")
    tmp.replace(target)
    return target
