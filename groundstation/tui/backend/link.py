"""The link side of the backend: one :class:`Connection` to the flight computer.

Blocking methods run in the app's thread workers. The link's reader thread calls
:meth:`LinkBackend._on_event`, which only appends to the telemetry ring, updates the status
under a lock and hands discrete events to the app's sink (``post_message``, thread-safe): it
never blocks.
"""

from __future__ import annotations

import logging
import tempfile
import threading
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.errors import B2Error, CommandRefused, LinkError
from groundstation.fileio import read_input
from groundstation.link.client import FlightComputer, validate_reference
from groundstation.link.connection import Connection
from groundstation.link.events import Event as LinkEventT
from groundstation.link.events import LinkState, LinkStateEvent, MessageEvent, Subscription
from groundstation.link.messages import (
    B2Control,
    B2FcStatus,
    ParamValue,
    StatusText,
)
from groundstation.telemetry.tlog import TlogWriter, open_flight_log
from groundstation.tui.backend import planner as planner_adapter
from groundstation.tui.backend import telemetry as telemetry_adapter
from groundstation.tui.config import TuiConfig
from groundstation.tui.model import (
    FC_STATES,
    Backend,
    BytesProgressFn,
    ConnectionStatus,
    FcStateEvent,
    LinkEvent,
    LogEntry,
    ManeuverInfo,
    ParamEvent,
    ParamRow,
    PlanOptions,
    PlanSummary,
    ProgressFn,
    Sink,
    StatusTextEvent,
    TelemetryRing,
    TelemetrySample,
    UploadOutcome,
)
from groundstation.tui.model import LinkState as LinkStateName
from protocols import b2r
from protocols.ftp import file_crc32
from protocols.wire import REF_STORE_BYTES

if TYPE_CHECKING:
    from groundstation.tui.backend.hil import HilSession

log = logging.getLogger(__name__)


def sample_from(msg: B2Control) -> TelemetrySample:
    si = msg.si
    return TelemetrySample(
        t=si.time_boot_s,
        pitch=si.pitch_meas,
        pitch_ref=si.pitch_ref,
        alt=si.alt_meas,
        alt_ref=si.alt_ref,
        tail=si.tail_cmd,
        tail_rot=si.tail_rot_cmd,
        servo_left=si.servo_left,
        servo_right=si.servo_right,
        throttle=si.throttle,
        state=FC_STATES.get(si.state, str(si.state)),
    )


def row_from(name: str, value: float) -> ParamRow:
    """A parameter as the flight computer sent it (REAL32, engineering units)."""
    return ParamRow(name, float(value))


