"""One HIL flight, end to end: ``b2fc`` started, set up over telemetry, flown in lockstep.

Sequence (all on the virtual clock, the vehicle held still in the hand meanwhile):

1. the reference is checked locally (before anything is started);
2. ``b2fc --pty --hil-pty --lockstep --flash <tmp>`` is started (:mod:`fcproc`);
3. lockstep ticks begin; the ground station, pumped once per tick (:mod:`ground`), waits for a
   heartbeat, reads the parameters, uploads the reference by FTP (CRC checked), activates it
   and arms. A refused reference or arming is raised here, before any throw;
4. ``delay_s`` after the arm ACK the hand throws; the flight computer's trigger starts the
   reference (the first tick with throttle on is the trigger as the plant sees it);
5. the flight ends when the vehicle reaches the floor, or at the time limit: the reference's
   end plus ``after_s``, or ``trigger_timeout_s`` after release when the trigger never fired;
6. ``b2fc`` is stopped (SIGTERM, then SIGKILL) whatever happened; the ``.tlog`` keeps every
   record written up to the end or the failure.

Seeds: one ``numpy.random.Generator`` per flight draws the launch perturbation first, then
the sensor biases and noise, so a seed fixes the whole flight.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from groundstation.errors import HilError
from groundstation.fileio import write_atomic
from groundstation.hil import onboard_log
from groundstation.hil.analysis import LateralTracking, Tracking, lateral_tracking, tracking
from groundstation.hil.fcproc import FcProcess
from groundstation.hil.ground import GroundSession, SyncLink, WaitHeartbeat
from groundstation.hil.launch_profile import HandLaunch, LaunchSpread, perturbed, perturbed_roll
from groundstation.hil.lockstep import LockstepDriver, TickRecord
from groundstation.hil.model import PlantModel, planning_model
from groundstation.hil.plant import Plant
from groundstation.hil.plant3d import Plant3D, planning_model_3d
from groundstation.hil.port import FdPort
from groundstation.hil.reference import Reference
from groundstation.hil.sensors import SensorModel, SensorParams
from groundstation.hil.vehicle import HAND_HEIGHT_M, Vehicle
from groundstation.link import commands
from groundstation.link.client import STAGED_PATH
from groundstation.link.ftp import FtpUpload
from groundstation.link.params import ParamReadAll, ParamWrite
from groundstation.telemetry.tlog import TlogWriter
from protocols.hil import TELEMETRY_BAUD
from protocols.wire import Fault

FC_STATE_NAMES = {0: "BOOT", 1: "IDLE", 2: "REFERENCE_LOADED", 3: "ARMED", 4: "FLYING",
                  5: "DONE", 6: "ABORT"}  # fmt: skip


@dataclass(frozen=True)
class FlightConfig:
    seed: int = 0
    spread: LaunchSpread = field(default_factory=LaunchSpread)
    sensors: SensorParams = field(default_factory=SensorParams)
    speed_ms: float = 9.0
    throw_duration_s: float = 0.10
    delay_s: float = 0.30  # held still after the arm ACK, before the throw
    hand_height_m: float = HAND_HEIGHT_M
    after_s: float = 2.0  # flown on after the reference's end (throttle cut) at most
    trigger_timeout_s: float = 2.0
    setup_timeout_s: float = 60.0  # virtual seconds to get from boot to armed
    reply_timeout_s: float = 2.0
    b2fc: tuple[str, ...] | None = None
    integrator: str = "auto"
    #: added to a lateral reference's launch bank (its first roll sample), deg
    roll_offset_deg: float = 0.0
    #: parameters set on the flight computer before the upload (PARAM_SET, confirmed by the
    #: echo), as (name, value) pairs in the parameter's wire units, e.g. (("LAT_KP_ROLL", 0),)
    fc_params: tuple[tuple[str, int], ...] = ()


@dataclass(frozen=True)
class FlightResult:
    seed: int
    launch: HandLaunch
    outcome: str  # "landed", "time limit", "trigger never fired"
    fc_state: str  # last state the flight computer reported
    armed_at_s: float | None
    release_s: float | None
    trigger_s: float | None  # virtual time of the first tick with throttle on
    fc_trigger_time_ms: int | None  # the flight computer's own B2_FC_STATUS.trigger_time_ms
    landed_s: float | None
    tracking: Tracking
    servo_end_stop_s: float  # time with a servo command at 1000 or 2000 us
    servo_rate_limit_s: float  # time a servo was rate limited
    telemetry_frames: int
    telemetry_lost: int  # FC frames missing from the sequence numbers
    fc_tx_dropped: int  # frames the FC's TX queue dropped (B2_FC_STATUS)
    fc_faults: int  # the flight computer's latched B2_FAULT bits (B2_FC_STATUS.faults)
    throttle_max: float
    sim_s: float
    wall_s: float  # the lockstep loop: both processes, pty links, tlog recording
    total_wall_s: float  # also starting and stopping b2fc
    fc_wait_s: float  # of wall_s, waiting for the flight computer's answers
    integrator: str
    tlog: str | None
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


_PLANTS: dict[tuple[str, str], Plant] = {}
_PLANTS_3D: dict[str, Plant3D] = {}


def shared_plant(model: PlantModel | None = None, integrator: str = "auto") -> Plant:
    """One plant per process and model (building and compiling it is the slow part); the
    default is the planner's longitudinal model with its default parameters."""
    key = (model.name if model else "default", integrator)
    if key not in _PLANTS:
        _PLANTS[key] = Plant(model or planning_model(), integrator=integrator)
    return _PLANTS[key]


