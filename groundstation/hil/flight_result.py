"""What one HIL flight gave (:func:`groundstation.hil.flight.fly`), and its summary for the CLI.

:class:`FlightResult`: the outcome, the flight computer's verdict and trigger time, the
event times (from the flight epoch, see :mod:`groundstation.hil.flight`), the tracking errors
(:mod:`groundstation.hil.analysis`), servo saturation, link health, timings and the per-tick
traces. :func:`summary` puts it in human-readable lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from groundstation.hil.analysis import LateralTracking, Tracking
from groundstation.hil.launch_profile import HandLaunch
from protocols.wire import Fault


@dataclass(frozen=True)
class FlightResult:
    seed: int
    launch: HandLaunch
    outcome: str  # "landed", "time limit", "trigger never fired"
    fc_state: str  # the flight computer's state when its verdict reached the ground
    armed_at_s: float | None  # times from the flight epoch (module docstring)
    release_s: float | None
    trigger_s: float | None  # virtual time of the first tick with throttle on
    fc_trigger_time_ms: int | None  # the flight computer's own B2_FC_STATUS.trigger_time_ms
    landed_s: float | None
    tracking: Tracking
    servo_end_stop_s: float  # time with a servo command at 1000 or 2000 us
    servo_rate_limit_s: float  # time a servo was rate limited
    # link health over the flight (from the epoch; they depend on the setup's traffic too)
    telemetry_frames: int
    telemetry_lost: int  # FC frames missing from the sequence numbers
    fc_tx_dropped: int  # frames the FC's TX queue dropped (B2_FC_STATUS)
    fc_faults: int  # the flight computer's latched B2_FAULT bits (B2_FC_STATUS.faults)
    throttle_max: float
    sim_s: float
    wall_s: float  # the lockstep loop from the epoch: both processes, pty links, tlog
    total_wall_s: float  # also the setup, and starting and stopping a b2fc of its own
    fc_wait_s: float  # of wall_s, waiting for the flight computer's answers
    integrator: str
    tlog: str | None
    fc_texts: tuple[str, ...]  # the flight computer's STATUSTEXTs from the epoch on
    #: virtual time of the epoch (the plant's time_usec / 1e6 at t = 0): on a b2fc started
    #: for this flight, its board time, so its time_boot_ms is t + epoch_s
    epoch_s: float
    # per tick (virtual s, planner frame: origin at the release point): t, true pitch,
    # measured pitch, px, pz, altitude above the barometer's zero (the hand before the
    # throw, see analysis.py), tail, throttle
    t: np.ndarray
    pitch: np.ndarray
    pitch_meas: np.ndarray
    px: np.ndarray
    pz: np.ndarray
    alt: np.ndarray
    tail: np.ndarray
    throttle: np.ndarray
    # lateral, per tick (zeros on the longitudinal plant): true roll and yaw (rad), p_y (m)
    roll: np.ndarray = field(default_factory=lambda: np.zeros(0))
    yaw: np.ndarray = field(default_factory=lambda: np.zeros(0))
    py: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lateral: LateralTracking | None = None

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf

    @property
    def trigger_to_release_s(self) -> float | None:
        if self.trigger_s is None or self.release_s is None:
            return None
        return self.release_s - self.trigger_s


def summary(res: FlightResult) -> str:
    """Human-readable lines for the CLI."""
    tk = res.tracking
    deg = math.degrees
    lines = [
        f"launch: {res.launch.speed_ms:.2f} m/s at {deg(res.launch.angle_rad):.1f} deg "
        f"(throw {res.launch.duration_s * 1e3:.0f} ms), seed {res.seed}",
        f"outcome: {res.outcome}; flight computer state {res.fc_state}"
        + (f" (faults {Fault.describe(res.fc_faults)})" if res.fc_faults else ""),
    ]
    if res.trigger_s is None:
        lines.append("trigger: never fired (throttle never on)")
    else:
        rel = res.trigger_to_release_s or 0.0
        lines.append(
            f"trigger: t = {res.trigger_s:.2f} s ({rel * 1e3:.0f} ms before release); "
            f"tracked over {tk.window_s:.2f} s"
        )
        lines.append(
            f"pitch error: RMS {tk.rms_pitch_deg:.2f} deg, max {tk.max_pitch_deg:.2f} deg "
            f"(wingbeat-averaged RMS {tk.rms_pitch_avg_deg:.2f} deg)"
        )
        lines.append(
            f"altitude error: RMS {tk.rms_alt_m:.3f} m, max {tk.max_alt_m:.3f} m "
            f"(wingbeat-averaged RMS {tk.rms_alt_avg_m:.3f} m)"
        )
    lat = res.lateral
    if lat is not None and res.trigger_s is not None:
        lines.append(
            f"roll error: RMS {lat.rms_roll_deg:.2f} deg (wingbeat-averaged "
            f"{lat.rms_roll_avg_deg:.2f}); largest bank {lat.max_abs_roll_deg:.1f} deg"
        )
        lines.append(
            f"yaw: final {lat.final_yaw_deg:.1f} deg (planned {lat.final_yaw_ref_deg:.1f}, "
            f"error {lat.final_yaw_error_deg:+.1f} deg); RMS error {lat.rms_yaw_deg:.2f} deg"
        )
    lines += [
        f"servo saturation: {res.servo_end_stop_s:.2f} s at an end stop, "
        f"{res.servo_rate_limit_s:.2f} s rate limited",
        f"telemetry: {res.telemetry_frames} frames, {res.telemetry_lost} lost in transit, "
        f"{res.fc_tx_dropped} dropped by the flight computer",
        f"simulated {res.sim_s:.2f} s in {res.wall_s:.2f} s wall "
        f"({res.realtime_factor:.1f}x real time, {res.integrator} integrator; "
        f"{res.total_wall_s:.2f} s with the setup)",
    ]
    if res.tlog:
        lines.append(f"log: {res.tlog}")
    return "\n".join(lines)
