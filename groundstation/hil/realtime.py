"""An interactive HIL plant: ``b2fc`` on ptys and the plant ticking at host speed.

For the terminal UI's HIL mode: the UI connects its own telemetry
:class:`~groundstation.link.connection.Connection` to :attr:`RealtimePlant.telemetry_path`
(params, upload, arm, as on the bench) while the plant runs in lockstep on the HIL link in a
background thread, paced to the host clock. :meth:`RealtimePlant.throw` throws the hand
launch; after landing the vehicle lies on the floor and the plant keeps ticking (so the
flight computer never sees its sensors stop); :meth:`RealtimePlant.new_launch` puts a fresh
vehicle in the hand. A failure of the plant thread (the flight computer died) is kept in
:attr:`RealtimePlant.error` and re-raised by :meth:`RealtimePlant.stop`.
"""

from __future__ import annotations

import tempfile
import threading
from pathlib import Path

import numpy as np

from groundstation.errors import HilError
from groundstation.hil.fcproc import FcProcess
from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.lockstep import LockstepDriver
from groundstation.hil.plant import Plant
from groundstation.hil.port import FdPort
from groundstation.hil.sensors import SensorModel, SensorParams
from groundstation.hil.vehicle import Vehicle


class RealtimePlant:
    def __init__(
        self,
        plant: Plant,
        launch: HandLaunch,
        *,
        seed: int = 0,
        sensors: SensorParams | None = None,
        flash_dir: str | Path | None = None,
        b2fc: list[str] | None = None,
        speed: float = 1.0,
    ) -> None:
        self.plant, self.launch, self.speed = plant, launch, speed
        self._tmp = None if flash_dir else tempfile.TemporaryDirectory(prefix="b2fc-flash-")
        flash = Path(flash_dir) if flash_dir else Path(self._tmp.name)  # type: ignore[union-attr]
        self.fc = FcProcess(flash, command=b2fc)
        self._rng = np.random.default_rng(seed)
        self._sensor_params = sensors or SensorParams()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._pending: HandLaunch | None = None
        self._lock = threading.Lock()
        self.error: BaseException | None = None
        self.driver: LockstepDriver | None = None
        self._hil: FdPort | None = None

    @property
    def telemetry_path(self) -> str:
        return self.fc.telemetry_path

    def start(self) -> RealtimePlant:
        self.fc.start()
        try:
            self._hil = FdPort(self.fc.hil_path)
            self.plant.set_state(np.zeros(self.plant.x.size))
            vehicle = Vehicle(self.plant, self.launch)
            sensors = SensorModel(self._sensor_params, self._rng)
            self.driver = LockstepDriver(self._hil, vehicle, sensors, after_tick=self._tick)
        except BaseException:
            self.fc.stop()
            raise
        self._thread = threading.Thread(target=self._run, name="hil-plant", daemon=True)
        self._thread.start()
        return self

    def _tick(self, _now_us: int) -> None:
        with self._lock:
            launch, self._pending = self._pending, None
        if launch is not None and self.driver is not None:
            self.plant.set_state(np.zeros(self.plant.x.size))
            self.driver.vehicle = Vehicle(self.plant, launch)

    def _run(self) -> None:
        assert self.driver is not None
        try:
            while not self._stop.is_set():
                self.driver.run_realtime(self._stop, speed=self.speed, until_landed=False)
        except BaseException as exc:  # kept for stop(); the UI polls .error
            self.error = exc

    def throw(self) -> None:
        if self.driver is None:
            raise HilError("the HIL plant is not running")
        self.driver.request_throw()

    def new_launch(self, launch: HandLaunch | None = None) -> None:
        """A fresh vehicle in the hand at the next tick (the same launch by default)."""
        with self._lock:
            self._pending = launch or self.launch
        if self.driver is not None:
            self.driver.clear_throw()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self._hil is not None:
            self._hil.close()
        self.fc.stop()
        if self._tmp is not None:
            self._tmp.cleanup()
        if self.error is not None and not isinstance(self.error, HilError | KeyboardInterrupt):
            raise HilError(f"the HIL plant failed: {self.error}") from self.error
        if isinstance(self.error, HilError):
            raise self.error

    def __enter__(self) -> RealtimePlant:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