def shared_plant_3d(integrator: str = "auto") -> Plant3D:
    """The 3D plant (the planner's 12-DoF model, default parameters), one per process."""
    if integrator not in _PLANTS_3D:
        _PLANTS_3D[integrator] = Plant3D(planning_model_3d(), integrator=integrator)
    return _PLANTS_3D[integrator]


def plant_for(ref: Reference, integrator: str = "auto") -> Plant | Plant3D:
    """The plant a reference is flown on: the 3D one for a lateral reference (the banked
    turn), the longitudinal one for a launch (its flights and figures as they were)."""
    return shared_plant_3d(integrator) if ref.lateral else shared_plant(integrator=integrator)


def _setup_steps(ref: Reference, cfg: FlightConfig) -> list[tuple[str, object]]:
    sets = [(f"param {name}", ParamWrite(name, value)) for name, value in cfg.fc_params]
    return [
        ("heartbeat", WaitHeartbeat(timeout_s=10.0)),
        ("params", ParamReadAll()),
        *sets,
        ("upload", FtpUpload(ref.data, STAGED_PATH, baud=TELEMETRY_BAUD)),
        ("activate", commands.activate_reference(ref.identity)),
        ("arm", commands.arm(True)),
    ]


class _Flight:
    """The mutable state of one flight while it runs (see :func:`fly`)."""

    def __init__(self, ref: Reference, cfg: FlightConfig, plant: Plant | Plant3D) -> None:
        self.ref, self.cfg = ref, cfg
        rng = np.random.default_rng(cfg.seed)
        roll = ref.launch_roll_rad + math.radians(cfg.roll_offset_deg)
        nominal = HandLaunch(
            ref.launch_angle_rad, cfg.speed_ms, cfg.throw_duration_s, cfg.delay_s, roll
        )
        self.launch = perturbed(nominal, cfg.spread, rng)
        if plant.lateral:  # from a child stream: rng's own draws stay those of a launch
            self.launch = perturbed_roll(self.launch, cfg.spread, rng.spawn(1)[0])
        self.sensors = SensorModel(
            cfg.sensors, rng, gravity=plant.gravity, release_height_m=cfg.hand_height_m
        )
        plant.set_state(plant.rest_state())
        self.vehicle = Vehicle(plant, self.launch, hand_height_m=cfg.hand_height_m)
        self.armed_at: float | None = None
        self.trigger_s: float | None = None
        self.flown = 0  # ticks of the flight itself

    def on_step_done(self, name: str, _result: object) -> None:
        if name == "arm":
            self.armed_at = self.vehicle.t
            self.vehicle.schedule_throw(self.vehicle.t + self.launch.delay_s)

    def finished(self) -> str | None:
        v, cfg = self.vehicle, self.cfg
        if v.landed_at is not None:
            return "landed"
        if self.trigger_s is not None:
            if v.t >= self.trigger_s + self.ref.duration_s + cfg.after_s:
                return "time limit"
        elif v.release is not None and v.t >= v.release.t_s + cfg.trigger_timeout_s:
            return "trigger never fired"
        if self.armed_at is None and v.t >= cfg.setup_timeout_s:
            raise HilError(
                f"the flight computer was not armed after {cfg.setup_timeout_s:g} s of setup"
            )
        return None


