"""A HIL session: one ``b2fc`` and its two links kept across flights, as on a bench.

A flight costs what its flight costs only if the flight computer is not started, read out and
loaded for each one. :class:`HilSession` owns one ``b2fc`` (:mod:`fcproc`), the telemetry
link pumped once per tick (:mod:`ground`) and the lockstep driver on one virtual clock that
runs on from flight to flight. :meth:`HilSession.prepare` makes the flight computer ready for
the next flight the way a user at the bench would:

* the first time: wait for its heartbeat, read all its parameters, upload the reference by
  MAVLink FTP (CRC checked), activate it and see its identity in ``B2_FC_STATUS``;
* after a flight: disarm if it is still armed, reboot it (``MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN``,
  param1 = 1: parameters and the active reference are read back from its flash) and wait for
  the ``B2_FC_STATUS`` of the new boot (its uptime went back) with the reference active;
* then set the parameters whose value differs from what the flight computer holds.

What a flight then does is in :func:`groundstation.hil.flight.fly`; a flight's result does
not depend on which of the two ways its flight computer got ready (``flight.py``, "Flight
epoch"), which ``tests/hil/test_session.py`` checks flight for flight.

A failure of the flight computer (it stalled, exited, refused something) leaves the session
unusable (:attr:`HilSession.broken`); the campaign layer then starts a new one.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

from groundstation.errors import CommandRefused, HilError
from groundstation.hil.fcproc import FcProcess
from groundstation.hil.ground import GroundSession, Step, SyncLink, WaitFor, WaitHeartbeat
from groundstation.hil.lockstep import LockstepDriver, TickRecord
from groundstation.hil.port import FdPort
from groundstation.hil.reference import Reference
from groundstation.hil.sensors import SensorModel
from groundstation.hil.vehicle import Vehicle
from groundstation.link import commands
from groundstation.link.b2_messages import B2FcStatus
from groundstation.link.commands import CommandService
from groundstation.link.ftp import FtpUpload
from groundstation.link.params import CONFIRM_TOLERANCE, Param, ParamReadAll, ParamWrite
from groundstation.telemetry.tlog import TlogWriter
from protocols.hil import TELEMETRY_BAUD
from protocols.wire import STAGED_PATH, FcState, MavCmd

#: Virtual seconds the flight computer may take to come back from a reboot with its table.
REBOOT_TIMEOUT_S = 2.0


class UnknownParameter(HilError, KeyError):
    """A parameter the flight computer does not have."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def wait_status(accept: Callable[[B2FcStatus], bool], what: str, timeout_s: float
                ) -> WaitFor[B2FcStatus]:  # fmt: skip
    """The first ``B2_FC_STATUS`` that ``accept`` takes (LinkTimeout naming the last one)."""

    def describe(s: B2FcStatus) -> str:
        return f"{FcState.name_of(s.state)}, table 0x{s.ref_id:08x}, up {s.time_boot_ms} ms"

    return WaitFor(B2FcStatus, what, timeout_s, accept, describe)


def reboot() -> CommandService:
    """``MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN(1)``: reboot the autopilot."""
    return CommandService(MavCmd.PREFLIGHT_REBOOT_SHUTDOWN, (1.0,))


