"""One HIL flight, end to end: the flight computer made ready over telemetry, flown in lockstep.

Sequence (all on the virtual clock):

1. the reference is checked locally (before anything is started);
2. the flight flies on a :class:`~groundstation.hil.session.HilSession`: one given by the
   caller (a ``b2fc`` kept across flights, :mod:`groundstation.campaign`), or one started for
   this flight alone (``b2fc --pty --hil-pty --lockstep --flash <tmp>``, :mod:`fcproc`);
3. **setup**, the vehicle held still in the hand, sensed with noise of its own: the session
   gets the flight computer ready (heartbeat, parameters, FTP upload, activation; or, when it
   flew before, a reboot) and sets the flight's parameters. A refused reference is raised
   here, before any throw;
4. **flight epoch**: from here the flight is a function of its seed and inputs alone. The
   plant's state is reset, the vehicle is put in the hand again and the flight's own sensors
   (biases drawn with the launch) take over; after ``settle_s`` (longer than the flight
   computer's barometer window, so nothing it filtered during setup is left) the ground
   arms, and ``delay_s`` after the arm command the hand throws. A refused arming is raised.
   The flight computer's trigger starts the reference (the first tick with throttle on is the
   trigger as the plant sees it);
5. the flight ends when the vehicle reaches the floor, or at the time limit: the reference's
   end plus ``after_s``, or ``trigger_timeout_s`` after release when the trigger never fired.
   The plant then ticks on (those ticks are not part of the result) until the flight
   computer's verdict has reached the ground: its DONE or ABORT status, which trails its
   state by a tick or two of telemetry;
6. a ``b2fc`` started for this flight is stopped (end of stdin, SIGTERM, SIGKILL) whatever
   happened; the ``.tlog`` keeps every record written up to the end or the failure.

Times in the result count from the flight epoch, so a flight on a kept ``b2fc`` and the same
flight on a fresh one give the same result (``tests/hil/test_session.py``); what the setup
took shows in ``total_wall_s`` and the ``.tlog``.

Seeds: one ``numpy.random.Generator`` per flight draws the launch perturbation first, then
the sensor biases and noise, so a seed fixes the whole flight (setup noise comes from a
second generator of the same seed).

The flight's inputs are :class:`FlightConfig`; what it gave, and its summary, are in
:mod:`groundstation.hil.flight_result`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from groundstation.fileio import write_atomic
from groundstation.hil import onboard_log
from groundstation.hil.analysis import lateral_tracking, tracking
from groundstation.hil.fcproc import FcProcess
from groundstation.hil.flight_result import FlightResult
from groundstation.hil.launch_profile import HandLaunch, LaunchSpread, perturbed, perturbed_roll
from groundstation.hil.lockstep import TickRecord
from groundstation.hil.model import PlantModel, planning_model
from groundstation.hil.plant import Plant
from groundstation.hil.plant3d import Plant3D, planning_model_3d
from groundstation.hil.reference import Reference
from groundstation.hil.sensors import SensorModel, SensorParams
from groundstation.hil.session import HilSession
from groundstation.hil.vehicle import HAND_HEIGHT_M, Vehicle
from groundstation.link import commands
from groundstation.link.b2_messages import B2FcStatus
from protocols.wire import FcState

_FINAL = (FcState.DONE, FcState.ABORT)


@dataclass(frozen=True)
class FlightConfig:
    seed: int = 0
    spread: LaunchSpread = field(default_factory=LaunchSpread)
    sensors: SensorParams = field(default_factory=SensorParams)
    speed_ms: float = 9.0
    angle_offset_deg: float = 0.0  # launch angle: the reference's first pitch plus this
    throw_duration_s: float = 0.10
    delay_s: float = 0.30  # held still after the arm command, before the throw
    settle_s: float = 0.30  # held still after the flight epoch, before the arm command
    hand_height_m: float = HAND_HEIGHT_M
    after_s: float = 2.0  # flown on after the reference's end (throttle cut) at most
    trigger_timeout_s: float = 2.0
    setup_timeout_s: float = 60.0  # virtual seconds to get the flight computer ready
    reply_timeout_s: float = 2.0
    b2fc: tuple[str, ...] | None = None
    integrator: str = "auto"
    #: added to a lateral reference's launch bank (its first roll sample), deg
    roll_offset_deg: float = 0.0
    #: flight computer parameters set for this flight (PARAM_SET, confirmed by the echo;
    #: every other parameter as the flight computer came), as (name, value) pairs in
    #: engineering units (REAL32), sorted by name, e.g. (("LAT_KP_ROLL", 0.0),)
    fc_params: tuple[tuple[str, float], ...] = ()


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


class _Flight:
    """The mutable state of one flight while it runs (see :func:`fly`)."""

    def __init__(self, ref: Reference, cfg: FlightConfig, plant: Plant | Plant3D) -> None:
        self.ref, self.cfg, self.plant = ref, cfg, plant
        rng = np.random.default_rng(cfg.seed)
        angle = ref.launch_angle_rad + math.radians(cfg.angle_offset_deg)
        roll = ref.launch_roll_rad + math.radians(cfg.roll_offset_deg)
        nominal = HandLaunch(angle, cfg.speed_ms, cfg.throw_duration_s, cfg.delay_s, roll)
        self.launch = perturbed(nominal, cfg.spread, rng)
        if plant.lateral:  # from a child stream: rng's own draws stay those of a launch
            self.launch = perturbed_roll(self.launch, cfg.spread, rng.spawn(1)[0])
        self.sensors = self._sensor_model(rng)
        self.vehicle = self._in_hand()  # replaced at the epoch
        self.epoch_us = 0
        self.armed_at: float | None = None
        self.trigger_s: float | None = None
        self.end_tick = 0  # records of the flight; after it, ticks only await the verdict

    def _sensor_model(self, rng: np.random.Generator) -> SensorModel:
        cfg = self.cfg
        gravity = self.plant.gravity
        return SensorModel(cfg.sensors, rng, gravity=gravity, release_height_m=cfg.hand_height_m)

    def _in_hand(self) -> Vehicle:
        self.plant.set_state(self.plant.rest_state())
        return Vehicle(self.plant, self.launch, hand_height_m=self.cfg.hand_height_m)

    def standby(self) -> tuple[Vehicle, SensorModel]:
        """The vehicle in the hand during setup, sensed with noise of its own."""
        return self.vehicle, self._sensor_model(np.random.default_rng((self.cfg.seed, 1)))

    def begin(self) -> tuple[Vehicle, SensorModel]:
        """The flight epoch: the plant and the vehicle as at the start, the flight's sensors."""
        self.vehicle = self._in_hand()
        return self.vehicle, self.sensors

    def on_step_done(self, name: str, _result: object) -> None:
        if name == "arm":
            self.armed_at = self.vehicle.t

    def verdict_heard(self, status: B2FcStatus | None) -> bool:
        """Whether the flight computer's own end of the flight has reached the ground: its
        status after the trigger is DONE or ABORT (the report trails the state by a tick or
        two of telemetry), or the trigger never fired (then it is still ARMED), or the time
        limit has passed (a vehicle that landed early while the reference still ran)."""
        if self.trigger_s is None:
            return True
        if status is not None and status.state in _FINAL:
            return True
        return self.vehicle.t >= self.trigger_s + self.ref.duration_s + self.cfg.after_s

    def finished(self) -> str | None:
        v, cfg = self.vehicle, self.cfg
        if v.landed_at is not None:
            return "landed"
        if self.trigger_s is not None:
            if v.t >= self.trigger_s + self.ref.duration_s + cfg.after_s:
                return "time limit"
        elif v.release is not None and v.t >= v.release.t_s + cfg.trigger_timeout_s:
            return "trigger never fired"
        return None