class LinkBackend(Backend):
    """The real backend: a :class:`Connection` to the flight computer (and in HIL mode the
    ``b2fc`` process and the plant simulator)."""

    def __init__(self, config: TuiConfig) -> None:
        self.config = config
        self.telemetry = TelemetryRing()
        self._lock = threading.Lock()
        self._status = ConnectionStatus(port=config.port, baud=config.baud, hil=config.hil)
        self._sink: Sink | None = None
        self._conn: Connection | None = None
        self._fc: FlightComputer | None = None
        self._sub: Subscription | None = None
        self._recorder: TlogWriter | None = None
        self._hil: HilSession | None = None
        self._flash_tmp: tempfile.TemporaryDirectory[str] | None = None

    # ------------------------------------------------------------------ plumbing
    def attach(self, sink: Sink) -> None:
        self._sink = sink

    def _emit(self, event: LinkEvent | StatusTextEvent | ParamEvent | FcStateEvent) -> None:
        if self._sink is not None:
            self._sink(event)

    def _set(self, **changes: object) -> ConnectionStatus:
        with self._lock:
            self._status = replace(self._status, **changes)  # type: ignore[arg-type]
            return self._status

    def status(self) -> ConnectionStatus:
        conn = self._conn
        if conn is None:
            return self._status
        stats = conn.stats()
        fc = [s for s in stats.sources if (s.sysid, s.compid) == (1, 1)]
        loss = fc[0].loss_fraction if fc else 0.0
        with self._lock:
            if loss != self._status.packet_loss:
                self._status = replace(self._status, packet_loss=loss)
            return self._status

    def _require(self) -> FlightComputer:
        if self._fc is None:
            raise LinkError("not connected: connect first (ctrl+o)")
        if not self._status.connected:
            raise LinkError(f"the link is {self._status.link}: wait for it to come back")
        return self._fc

    # ------------------------------------------------------------------ link events
    def _on_event(self, event: LinkEventT) -> None:
        """Reader thread: cheap bookkeeping only."""
        if isinstance(event, MessageEvent):
            msg = event.message
            if isinstance(msg, B2Control):
                self.telemetry.append(sample_from(msg))
            elif isinstance(msg, B2FcStatus):
                new = FC_STATES.get(msg.state, str(msg.state))
                old = self._status.fc_state
                self._set(
                    fc_state=new,
                    faults=msg.faults,
                    ref_id=msg.ref_id,
                    signing=bool(msg.signing),
                )
                if new != old:
                    self._emit(FcStateEvent(old, new))
            elif isinstance(msg, StatusText):
                self._emit(StatusTextEvent(msg.severity, msg.text))
            elif isinstance(msg, ParamValue):
                self._emit(ParamEvent(row_from(msg.param_id, msg.param_value)))
        elif isinstance(event, LinkStateEvent):
            self._on_link_state(event)

    def _on_link_state(self, event: LinkStateEvent) -> None:
        state: LinkStateName
        if event.state is LinkState.CONNECTED:
            state = "reconnected" if event.reconnected else "connected"
        elif event.state is LinkState.LOST:
            state = "lost"
        elif event.state is LinkState.CLOSED:
            state = "disconnected"
        else:
            state = "connecting"
        if self._fc is None and state in ("connected", "reconnected"):
            return  # connect() is still waiting for the heartbeat; it sets "connected" itself
        self._set(link=state)
        if state in ("lost", "reconnected"):
            self._emit(LinkEvent(state, f"{self._status.port}: {event.reason}"))

    # ------------------------------------------------------------------ connect
    def connect(self, port: str | None = None, baud: int | None = None) -> None:
        if self._conn is not None:
            raise LinkError(f"already connected to {self._status.port}: disconnect first")
        baud = baud or self.config.baud
        self._set(link="connecting", baud=baud)
        try:
            if self.config.hil:
                port = self._start_hil()
            if not port:
                raise LinkError("no port given: start with --port URL or --hil")
            self._set(port=port)
            conn = Connection(port, baud)
            self._sub = conn.subscribe(self._on_event)
            self._conn = conn
            conn.open()
            conn.wait_heartbeat(self.config.heartbeat_timeout_s)
            self._fc = FlightComputer(conn)
            self._set(link="connected")
        except BaseException:
            self._teardown()
            self._set(link="disconnected")
            raise

    def _start_hil(self) -> str:
        from groundstation.tui.backend.hil import HilSession  # noqa: PLC0415 (HIL only)

        flash = self.config.flash_dir
        if flash is None:
            self._flash_tmp = tempfile.TemporaryDirectory(prefix="b2gs-tui-flash-")
            flash = Path(self._flash_tmp.name)
        session = HilSession(flash, command=self.config.b2fc, on_error=self._hil_failed)
        self._hil = session
        session.start()
        return session.telemetry_path

    def _hil_failed(self, message: str) -> None:
        self._emit(StatusTextEvent(2, f"HIL stopped: {message}"))

    def disconnect(self) -> None:
        self._teardown()
        self._set(link="disconnected", fc_state=None, packet_loss=0.0, recording=None)

    def _teardown(self) -> None:
        self.stop_recording()
        if self._sub is not None:
            self._sub.close()
            self._sub = None
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        self._fc = None
        if self._hil is not None:
            self._hil.stop()
            self._hil = None
        if self._flash_tmp is not None:
            self._flash_tmp.cleanup()
            self._flash_tmp = None

    def close(self) -> None:
        try:
            self.disconnect()
        except (B2Error, OSError) as exc:  # closing on exit: report, never raise
            log.warning("closing the backend: %s", exc)

    # ------------------------------------------------------------------ planning
    def maneuvers(self) -> Sequence[ManeuverInfo]:
        return planner_adapter.maneuvers()

    def plan(self, options: PlanOptions, progress: ProgressFn) -> PlanSummary:
        return planner_adapter.plan(options, progress)

    def save_plan(self, plan: PlanSummary, path: Path) -> Path:
        return planner_adapter.save(plan, path)

    # ------------------------------------------------------------------ upload
    def upload(self, path: Path, progress: BytesProgressFn, activate: bool = True) -> UploadOutcome:
        data = read_input(path, what="reference", max_bytes=REF_STORE_BYTES,
                          limit="the flight computer's reference store")  # fmt: skip
        validate_reference(data, str(path))
        fc = self._require()
        local_crc = file_crc32(data)
        if activate:
            crc = fc.upload_reference(data, on_progress=progress).upload.crc32
        else:
            crc = fc.stage_reference(data, on_progress=progress).crc32
        if crc != local_crc:  # the FTP service checks this too; never show a wrong "verified"
            raise CommandRefused(f"CRC32 mismatch: file 0x{local_crc:08x}, FC 0x{crc:08x}")
        if activate and self._hil is not None:
            self._hil.set_reference(data, str(path))
        return UploadOutcome(path, len(data), crc, b2r.identity(data), activate)

    # ------------------------------------------------------------------ parameters
    def params(self) -> Sequence[ParamRow]:
        values = self._require().read_params()
        return [row_from(p.name, p.value) for p in values.values()]

    def set_param(self, name: str, value: float) -> ParamRow:
        p = self._require().set_param(name, value)
        return row_from(p.name, p.value)

    # ------------------------------------------------------------------ commands
    def arm(self) -> None:
        self._require().arm()

    def disarm(self) -> None:
        self._require().disarm()

    def clear_faults(self) -> None:
        self._require().clear_faults()

    def throw_launch(self) -> None:
        if self._hil is None:
            raise B2Error("the simulated hand launch needs --hil (and a connection)")
        self._hil.throw()

    # ------------------------------------------------------------------ recording
    def start_recording(self) -> Path:
        conn = self._conn
        if conn is None:
            raise LinkError("not connected: nothing to record")
        with self._lock:
            if self._recorder is not None:
                return self._recorder.path
            self._recorder = open_flight_log(self.config.log_dir, time_us=conn.clock.time_us())
            recorder = self._recorder
        conn.set_recorder(recorder)
        self._set(recording=recorder.path)
        return recorder.path

    def stop_recording(self) -> Path | None:
        with self._lock:
            recorder, self._recorder = self._recorder, None
        if recorder is None:
            return None
        if self._conn is not None:
            self._conn.set_recorder(None)
        recorder.close()
        self._set(recording=None)
        return recorder.path

    def recordings(self) -> Sequence[LogEntry]:
        return telemetry_adapter.recordings(self.config.log_dir)

    def export(self, log: Path, fmt: str) -> Path:
        return telemetry_adapter.export(log, fmt, log.parent)

    def plot(self, log: Path) -> Path:
        return telemetry_adapter.plot(log, log.parent)
