"""The interactive HIL session behind ``b2gs tui --hil``.

``b2fc --pty --hil-pty --lockstep`` is started as a child process (``groundstation.hil``'s
:class:`FcProcess`); the plant simulator ticks it in lockstep, paced on the host clock (real
time), in a thread of its own. The vehicle sits in the hand at the active reference's launch
pitch (and, for a banked turn, its first roll) until the user throws it
(:meth:`HilSession.throw`); after it lands, a fresh vehicle is put back in the hand so the
next flight can follow (at once when it is thrown again sooner); a throw while it is still
in the air is refused, never dropped. The plant is the one ``b2gs hil`` flies the reference on
(:func:`groundstation.hil.flight.plant_for`): the 3D plant for a reference with roll and yaw
channels, the longitudinal one for a launch. The ground station talks to the flight computer
over the telemetry pty like it would over USB.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from groundstation.errors import HilError
from groundstation.hil.fcproc import FcProcess
from groundstation.hil.flight import plant_for, shared_plant
from groundstation.hil.launch_profile import PAPER_SPEED_MS, HandLaunch
from groundstation.hil.lockstep import LockstepDriver
from groundstation.hil.plant import Plant
from groundstation.hil.plant3d import Plant3D
from groundstation.hil.port import FdPort
from groundstation.hil.reference import Reference, from_bytes
from groundstation.hil.sensors import SensorModel, SensorParams
from groundstation.hil.vehicle import HAND_HEIGHT_M, Vehicle
from protocols.hil import TICK_US

log = logging.getLogger(__name__)

LANDED_HOLD_S = 1.0  # virtual seconds on the floor before a new vehicle is in the hand
MAX_LAG_S = 0.5  # further behind real time than this: stop catching up, re-anchor the pace
KEEP_RECORDS = 16  # tick records the driver keeps (an interactive session runs for hours)


class HilSession:
    def __init__(
        self,
        flash_dir: Path,
        *,
        command: tuple[str, ...] | None = None,
        on_error: Callable[[str], None],
        speed_ms: float = PAPER_SPEED_MS,
        seed: int = 0,
    ) -> None:
        self.fc = FcProcess(flash_dir, command=list(command) if command else None)
        self.on_error = on_error
        self.speed_ms = speed_ms
        self.seed = seed
        self.reference: Reference | None = None  # the active one, as the plant holds it
        self.flights = 0
        self.ticks = 0
        self._stop = threading.Event()
        self._throw = threading.Event()
        self._new_reference: Reference | None = None
        self._thread: threading.Thread | None = None
        self._port: FdPort | None = None
        self.driver: LockstepDriver | None = None

    @property
    def telemetry_path(self) -> str:
        return self.fc.telemetry_path

    def start(self) -> None:
        """Start ``b2fc`` and the plant (raises HilError when either cannot start)."""
        self.fc.start()
        try:
            plant = self._plant()
            self._port = FdPort(self.fc.hil_path)
            rng = np.random.default_rng(self.seed)
            sensors = SensorModel(
                SensorParams(), rng, gravity=plant.gravity, release_height_m=HAND_HEIGHT_M
            )
            self.driver = LockstepDriver(self._port, self._vehicle(), sensors)
        except BaseException:
            self.stop()
            raise
        self._thread = threading.Thread(target=self._run, name="hil-lockstep", daemon=True)
        self._thread.start()

    def _plant(self) -> Plant | Plant3D:
        return shared_plant() if self.reference is None else plant_for(self.reference)

    @property
    def plant_name(self) -> str:
        """``"3D"`` when the active reference is flown on the 3D plant, else ``"longitudinal"``."""
        return "3D" if self._plant().lateral else "longitudinal"

    def _vehicle(self) -> Vehicle:
        plant = self._plant()
        plant.set_state(plant.rest_state())
        ref = self.reference
        angle = 0.0 if ref is None else ref.launch_angle_rad
        roll = 0.0 if ref is None else ref.launch_roll_rad
        launch = HandLaunch(angle, self.speed_ms, 0.10, 0.0, roll)
        return Vehicle(plant, launch, hand_height_m=HAND_HEIGHT_M)

    # ------------------------------------------------------------------ requests (any thread)
    def set_reference(self, data: bytes, source: str) -> None:
        """The flight computer activated this reference: hold the vehicle at its launch pitch
        (and roll), on the plant it is flown on."""
        self._new_reference = from_bytes(data, source)

    def throw(self) -> None:
        """Throw the robot; one that has landed is picked up off the floor first. Refused
        while it is in the air."""
        if self._thread is None or not self._thread.is_alive():
            raise HilError("the HIL plant is not running (the flight computer stopped?)")
        if self.phase in ("throw", "free"):
            raise HilError(f"the robot is in the air ({self.phase}): throw it again once it lands")
        self._throw.set()

    @property
    def phase(self) -> str:
        return "stopped" if self.driver is None else self.driver.vehicle.phase

    # ------------------------------------------------------------------ the plant thread
    def _between_ticks(self, driver: LockstepDriver) -> None:
        vehicle = driver.vehicle
        new = self._new_reference
        if new is not None and vehicle.phase == "held" and vehicle.throw_at is None:
            self.reference, self._new_reference = new, None
            driver.vehicle = self._vehicle()
        elif vehicle.landed_at is not None and vehicle.t >= vehicle.landed_at + LANDED_HOLD_S:
            driver.vehicle = self._vehicle()
        if self._throw.is_set():
            self._throw.clear()
            if driver.vehicle.landed_at is not None:  # picked up off the floor, thrown at once
                driver.vehicle = self._vehicle()
            if driver.vehicle.throw_at is None:
                driver.vehicle.schedule_throw(driver.vehicle.t)
                self.flights += 1
        if len(driver.records) > 4 * KEEP_RECORDS:
            del driver.records[:-KEEP_RECORDS]

    def _run(self) -> None:
        driver = self.driver
        assert driver is not None
        period = TICK_US / 1e6
        t0 = time.monotonic()
        n = 0
        try:
            while not self._stop.is_set():
                self._between_ticks(driver)
                driver.step()
                self.ticks += 1
                n += 1
                delay = t0 + n * period - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
                elif -delay > MAX_LAG_S:
                    t0, n = time.monotonic(), 0
        except HilError as exc:
            if not self._stop.is_set():
                log.warning("HIL session stopped: %s", exc)
                self.on_error(str(exc))

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None
        if self._port is not None:
            self._port.close()
            self._port = None
        self.fc.stop()