def fly(
    ref: Reference,
    cfg: FlightConfig | None = None,
    *,
    log_path: str | Path | None = None,
    plant: Plant | Plant3D | None = None,
    session: HilSession | None = None,
    on_started: Callable[[FcProcess], None] | None = None,
    on_tick: Callable[[TickRecord], None] | None = None,
    flight_log: str | Path | None = None,
) -> FlightResult:
    """Fly ``ref`` once in HIL (see the module docstring); raises HilError on failures.

    ``session``: fly on this flight computer (kept across flights); without one, a ``b2fc``
    is started for this flight and stopped after it. ``on_started(fc)`` is called once that
    ``b2fc`` is ready and ``on_tick(record)`` after every tick, setup included (the terminal
    UI's live view, tests that interfere with a flight). ``flight_log``: after the flight,
    download the flight computer's own log of it by FTP (:mod:`onboard_log`) to this file.
    """
    cfg = cfg or FlightConfig()
    plant = plant or plant_for(ref, cfg.integrator)
    if session is None:
        total0 = time.perf_counter()
        own = HilSession(command=cfg.b2fc, reply_timeout_s=cfg.reply_timeout_s,
                         setup_timeout_s=cfg.setup_timeout_s)  # fmt: skip
        with own:
            if on_started is not None:
                assert own.fc is not None
                on_started(own.fc)
            res = fly(ref, cfg, log_path=log_path, plant=plant, session=own, on_tick=on_tick,
                      flight_log=flight_log)  # fmt: skip
        return replace(res, total_wall_s=time.perf_counter() - total0)
    total0 = time.perf_counter()
    fl = _Flight(ref, cfg, plant)
    with session.recording(log_path):
        session.hold(*fl.standby())
        session.prepare(ref, dict(cfg.fc_params), on_tick=on_tick)
        fl.epoch_us = session.hold(*fl.begin())
        link, ground, driver = session.link, session.ground, session.driver
        assert link is not None and ground is not None and driver is not None
        st0 = ground.observer.status
        health0 = (link.codec.stats.frames, link.lost_frames(), st0.tx_dropped if st0 else 0)
        ground.on_done = fl.on_step_done
        settle_ticks = round(cfg.settle_s * 1e6 / driver.tick_us)
        outcome = None
        wall0 = time.perf_counter()
        while outcome is None:
            if len(driver.records) == settle_ticks:  # arm, then the throw delay_s later
                ground.add("arm", commands.arm(True))
                fl.vehicle.schedule_throw(fl.vehicle.t + fl.launch.delay_s)
            rec = session.tick()
            if on_tick is not None:
                on_tick(rec)
            if fl.trigger_s is None and rec.act.throttle > 0.0:
                fl.trigger_s = (rec.time_usec - fl.epoch_us) / 1e6
            if len(driver.records) > settle_ticks:
                outcome = fl.finished()
        fl.end_tick = len(driver.records)
        while not fl.verdict_heard(ground.observer.status):  # the flight computer's word on it
            rec = session.tick()
            if on_tick is not None:
                on_tick(rec)
        wall = time.perf_counter() - wall0
        ground.on_done = None
        st = ground.observer.status
        health = (link.codec.stats.frames - health0[0], link.lost_frames() - health0[1],
                  (st.tx_dropped if st else 0) - health0[2])  # fmt: skip
        if flight_log is not None:  # ticks on, the vehicle on the floor or still falling
            write_atomic(flight_log, onboard_log.fetch(session, on_tick=on_tick))
    times = (wall, time.perf_counter() - total0)
    return _result(fl, session, outcome, times, health, log_path)


