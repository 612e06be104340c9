"""How well a flight tracked its plan: errors of the true state against the reference.

The flight computer starts the reference at the launch trigger, so the reference is read at
``t - t_trigger`` (the time base the flight computer follows), linearly interpolated between
its 100 Hz samples, over the window in which it is being followed: from the trigger to the
end of the reference (or the landing, if earlier). Errors are true state minus reference:

* pitch: the vehicle's true pitch ``q_y`` (not the VN-100's noisy estimate);
* altitude: the true height above the point where the flight computer zeroed its barometer,
  the hand before the throw (the paper: "the altitude is zeroed by its initial reading"), so
  the error is what the on-board loop works on, without the sensor noise. The planner's
  origin is the release point, ``speed * duration / 2 * sin(angle)`` higher (about 0.15 m
  for 9 m/s, 0.1 s, 20 deg): a flight tracking perfectly by its barometer flies that much
  below the plan's absolute altitudes.

Flapping makes the pitch oscillate at the wingbeat frequency (10 Hz, several degrees), and
the flown wingbeat's phase is not the plan's (the motor spins up at the trigger), so besides
the raw errors the *wingbeat-averaged* errors are given: the error averaged over a moving
window of one flap period, i.e. how well the slow body motion is tracked, which is what the
planner's cost aims at ("ignore the fast dynamics induced by flapping", section III-B).

The hand launch makes part of the error on purpose: the trigger fires during the throw, a few
tens of milliseconds before release (the plan's ``t = 0``), and a perturbed throw starts the
flight off the planned state (the paper's Fig. 6 shows the same at the start).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.hil.reference import Reference


@dataclass(frozen=True)
class Tracking:
    window_s: float
    rms_pitch_deg: float
    max_pitch_deg: float
    rms_alt_m: float
    max_alt_m: float
    rms_pitch_avg_deg: float  # wingbeat-averaged
    rms_alt_avg_m: float

    @classmethod
    def empty(cls) -> Tracking:
        nan = math.nan
        return cls(0.0, nan, nan, nan, nan, nan, nan)


def reference_at(ref: Reference, t_rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference pitch and altitude at times since the trigger (held at the ends)."""
    return np.interp(t_rel, ref.t, ref.pitch), np.interp(t_rel, ref.t, ref.alt)


def tracking(
    ref: Reference,
    t: np.ndarray,
    pitch: np.ndarray,
    alt: np.ndarray,
    *,
    t_trigger: float | None,
    t_end: float | None = None,
    flap_period_s: float = 0.1,
) -> Tracking:
    """Errors over the followed window; NaNs when the reference was never started."""
    if t_trigger is None:
        return Tracking.empty()
    stop = t_trigger + ref.duration_s
    if t_end is not None:
        stop = min(stop, t_end)
    sel = (t >= t_trigger) & (t <= stop)
    if not sel.any():
        return Tracking.empty()
    p_ref, a_ref = reference_at(ref, t[sel] - t_trigger)
    ep = np.degrees(pitch[sel] - p_ref)
    ea = alt[sel] - a_ref
    dt = float(np.median(np.diff(t))) if t.size > 1 else flap_period_s
    n = max(1, round(flap_period_s / dt))
    return Tracking(
        window_s=float(stop - t_trigger),
        rms_pitch_deg=rms(ep),
        max_pitch_deg=float(np.max(np.abs(ep))),
        rms_alt_m=rms(ea),
        max_alt_m=float(np.max(np.abs(ea))),
        rms_pitch_avg_deg=rms(moving_average(ep, n)),
        rms_alt_avg_m=rms(moving_average(ea, n)),
    )


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else math.nan


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Means over every full window of ``n`` samples (fewer samples: the overall mean)."""
    if x.size < n:
        return np.array([x.mean()]) if x.size else x
    c = np.cumsum(np.concatenate(([0.0], x)))
    return (c[n:] - c[:-n]) / n


@dataclass(frozen=True)
class LateralTracking:
    """How a banked turn was flown: roll against the plan, and where the heading ended.

    Yaw is the true body yaw (the plant's, 0 at the launch heading, not wrapped) against the
    plan's; ``final`` is at the end of the followed window (the reference's end, or the
    landing when earlier)."""

    rms_roll_deg: float
    rms_roll_avg_deg: float  # wingbeat-averaged
    max_abs_roll_deg: float  # the largest bank flown in the window
    rms_yaw_deg: float
    final_yaw_deg: float
    final_yaw_ref_deg: float

    @property
    def final_yaw_error_deg(self) -> float:
        return self.final_yaw_deg - self.final_yaw_ref_deg

    @classmethod
    def empty(cls) -> LateralTracking:
        nan = math.nan
        return cls(nan, nan, nan, nan, nan, nan)


def lateral_tracking(
    ref: Reference,
    t: np.ndarray,
    roll: np.ndarray,
    yaw: np.ndarray,
    *,
    t_trigger: float | None,
    t_end: float | None = None,
    flap_period_s: float = 0.1,
) -> LateralTracking:
    """Roll and yaw errors of a lateral reference over the followed window (as
    :func:`tracking`); NaNs when it was never started."""
    if t_trigger is None or ref.roll is None or ref.yaw is None:
        return LateralTracking.empty()
    stop = t_trigger + ref.duration_s
    if t_end is not None:
        stop = min(stop, t_end)
    sel = (t >= t_trigger) & (t <= stop)
    if not sel.any():
        return LateralTracking.empty()
    t_rel = t[sel] - t_trigger
    r_ref = np.interp(t_rel, ref.t, ref.roll)
    y_ref = np.interp(t_rel, ref.t, ref.yaw)
    er = np.degrees(roll[sel] - r_ref)
    ey = np.degrees(yaw[sel] - y_ref)
    dt = float(np.median(np.diff(t))) if t.size > 1 else flap_period_s
    n = max(1, round(flap_period_s / dt))
    return LateralTracking(
        rms_roll_deg=rms(er),
        rms_roll_avg_deg=rms(moving_average(er, n)),
        max_abs_roll_deg=float(np.degrees(np.max(np.abs(roll[sel])))),
        rms_yaw_deg=rms(ey),
        final_yaw_deg=float(np.degrees(yaw[sel][-1])),
        final_yaw_ref_deg=float(np.degrees(y_ref[-1])),
    )
