"""The link side of the backend: one :class:`Connection` to the flight computer.

Blocking methods run in the app's thread workers. The link's reader thread calls
:meth:`LinkBackend._on_event`, which only appends to the telemetry rings, updates the status
under a lock and hands discrete events to the app's sink (``post_message``, thread-safe): it
never blocks.

Sessions: what the flight computer confirmed (its state, faults, active table, parameters)
is true of one flight computer since one connection. Every connect, every reconnect after
LOST (the flight computer may have rebooted, or be another one) and every disconnect starts a
new :attr:`ConnectionStatus.session`: the confirmed state is dropped here and the app resets
every screen on the :class:`LinkEvent` that carries the new session.

The messages become the TUI's records in :mod:`groundstation.tui.backend.convert`; a ``.b2r``
is read, checked and sent by :mod:`groundstation.tui.backend.upload`.
"""

from __future__ import annotations

import logging
import tempfile
import threading
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from serial.tools import list_ports

from groundstation.errors import B2Error, CommandRefused, LinkError
from groundstation.link import param_metadata
from groundstation.link.b2_messages import B2Control, B2FcStatus, B2Lateral
from groundstation.link.client import FlightComputer
from groundstation.link.connection import Connection
from groundstation.link.events import Event as LinkEventT
from groundstation.link.events import LinkState, LinkStateEvent, MessageEvent, Subscription
from groundstation.link.messages import ParamValue, StatusText
from groundstation.link.param_metadata import MetadataError, ParamMeta
from groundstation.telemetry.tlog import TlogWriter, open_flight_log
from groundstation.tui import paramfile
from groundstation.tui.backend import planner as planner_adapter
from groundstation.tui.backend import telemetry as telemetry_adapter
from groundstation.tui.backend import upload as upload_adapter
from groundstation.tui.backend.convert import lateral_from, row_from, sample_from
from groundstation.tui.backend.health import HealthMeter
from groundstation.tui.backend.onboard import OnboardLogsLink
from groundstation.tui.config import TuiConfig
from groundstation.tui.interface import Backend, BytesProgressFn, ProgressFn, Sink
from groundstation.tui.model import (
    FC_STATES,
    ConnectionStatus,
    FaultEvent,
    FcStateEvent,
    FlightTrace,
    LateralSample,
    LinkEvent,
    LogEntry,
    ManeuverInfo,
    ParamEvent,
    ParamRow,
    PlanOptions,
    PlanSummary,
    PortInfo,
    ReferenceInfo,
    Ring,
    StatusTextEvent,
    TelemetryRing,
    UploadOutcome,
)
from groundstation.tui.model import Event as UiEvent
from groundstation.tui.model import LinkState as LinkStateName
from protocols.wire import FC_COMPID, FC_SYSID, MavSeverity

if TYPE_CHECKING:
    from groundstation.tui.backend.hil import HilSession

log = logging.getLogger(__name__)