def _result(  # noqa: PLR0917
    fl: _Flight,
    session: HilSession,
    outcome: str,
    times: tuple[float, float],
    health: tuple[int, int, int],
    log_path: str | Path | None,
) -> FlightResult:
    driver, ground = session.driver, session.ground
    assert driver is not None and ground is not None
    recs = driver.records[: fl.end_tick]
    t = np.array([(r.time_usec - fl.epoch_us) / 1e6 for r in recs])
    tr = [r.sample.truth for r in recs]
    pitch = np.array([x.pitch for x in tr])
    pz = np.array([x.pz for x in tr])
    # altitude as the flight computer zeroes it: above the hand before the throw
    alt = pz - fl.launch.start_position[1]
    thr = np.array([r.act.throttle for r in recs])
    roll = np.array([x.roll for x in tr])
    yaw = np.array([x.yaw for x in tr])
    v = fl.vehicle
    flap_period_s = 2 * math.pi / v.plant.omega_nominal
    lateral = None
    if fl.ref.lateral:
        lateral = lateral_tracking(
            fl.ref, t, roll, yaw, t_trigger=fl.trigger_s, t_end=v.landed_at,
            flap_period_s=flap_period_s,
        )  # fmt: skip
    dt = driver.tick_us / 1e6
    status = ground.observer.status
    plant = fl.plant
    return FlightResult(
        seed=fl.cfg.seed,
        launch=fl.launch,
        outcome=outcome,
        fc_state=FcState.name_of(status.state) if status else "unknown",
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
        telemetry_frames=health[0],
        telemetry_lost=health[1],
        fc_tx_dropped=health[2],
        fc_faults=status.faults if status else 0,
        throttle_max=float(thr.max()) if thr.size else 0.0,
        sim_s=float(t[-1] + dt) if t.size else 0.0,
        wall_s=times[0],
        total_wall_s=times[1],
        fc_wait_s=driver.wait_s,
        integrator=plant.integrator,
        tlog=None if log_path is None else str(log_path),
        fc_texts=tuple(text for _, text in ground.observer.texts),
        epoch_s=fl.epoch_us / 1e6,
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
