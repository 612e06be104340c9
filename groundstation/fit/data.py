"""A flight as the fit reads it: the flight computer's samples and commands, tick by tick.

:class:`FlightData` holds, for every control tick of a flight (the flight computer's own
record of it, :mod:`protocols.flightlog`), what the VN-100 reported (pitch, gyro y,
accelerometer x and z, pressure) and what the flight computer commanded for the next tick
(both hindlimb servos, the ESC). The fit's window runs from the first tick after the hand
released the robot to the last tick of the flown reference.

**The release.** The hand throws the robot along its body axis at about 9 g; the flight
computer triggers on it (``TRIG_ACC``, ``TRIG_COUNT``) a few samples into the throw. The
release is where the body-x specific force falls back below the trigger's threshold: the
first such sample closes the tick that contains the release (or follows it), so its state
is free flight; its acceleration (a mean over a tick partly in the hand) is not used.
The speed the throw reached, the integral of ``acc_x - g sin(pitch)`` over the samples above
the threshold, is the fit's first guess of the launch speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from groundstation.errors import InputError
from groundstation.fit.model import commands
from groundstation.hil.sensors import altitude_from_pressure
from protocols.flightlog import (
    FLAG_FRESH,
    FLAG_LATERAL,
    PARAM_REAL32,
    VEHICLE,
    FlightLog,
    Header,
)
from protocols.wire import FcState


@dataclass(frozen=True)
class FlightData:
    """One flight's ticks (arrays of equal length ``N``) and the fit's window in them."""

    name: str
    dt_s: float
    t_s: np.ndarray  # sample times from the first record
    u: np.ndarray  # (3, N): the commands each tick wrote, held over the next tick
    pitch_rad: np.ndarray
    gyro_rads: np.ndarray
    acc_x_ms2: np.ndarray
    acc_z_ms2: np.ndarray
    pressure_hpa: np.ndarray
    start: int  # first node: the first sample after the release
    stop: int  # last node: the reference's last tick
    throw_speed_ms: float
    start_us: int = 0  # board time of the first record (t_s = 0)

    @property
    def nodes(self) -> int:
        return self.stop - self.start + 1

    @property
    def alt_m(self) -> np.ndarray:
        """Barometric altitude (the paper's formula; an offset is fitted per flight)."""
        return np.array([altitude_from_pressure(p) for p in self.pressure_hpa])

    def truncated(self, seconds: float) -> FlightData:
        """The same flight with its window cut ``seconds`` after the first node."""
        stop = min(self.stop, self.start + max(round(seconds / self.dt_s), 1))
        return _replace_stop(self, stop)


def _replace_stop(f: FlightData, stop: int) -> FlightData:
    return FlightData(
        f.name, f.dt_s, f.t_s, f.u, f.pitch_rad, f.gyro_rads, f.acc_x_ms2, f.acc_z_ms2,
        f.pressure_hpa, f.start, stop, f.throw_speed_ms, f.start_us,
    )  # fmt: skip


def release_window(  # noqa: PLR0917
    acc_x: np.ndarray, pitch: np.ndarray, trigger: int, threshold: float, dt: float, g: float
) -> tuple[int, float]:
    """``(first free sample, throw speed)`` after the trigger's sample (see module doc);
    ``(-1, 0)`` when the acceleration never falls back below the threshold."""
    k = trigger
    n = acc_x.size
    while k < n and acc_x[k] >= threshold:
        k += 1
    if k >= n:
        return -1, 0.0
    first = trigger
    while first > 0 and acc_x[first - 1] >= threshold:
        first -= 1
    throw = acc_x[first:k] - g * np.sin(pitch[first:k])
    return k, float(np.sum(throw) * dt)


def _trigger_threshold(header: Header) -> float:
    """The flight computer's launch-trigger threshold (m/s^2) from the log's parameters
    (REAL32 in engineering units, as the parameter protocol has them)."""
    p = header.param("TRIG_ACC")
    if p is None or p.type != PARAM_REAL32:
        raise InputError("the log's header has no REAL32 TRIG_ACC parameter (not B2's?)")
    return p.value


def from_log(log: FlightLog, name: str, *, gravity: float = 9.81) -> FlightData:
    """The fit's view of an on-board log; :class:`InputError` naming what is missing when
    the log cannot be fitted (another vehicle, no launch, records missing, truncated)."""
    h = log.header
    where = f"{name}: "
    if h.vehicle != VEHICLE:
        raise InputError(f"{where}a log of vehicle {h.vehicle!r}, not {VEHICLE}'s")
    if log.bad_records:
        raise InputError(f"{where}{log.bad_records} records fail their CRC (a corrupt log)")
    rec = log.records
    if rec.size == 0:
        raise InputError(f"{where}no records (truncated after its header)")
    state = rec["state"]
    flying = np.flatnonzero(state == FcState.FLYING)
    if flying.size == 0:
        raise InputError(f"{where}no launch: the trigger never fired (no FLYING records)")
    trigger, last = int(flying[0]), int(flying[-1])
    if trigger == 0 or state[trigger - 1] != FcState.ARMED:
        raise InputError(f"{where}no ARMED records before the trigger: the throw is missing")
    t_us = log.si("t_us")
    dt = h.tick_us / 1e6
    gaps = np.flatnonzero(np.abs(np.diff(t_us) - dt) > 0.25 * dt)
    if gaps.size:
        g = int(gaps[0])
        missing = round((t_us[g + 1] - t_us[g]) / dt) - 1
        raise InputError(
            f"{where}{missing} records missing after t = {t_us[g]:.2f} s (ticks not contiguous)"
        )
    ended = np.flatnonzero(np.isin(state[last + 1 :], (FcState.DONE, FcState.ABORT)))
    if ended.size == 0:
        what = f"{log.trailing_bytes} bytes of a cut record, " if log.truncated else ""
        raise InputError(
            f"{where}truncated: {what}the flight stops at t = {t_us[-1]:.2f} s, "
            f"before the reference ended ({last - trigger + 1} of {h.ref_samples} ticks)"
        )
    window = slice(trigger, last + 1)
    if np.any(rec["flags"][window] & FLAG_LATERAL):
        raise InputError(f"{where}a banked turn (bank loop on); the fit's model is the launch's")
    if not np.all(rec["flags"][window] & FLAG_FRESH):
        stale = int(np.sum((rec["flags"][window] & FLAG_FRESH) == 0))
        raise InputError(f"{where}{stale} ticks of the flight without a fresh sensor sample")
    pitch, acc_x = log.si("pitch"), log.si("acc_x")
    start, speed = release_window(acc_x, pitch, trigger, _trigger_threshold(h), dt, gravity)
    if start < 0:
        raise InputError(f"{where}no release: acc_x stays above the trigger to the log's end")
    return FlightData(
        name=name,
        dt_s=dt,
        t_s=t_us,
        u=commands(rec["servo_left"], rec["servo_right"], rec["throttle"]),
        pitch_rad=pitch,
        gyro_rads=log.si("pitch_rate"),
        acc_x_ms2=acc_x,
        acc_z_ms2=log.si("acc_z"),
        pressure_hpa=log.si("pressure"),
        start=start,
        stop=max(last, start),  # a flight that ended before the release: one node (too short)
        throw_speed_ms=speed,
        start_us=h.start_us,
    )
