"""An interactive HIL plant: ``b2fc`` on ptys and the plant ticking at host speed.

For the terminal UI's HIL mode: the UI connects its own telemetry
:class:`~groundstation.link.connection.Connection` to :attr:`RealtimePlant.telemetry_path`
(params, upload, arm, as on the bench) while the plant runs in lockstep on the HIL link in a
background thread, paced to the host clock. :meth:`RealtimePlant.throw` throws the hand
launch; after landing the vehicle lies on the floor and the plant keeps ticking (so the
flight computer never sees its sensors stop); :meth:`RealtimePlant.new_launch` puts a fresh
vehicle in the hand. :meth:`RealtimePlant.wait_for` blocks until a condition on the plant
holds, checked after every tick (no polling). A failure of the plant thread (the flight
computer died) is kept in :attr:`RealtimePlant.error` and re-raised by
:meth:`RealtimePlant.stop` (and by :meth:`RealtimePlant.wait_for`).
"""

from __future__ import annotations

import tempfile
import threading
from collections.abc import Callable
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
        self._ticked = threading.Condition()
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
        with self._ticked:
            self._ticked.notify_all()

    def _run(self) -> None:
        assert self.driver is not None
        try:
            while not self._stop.is_set():
                self.driver.run_realtime(self._stop, speed=self.speed, until_landed=False)
        except BaseException as exc:  # kept for stop(); the UI polls .error
            self.error = exc
        finally:
            with self._ticked:
                self._ticked.notify_all()

    def wait_for(self, condition: Callable[[LockstepDriver], bool], timeout: float) -> bool:
        """Block until ``condition(driver)`` holds, checked now and after every plant tick
        (the plant waits while it is checked), or ``timeout`` host seconds pass (then False).
        Raises :class:`HilError` if the plant thread failed or stopped meanwhile."""
        if self.driver is None:
            raise HilError("the HIL plant is not running")
        driver = self.driver

        def done() -> bool:
            return self.error is not None or not self._running() or condition(driver)

        with self._ticked:
            met = self._ticked.wait_for(done, timeout)
        if self.error is not None:
            raise HilError(f"the HIL plant failed: {self.error}") from self.error
        if not self._running():
            raise HilError("the HIL plant stopped")
        return bool(met)

    def _running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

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