def _scratch_dir() -> str | None:
    """Where a flight's throwaway flash directory goes: RAM (``/dev/shm``) when there is
    one, so the flight computer's atomic flash writes (fsync) cost nothing; else the
    default temporary directory."""
    shm = Path("/dev/shm")
    return str(shm) if shm.is_dir() and os.access(shm, os.W_OK | os.X_OK) else None


def fly(
    ref: Reference,
    cfg: FlightConfig | None = None,
    *,
    log_path: str | Path | None = None,
    plant: Plant | Plant3D | None = None,
    on_started: Callable[[FcProcess], None] | None = None,
    on_tick: Callable[[TickRecord], None] | None = None,
    flash_dir: str | Path | None = None,
    flight_log: str | Path | None = None,
) -> FlightResult:
    """Fly ``ref`` once in HIL (see the module docstring); raises HilError on failures.

    ``on_started(fc)`` is called once ``b2fc`` is ready and ``on_tick(record)`` after every
    tick (the terminal UI's live view, tests that interfere with a flight). ``flash_dir``
    keeps the flight computer's flash (its on-board flight log in ``log/``) there instead of
    in a throwaway directory; ``flight_log`` downloads the flight computer's log of the
    flight by FTP after it (:mod:`onboard_log`) and writes it there.
    """
    cfg = cfg or FlightConfig()
    plant = plant or plant_for(ref, cfg.integrator)
    fl = _Flight(ref, cfg, plant)
    total0 = time.perf_counter()
    with ExitStack() as stack:
        flash = (
            str(flash_dir)
            if flash_dir is not None
            else stack.enter_context(
                tempfile.TemporaryDirectory(prefix="b2fc-flash-", dir=_scratch_dir())
            )
        )
        fc = stack.enter_context(FcProcess(flash, command=list(cfg.b2fc) if cfg.b2fc else None))
        recorder = None
        if log_path is not None:
            recorder = stack.enter_context(TlogWriter(log_path, exclusive=False))
        if on_started is not None:
            on_started(fc)
        hil = stack.enter_context(FdPort(fc.hil_path))
        tel = stack.enter_context(FdPort(fc.telemetry_path))
        link = SyncLink(tel, recorder=recorder)
        session = GroundSession(link, _setup_steps(ref, cfg))  # type: ignore[arg-type]
        session.on_done = fl.on_step_done
        driver = LockstepDriver(
            hil, fl.vehicle, fl.sensors, after_tick=session.on_tick,
            reply_timeout_s=cfg.reply_timeout_s, temperature_c=cfg.sensors.temperature_c,
        )  # fmt: skip
        outcome = None
        wall0 = time.perf_counter()
        try:
            while outcome is None:
                rec = driver.step()
                if on_tick is not None:
                    on_tick(rec)
                if fl.trigger_s is None and rec.act.throttle > 0.0:
                    fl.trigger_s = rec.time_usec / 1e6 - driver.start_us / 1e6
                outcome = fl.finished()
            wall = time.perf_counter() - wall0
            fl.flown = len(driver.records)
            if flight_log is not None:  # ticks on, the vehicle on the floor or falling
                write_atomic(flight_log, onboard_log.fetch(driver, session))
        except HilError as exc:
            code = fc.proc.poll() if fc.proc is not None else None
            tail = fc.stderr_tail(4)
            detail = f" (b2fc exit code {code})" if code is not None else ""
            raise HilError(f"{exc}{detail}{': ' + tail if tail else ''}") from exc
    times = (wall, time.perf_counter() - total0)
    return _result(fl, driver, session, outcome, times, plant, log_path)


