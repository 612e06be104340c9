"""The sections of the B2 parameter file: one frozen dataclass per physical part or planner
concern, each value with its unit in its name and a ``doc`` saying where it comes from.

:mod:`groundstation.planning.params` assembles them into :class:`~groundstation.planning.
params.B2Params`, loads and validates them; a new section is a dataclass here and a field
there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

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
    tf_max_s: float = _p(3.0, "assumed: t_max of the turn (the paper gives 2 s as its result)")
    altitude_min_m: float = _p(
        -1.0, "assumed: lowest altitude relative to the release point (flight arena)", ANY
    )
    altitude_max_m: float = _p(
        1.5, "assumed: highest altitude relative to the release point (flight arena)", ANY
    )
    time_weight: float = _p(
        1.0, "assumed: cost per second of the turn, beside the control effort", NONNEGATIVE
    )


@dataclass(frozen=True)
class FlightComputer:
    """The flight computer's limits, applied to every plan before it is written (the planner
    never imports the firmware: these are its parameter defaults, change them with the
    flight computer's parameters)."""

    pitch_abort_deg: float = _angle(
        60.0,
        "flight computer: PITCH_ABORT default (68629 in Q16.16 rad), |pitch| that aborts",
        1,
        90,
    )
    roll_abort_deg: float = _angle(
        60.0, "assumed: the bank that aborts the lateral loop, as for pitch", 1, 90
    )
    pitch_ripple_margin_deg: float = _angle(
        12.0,
        "measured: the flown pitch runs +-12 deg about the plan's (the wingbeat ripple out of "
        "phase with the plan's, docs/hil.md)",
        0,
        45,
    )
    tracking_margin_deg: float = _angle(
        3.0, "assumed: the PD loop's slow pitch tracking error", 0, 45
    )
    bank_margin_deg: float = _angle(
        20.0,
        "measured: the flown bank runs up to 18 deg past the plan's (the bank loop's overshoot "
        "with a 5 deg launch roll error, docs/turn.md)",
        0,
        45,
    )


@dataclass(frozen=True)
class LaunchAccuracy:
    """What every launch plan meets or is not written (docs/model.md, Verification)."""

    intervals_per_cycle_min: float = _p(
        10.0, "stated: collocation intervals per flap cycle (the grid resolves the flapping)"
    )
    segment_error_max: float = _p(
        0.5, "stated: largest per-interval dynamics residual of the plan's splines (SI units)"
    )
    drift_position_max_m: float = _p(
        0.05, "stated: open-loop re-simulation drift of p_x and p_z from the plan"
    )
    drift_pitch_max_deg: float = _p(1.0, "stated: open-loop re-simulation drift of the pitch")


@dataclass(frozen=True)
class TurnAccuracy:
    """The banked turn's own bounds. Its open-loop re-simulation diverges by nature (the plan
    is unstable in pitch and the flight computer closes the loop), so they are the
    transcription's local accuracy and the closed-loop flight's."""

    intervals_per_cycle_min: float = _p(
        7.0, "stated: collocation intervals per flap cycle (the paper's 141 knots over 2 s)"
    )
    segment_error_max: float = _p(
        2.0, "stated: largest per-interval dynamics residual of the plan's splines (SI units)"
    )
    closed_loop_yaw_error_max_deg: float = _p(
        15.0, "stated: final yaw of the closed-loop flight against the plan's"
    )
    closed_loop_position_error_max_m: float = _p(
        1.0, "stated: final position of the closed-loop flight against the plan's"
    )