class HilSession:
    """One ``b2fc`` (``b2fc`` command ``command``, default :func:`fcproc.default_command`)
    kept across flights; a context manager that always stops it."""

    def __init__(
        self,
        *,
        command: Sequence[str] | None = None,
        reply_timeout_s: float = 2.0,
        setup_timeout_s: float = 60.0,
    ) -> None:
        self.command = command
        self.reply_timeout_s = reply_timeout_s
        self.setup_timeout_s = setup_timeout_s
        self._stack = ExitStack()
        self.fc: FcProcess | None = None
        self.link: SyncLink | None = None
        self.ground: GroundSession | None = None
        self.driver: LockstepDriver | None = None
        self._hil: FdPort | None = None
        #: the flight computer's parameters as it holds them (read once, then as set), and
        #: as it came (a flight's parameters are these but for the ones it names)
        self.params: dict[str, Param] = {}
        self.initial: dict[str, Param] = {}
        self.identity: int | None = None  # the active reference's, once confirmed
        self.flights = 0  # prepared so far
        self.broken = False

    # ---- life ----------------------------------------------------------------------

    def start(self) -> HilSession:
        try:
            flash = self._stack.enter_context(
                tempfile.TemporaryDirectory(prefix="b2fc-flash-", dir=_scratch_dir())
            )
            self.fc = self._stack.enter_context(FcProcess(flash, command=self.command))
            self._hil = self._stack.enter_context(FdPort(self.fc.hil_path))
            tel = self._stack.enter_context(FdPort(self.fc.telemetry_path))
        except BaseException:
            self.close()
            raise
        self.link = SyncLink(tel)
        self.ground = GroundSession(self.link)
        return self

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> HilSession:
        if self.fc is None:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- ticking -------------------------------------------------------------------

    def hold(self, vehicle: Vehicle, sensors: SensorModel) -> int:
        """From the next tick the plant flies ``vehicle`` sensed by ``sensors`` (the hand
        holding it until it is thrown); returns that tick's ``time_usec``."""
        assert self._hil is not None and self.ground is not None
        obs = self.ground.observer
        obs.texts.clear()  # the ground keeps what it heard per flight, not per session
        obs.control.clear()
        if self.driver is None:
            self.driver = LockstepDriver(
                self._hil, vehicle, sensors, after_tick=self.ground.on_tick,
                reply_timeout_s=self.reply_timeout_s, temperature_c=sensors.p.temperature_c,
            )  # fmt: skip
            return self.driver.time_us
        self.driver.temperature_c = sensors.p.temperature_c
        return self.driver.begin(vehicle, sensors)

    def tick(self) -> TickRecord:
        """One lockstep tick (the ground's services pumped after it). A failure of the
        flight computer is a :class:`HilError` with its exit code and the tail of its stderr;
        the session is then :attr:`broken`."""
        assert self.driver is not None, "hold() a vehicle first"
        try:
            return self.driver.step()
        except HilError as exc:
            self.broken = True
            raise HilError(f"{exc}{self._fc_detail()}") from exc
        except CommandRefused:
            raise  # it answered, and said no: the session goes on
        except Exception:
            self.broken = True  # a service timed out, the plant diverged: state unknown
            raise

    def _fc_detail(self) -> str:
        fc = self.fc
        if fc is None:
            return ""
        code, tail = fc.exit_code(), fc.stderr_tail(4)
        detail = f" (b2fc exit code {code})" if code is not None else ""
        return f"{detail}{': ' + tail if tail else ''}"

    def run(
        self, steps: Sequence[Step], *, on_tick: Callable[[TickRecord], None] | None = None
    ) -> dict[str, Any]:
        """Run the ground's services one after the other, ticking, until all are done (or
        ``setup_timeout_s`` of virtual time passed); their results by step name."""
        assert self.ground is not None and self.driver is not None
        for name, svc in steps:
            self.ground.add(name, svc)
        limit = self.driver.time_us + round(self.setup_timeout_s * 1e6)
        while not self.ground.idle:
            if self.driver.time_us >= limit:
                self.broken = True
                raise HilError(
                    f"the flight computer was not ready after {self.setup_timeout_s:g} s of "
                    f"setup (waiting for {self.ground.steps[0][0]})"
                )
            rec = self.tick()
            if on_tick is not None:
                on_tick(rec)
        return {name: self.ground.results[name] for name, _ in steps}

    @contextmanager
    def recording(self, log_path: str | Path | None) -> Iterator[None]:
        """Record the telemetry link to ``log_path`` (a ``.tlog``) meanwhile."""
        assert self.link is not None
        if log_path is None:
            yield
            return
        with TlogWriter(log_path, exclusive=False) as rec:
            self.link.recorder = rec
            try:
                yield
            finally:
                self.link.recorder = None

    # ---- getting ready -------------------------------------------------------------

    def prepare(
        self,
        ref: Reference,
        fc_params: Mapping[str, float] | None = None,
        *,
        on_tick: Callable[[TickRecord], None] | None = None,
    ) -> None:
        """Make the flight computer ready to arm with ``ref`` active, ``fc_params`` set and
        every other parameter as the flight computer came (see the module docstring); call
        with the vehicle already in the hand (:meth:`hold`)."""
        if self.broken:
            raise HilError("this HIL session failed before; start a new one")
        steps: list[Step] = []
        if self.flights == 0:
            steps += [("heartbeat", WaitHeartbeat(timeout_s=10.0)), ("params", ParamReadAll())]
        else:
            steps += self._reset_steps()
        res = self.run(steps, on_tick=on_tick)
        if "params" in res:
            self.params = dict(res["params"])
            self.initial = dict(self.params)
        wanted = {name: p.value for name, p in self.initial.items()}
        for name, value in (fc_params or {}).items():
            if name not in wanted:
                raise UnknownParameter(unknown_parameter(name, self.params))
            wanted[name] = value
        if self.identity != ref.identity:
            self._load(ref, on_tick)
        self.set_params(wanted, on_tick=on_tick)
        self.flights += 1

    def _reset_steps(self) -> list[Step]:
        assert self.ground is not None
        st = self.ground.observer.status
        steps: list[Step] = []
        if st is not None and FcState(st.state).armed:
            steps.append(("disarm", commands.arm(False)))
        up_ms = st.time_boot_ms if st is not None else 0
        identity = self.identity

        def rebooted(s: B2FcStatus) -> bool:
            return (
                s.time_boot_ms < up_ms
                and s.state == FcState.REFERENCE_LOADED
                and s.ref_id == identity
            )

        what = "B2_FC_STATUS of a new boot with the reference active"
        steps += [("reboot", reboot()), ("rebooted", wait_status(rebooted, what, REBOOT_TIMEOUT_S))]
        return steps

    def _load(self, ref: Reference, on_tick: Callable[[TickRecord], None] | None) -> None:
        identity = ref.identity

        def active(s: B2FcStatus) -> bool:
            return s.ref_id == identity and s.state == FcState.REFERENCE_LOADED

        self.run(
            [
                ("upload", FtpUpload(ref.data, STAGED_PATH, baud=TELEMETRY_BAUD)),
                ("activate", commands.activate_reference(identity)),
                ("active", wait_status(active, f"B2_FC_STATUS with table 0x{identity:08x}", 2.0)),
            ],
            on_tick=on_tick,
        )
        self.identity = identity

    def set_params(
        self, values: Mapping[str, float], *, on_tick: Callable[[TickRecord], None] | None = None
    ) -> list[str]:
        """Set the parameters whose value differs from the flight computer's (each confirmed
        by its echo); returns their names. An unknown name is :class:`UnknownParameter`."""
        changed: list[Step] = []
        for name, value in sorted(values.items()):
            have = self.params.get(name)
            if have is None:
                raise UnknownParameter(unknown_parameter(name, self.params))
            if not holds(have, value):
                changed.append((name, ParamWrite(name, value)))
        for name, echoed in self.run(changed, on_tick=on_tick).items():
            self.params[name] = echoed
        return [name for name, _ in changed]


def holds(param: Param, value: float) -> bool:
    """Whether the flight computer's ``param`` already has ``value``: within the tolerance by
    which an echo confirms a set (it stores 0.05 as the nearest Q16.16, 0.0500031)."""
    return abs(param.value - value) <= CONFIRM_TOLERANCE


def unknown_parameter(name: str, known: Mapping[str, object]) -> str:
    return f"the flight computer has no parameter {name!r} (it has: {', '.join(sorted(known))})"


def _scratch_dir() -> str | None:
    """Where a session's throwaway flash directory goes: RAM (``/dev/shm``) when there is
    one, so the flight computer's atomic flash writes (fsync) cost nothing; else the
    default temporary directory."""
    shm = Path("/dev/shm")
    return str(shm) if shm.is_dir() and os.access(shm, os.W_OK | os.X_OK) else None