def _result(  # noqa: PLR0917
    fl: _Flight,
    driver: LockstepDriver,
    session: GroundSession,
    outcome: str,
    times: tuple[float, float],
    plant: Plant | Plant3D,
    log_path: str | Path | None,
) -> FlightResult:
    recs = driver.records[: fl.flown]  # not the ticks of a download after the flight
    t = np.array([(r.time_usec - driver.start_us) / 1e6 for r in recs])
    tr = [r.sample.truth for r in recs]
    pitch = np.array([x.pitch for x in tr])
    pz = np.array([x.pz for x in tr])
    # altitude as the flight computer zeroes it: above the hand before the throw
    alt = pz - fl.launch.start_position[1]
    thr = np.array([r.act.throttle for r in recs])
    roll = np.array([x.roll for x in tr])
    yaw = np.array([x.yaw for x in tr])
    flap_period_s = 2 * math.pi / fl.vehicle.plant.omega_nominal
    lateral = None
    if fl.ref.lateral:
        lateral = lateral_tracking(
            fl.ref, t, roll, yaw, t_trigger=fl.trigger_s, t_end=fl.vehicle.landed_at,
            flap_period_s=flap_period_s,
        )  # fmt: skip
    dt = driver.tick_us / 1e6
    status = session.observer.status
    v = fl.vehicle
    return FlightResult(
        seed=fl.cfg.seed,
        launch=fl.launch,
        outcome=outcome,
        fc_state=FC_STATE_NAMES.get(status.state, str(status.state)) if status else "unknown",
        armed_at_s=fl.armed_at,
        release_s=None if v.release is None else v.release.t_s,
        trigger_s=fl.trigger_s,
        fc_trigger_time_ms=status.trigger_time_ms if status and status.trigger_time_ms else None,
        landed_s=v.landed_at,
        tracking=tracking(
            fl.ref,
            t,
            pitch,
            alt,
            t_trigger=fl.trigger_s,
            t_end=v.landed_at,
            flap_period_s=flap_period_s,
        ),
        servo_end_stop_s=dt * sum(1 for r in recs if r.act.saturated),
        servo_rate_limit_s=dt * sum(r.servo_rate_sat for r in recs),
        telemetry_frames=session.link.codec.stats.frames,
        telemetry_lost=session.link.lost_frames(),
        fc_tx_dropped=status.tx_dropped if status else 0,
        fc_faults=status.faults if status else 0,
        throttle_max=float(thr.max()) if thr.size else 0.0,
        sim_s=float(t[-1] + dt) if t.size else 0.0,
        wall_s=times[0],
        total_wall_s=times[1],
        fc_wait_s=driver.wait_s,
        integrator=plant.integrator,
        tlog=None if log_path is None else str(log_path),
        t=t,
        pitch=pitch,
        pitch_meas=np.array([r.sample.pitch_meas for r in recs]),
        px=np.array([x.px for x in tr]),
        pz=pz,
        alt=alt,
        tail=np.array([x.tail for x in tr]),
        throttle=thr,
        roll=roll,
        yaw=yaw,
        py=np.array([x.py for x in tr]),
        lateral=lateral,
    )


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
        f"{res.total_wall_s:.2f} s with b2fc start and stop)",
    ]
    if res.tlog:
        lines.append(f"log: {res.tlog}")
    return "\n".join(lines)
