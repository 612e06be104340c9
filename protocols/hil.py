"""The hardware-in-the-loop contract between the plant simulator and the flight computer.

Follows PX4's HIL convention. Per 100 Hz control tick, in lockstep:

1. the plant sends ``HIL_SENSOR`` (body-frame specific force ``xacc..zacc`` in m/s^2, body
   rates ``xgyro..zgyro`` in rad/s, ``abs_pressure`` in hPa, ``time_usec`` of the sample)
   and ``HIL_STATE_QUATERNION`` (standing in for the VN-100's EKF attitude; same
   ``time_usec``), in that order;
2. the flight computer sets its board clock to ``time_usec``, runs one loop step, and answers
   with exactly one ``HIL_ACTUATOR_CONTROLS`` carrying the same ``time_usec``;
3. the plant integrates the next 10 ms with those actuator values held.

Frames: body x forward, y right, z down (aerospace FRD, as MAVLink's HIL messages use).
Pitch up is positive. The planner's model uses x forward and z *up*; the plant converts.

``HIL_ACTUATOR_CONTROLS.controls`` (float[16]) as the timers hold them:

====  =========================================================================
 [0]  left hindlimb servo,  normalized ``(pulse_us - 1500) / 500``  (-1 .. 1)
 [1]  right hindlimb servo, normalized ``(pulse_us - 1500) / 500``  (-1 .. 1)
 [2]  flapping motor ESC,   normalized ``(pulse_us - 1000) / 1000`` (0 .. 1)
 [3]  right wing fold servo, normalized ``(pulse_us - 1500) / 500`` (-1 .. 1)
 [4]  left wing fold servo,  normalized ``(pulse_us - 1500) / 500`` (-1 .. 1)
====  =========================================================================

The remaining entries are 0. ``mode`` carries ``MAV_MODE_FLAG_HIL_ENABLED`` plus
``MAV_MODE_FLAG_SAFETY_ARMED`` when armed; ``flags`` is 1 in lockstep mode.

Servo geometry (both sides use these; the firmware's integer tables are derived from them):
a hindlimb servo at ``SERVO_NEUTRAL_US`` holds its hindlimb at 0 rad, and each microsecond
away from neutral turns it by ``1 / SERVO_US_PER_RAD`` rad. The two hindlimbs make the tail:
tail pitch ``q_DV = (left + right) / 2``, tail rotation ``q_RO = (left - right) / 2``.

Fold geometry: a fold servo sets its wing's length (shoulder to tip, the paper's q_FO), at
``FOLD_OPEN_US`` fully open (``FOLD_OPEN_M``, B2's 0.22 m wing) and ``FOLD_US_PER_M``
microseconds shorter per metre retracted: 1000 us holds it at 0.132 m, 60 % of its span
(the planner's ``fold.min_span_fraction``). Both sides use :func:`fold_pulse_length_m`.
"""

from __future__ import annotations

CONTROL_RATE_HZ = 100
TICK_US = 1_000_000 // CONTROL_RATE_HZ

SERVO_NEUTRAL_US = 1500
SERVO_MIN_US = 1000
SERVO_MAX_US = 2000
#: 500 us of travel = 60 degrees (a typical 120-degree micro servo): 477.46 us/rad.
SERVO_US_PER_RAD = 500.0 / 1.0471975511965976

FOLD_OPEN_US = 2000
FOLD_OPEN_M = 0.22
#: 1000 us of travel for the 0.088 m between 60 % and 100 % of the span.
FOLD_US_PER_M = 1000.0 / 0.088

THROTTLE_OFF_US = 1000
THROTTLE_FULL_US = 2000

#: Default baud rates of the two serial links (bench: USB-serial telemetry, UART HIL).
TELEMETRY_BAUD = 115200
HIL_BAUD = 921600


def servo_normalized(pulse_us: int) -> float:
    return (pulse_us - SERVO_NEUTRAL_US) / 500.0


def throttle_normalized(pulse_us: int) -> float:
    return (pulse_us - THROTTLE_OFF_US) / 1000.0


def servo_angles(left_norm: float, right_norm: float) -> tuple[float, float]:
    """Hindlimb normalized servo commands to (tail pitch q_DV, tail rotation q_RO) in rad."""
    left = left_norm * 500.0 / SERVO_US_PER_RAD
    right = right_norm * 500.0 / SERVO_US_PER_RAD
    return (left + right) / 2.0, (left - right) / 2.0


def fold_length_m(norm: float) -> float:
    """A fold servo's normalized command (``controls[3]``/``[4]``) to its wing length (m)."""
    return fold_pulse_length_m(SERVO_NEUTRAL_US + 500.0 * norm)


def fold_pulse_length_m(pulse_us: float) -> float:
    """The wing length a fold servo holds at ``pulse_us``."""
    return FOLD_OPEN_M + (pulse_us - FOLD_OPEN_US) / FOLD_US_PER_M