class LinkBackend(OnboardLogsLink, Backend):
    """The real backend: a :class:`Connection` to the flight computer (and in HIL mode the
    ``b2fc`` process and the plant simulator)."""

    def __init__(self, config: TuiConfig) -> None:
        self.config = config
        self.telemetry = TelemetryRing()
        self.lateral: Ring[LateralSample] = Ring(600)
        self._lock = threading.Lock()
        self._status = ConnectionStatus(port=config.port, baud=config.baud, hil=config.hil)
        self._sink: Sink | None = None
        self._conn: Connection | None = None
        self._fc: FlightComputer | None = None
        self._sub: Subscription | None = None
        self._recorder: TlogWriter | None = None
        self._hil: HilSession | None = None
        self._flash_tmp: tempfile.TemporaryDirectory[str] | None = None
        self._health = HealthMeter()
        #: the flight computer's parameter metadata, read once per session (None: not yet)
        self._metadata: dict[str, ParamMeta] | None = None

    # ------------------------------------------------------------------ plumbing
    def attach(self, sink: Sink) -> None:
        self._sink = sink

    def _emit(self, event: UiEvent) -> None:
        if self._sink is not None:
            self._sink(event)

    def _set(self, **changes: object) -> ConnectionStatus:
        with self._lock:
            self._status = replace(self._status, **changes)  # type: ignore[arg-type]
            return self._status

    def _new_session(self, link: LinkStateName, detail: str, **changes: object) -> None:
        """Drop everything the previous flight computer confirmed; tell the app."""
        self.telemetry.clear()
        self.lateral.clear()
        self._metadata = None
        with self._lock:
            self._status = replace(
                self._status,
                link=link,
                fc_state=None,
                faults=0,
                ref_id=0,
                signing=False,
                session=self._status.session + 1,
                **changes,  # type: ignore[arg-type]
            )
            session = self._status.session
        self._emit(LinkEvent(link, detail, session))

    def status(self) -> ConnectionStatus:
        conn = self._conn
        if conn is None:
            return self._status
        stats = conn.stats()
        now = conn.clock.monotonic()
        hb = conn.last_heartbeat
        health = self._health.health(
            stats,
            now,
            heartbeat_s=None if hb is None else hb.time_s,
            signing_ours=conn.codec.signing_enabled,
        )
        robot = None if self._hil is None else self._hil.phase
        with self._lock:
            self._status = replace(self._status, health=health, robot=robot)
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
            if (event.sysid, event.compid) != (FC_SYSID, FC_COMPID):
                return
            msg = event.message
            if isinstance(msg, B2Control):
                self.telemetry.append(sample_from(msg))
                self._health.telemetry_arrived(event.time_s)
            elif isinstance(msg, B2Lateral):
                self.lateral.append(lateral_from(msg))
            elif isinstance(msg, B2FcStatus):
                self._on_fc_status(msg)
            elif isinstance(msg, StatusText):
                self._emit(StatusTextEvent(msg.severity, msg.text))
            elif isinstance(msg, ParamValue):
                meta = (self._metadata or {}).get(msg.param_id)
                self._emit(ParamEvent(row_from(msg.param_id, msg.param_value, meta)))
        elif isinstance(event, LinkStateEvent):
            self._on_link_state(event)

    def _on_fc_status(self, msg: B2FcStatus) -> None:
        new = FC_STATES.get(msg.state, str(msg.state))
        with self._lock:
            old, old_faults = self._status.fc_state, self._status.faults
            self._status = replace(
                self._status,
                fc_state=new,
                faults=msg.faults,
                ref_id=msg.ref_id,
                signing=bool(msg.signing),
            )
        if new != old:
            self._emit(FcStateEvent(old, new))
        if msg.faults != old_faults:
            self._emit(FaultEvent(old_faults, msg.faults))

    def _on_link_state(self, event: LinkStateEvent) -> None:
        if self._fc is None:
            return  # connect() is still waiting for the heartbeat; it starts the session itself
        detail = f"{self._status.port}: {event.reason}"
        if event.state is LinkState.CONNECTED and event.reconnected:
            # the flight computer may have rebooted or been replaced while we heard nothing
            self._new_session("reconnected", detail)
        elif event.state is LinkState.LOST:
            self._set(link="lost")
            self._emit(LinkEvent("lost", detail, self._status.session))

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
        except BaseException:
            self._teardown()
            self._set(link="disconnected")
            raise
        what = "the HIL flight computer (b2fc)" if self.config.hil else "the flight computer"
        self._new_session("connected", f"{port} at {baud} baud: {what} answers")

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
        self._emit(StatusTextEvent(MavSeverity.CRITICAL, f"HIL stopped: {message}", "HIL"))

    def disconnect(self) -> None:
        was = self._conn is not None
        self._teardown()
        if was:
            self._new_session("disconnected", f"{self._status.port}: closed", recording=None)
        else:
            self._set(link="disconnected", recording=None)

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

    def serial_ports(self) -> Sequence[PortInfo]:
        return tuple(
            PortInfo(p.device, p.description if p.description != "n/a" else "")
            for p in sorted(list_ports.comports(), key=lambda p: p.device)
        )

    # ------------------------------------------------------------------ planning
    def maneuvers(self) -> Sequence[ManeuverInfo]:
        return planner_adapter.maneuvers()

    def plan(self, options: PlanOptions, progress: ProgressFn) -> PlanSummary:
        return planner_adapter.plan(options, progress)

    def save_plan(self, plan: PlanSummary, path: Path, *, force: bool = False) -> Path:
        return planner_adapter.save(plan, path, force=force)

    # ------------------------------------------------------------------ upload
    def reference_info(self, path: Path) -> ReferenceInfo:
        return upload_adapter.reference_info(path)

    def upload(self, path: Path, progress: BytesProgressFn, activate: bool = True) -> UploadOutcome:
        data, _table = upload_adapter.read_reference(path)
        outcome = upload_adapter.send(self._require(), path, data, progress, activate)
        if activate and self._hil is not None:
            self._hil.set_reference(data, str(path))
        return outcome

    # ------------------------------------------------------------------ parameters
    def params(self) -> Sequence[ParamRow]:
        fc = self._require()
        values = fc.read_params()
        metadata = self._param_metadata(fc)
        return [row_from(p.name, p.value, metadata.get(p.name)) for p in values.values()]

    def _param_metadata(self, fc: FlightComputer) -> dict[str, ParamMeta]:
        """The flight computer's component metadata (units, ranges, defaults, descriptions),
        read by MAVLink FTP once per session. One that has none (another autopilot, an old
        build) still shows its values; why there is no metadata is said, once."""
        if self._metadata is None:
            try:
                self._metadata = param_metadata.fetch(lambda path: fc.download(path).data)
            except (MetadataError, CommandRefused) as exc:
                self._metadata = {}
                why = f"no parameter metadata: {exc}"
                self._emit(StatusTextEvent(MavSeverity.WARNING, why, "Parameters"))
        return self._metadata

    def set_param(self, name: str, value: float) -> ParamRow:
        p = self._require().set_param(name, value)
        return row_from(p.name, p.value, (self._metadata or {}).get(p.name))

    def read_param_file(self, path: Path) -> Mapping[str, float]:
        return paramfile.read(path)

    def write_param_file(
        self, path: Path, values: Mapping[str, float], *, force: bool = False
    ) -> Path:
        return paramfile.write(path, values, force=force)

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

    def flights(self, log: Path) -> Sequence[FlightTrace]:
        return telemetry_adapter.flights(log)

    def export_target(self, log: Path, fmt: str) -> Path:
        return telemetry_adapter.export_target(log, fmt, log.parent)

    def export(self, log: Path, fmt: str, *, force: bool = False) -> Path:
        return telemetry_adapter.export(log, fmt, log.parent, force=force)

    def plot_target(self, log: Path) -> Path:
        return telemetry_adapter.plot_target(log, log.parent)

    def plot(self, log: Path, *, force: bool = False) -> Path:
        return telemetry_adapter.plot(log, log.parent, force=force)
