"""The flight computer: one :class:`Firmware` owns the services, the control core and what
happens at each servicing point of the board's main loop (``mainloop.py``).

At boot everything comes from flash (parameters, the active reference, the signing key).
Frames from the telemetry link go to their service under the dispatch guard
(``dispatch.py``: a failing handler is answered, counted and logged, never the end of the
process); HIL pairs go to the control core, one tick per pair in lockstep, every 10 ms in
real time; housekeeping sends the telemetry that is due, latches board faults, keeps the
signing timestamp, and runs a commanded reboot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from firmware_emulator.board.clock import HostClock
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.board.hostport import HostPort
from firmware_emulator.board.pwm import PwmOutputs
from firmware_emulator.core import (
    PREARM_TEXT,
    REASON_TEXT,
    CoreConfig,
    CoreState,
    PrearmFailure,
    Reason,
    TickInputs,
    TickOutputs,
    core_init,
    core_reconfigure,
    core_step,
)
from firmware_emulator.dispatch import Guard
from firmware_emulator.downlink import Downlink, ftp_out
from firmware_emulator.hil_io import HilInput, HilSample, actuator_fields
from firmware_emulator.mavlink import Frame, Serializer
from firmware_emulator.services import Out, statustext, statustexts
from firmware_emulator.services.commands import CommandService, command_ack
from firmware_emulator.services.flightlog import FlightLogger
from firmware_emulator.services.ftp import FtpServer
from firmware_emulator.services.param_metadata import ROM_FILES
from firmware_emulator.services.params import ParamService, ParamTable
from firmware_emulator.services.refstore import ReferenceStore
from firmware_emulator.services.signing_store import SigningStore
from firmware_emulator.services.telemetry import TelemetryScheduler
from firmware_emulator.services.telemetry_msgs import (
    FLIGHT_SW_VERSION,
    control_fields,
    status_fields,
)
from protocols.hil import HIL_BAUD, TELEMETRY_BAUD, TICK_US
from protocols.wire import FC_COMPID, FC_SYSID, Fault, FcState, MavResult, MavSeverity

#: Handlers of the telemetry link's requests (the dispatch guard runs each one).
TelemetryHandler = Callable[[Frame], list[Out]]


@dataclass(frozen=True, slots=True)
class FirmwareConfig:
    sysid: int = FC_SYSID
    compid: int = FC_COMPID
    telem_baud: int = TELEMETRY_BAUD
    hil_baud: int = HIL_BAUD
    lockstep: bool = False


class Firmware(Downlink):
    """The emulated flight computer (see module docstring)."""

    def __init__(
        self,
        cfg: FirmwareConfig,
        flash: FlashStore,
        telem: HostPort,
        hil: HostPort,
        host_clock: HostClock | None = None,
        *,
        core: Callable[..., tuple[CoreState, TickOutputs]] | None = None,  # ArmCore().step
    ) -> None:
        super().__init__(
            telem, hil, host_clock,
            telem_baud=cfg.telem_baud, hil_baud=cfg.hil_baud, lockstep=cfg.lockstep,
        )  # fmt: skip
        self.cfg = cfg
        self.core_step = core or core_step
        self.flash = flash
        self.telem_ser = Serializer(self.dialect, cfg.sysid, cfg.compid)
        self.hil_ser = Serializer(self.dialect, cfg.sysid, cfg.compid)
        self.pwm = PwmOutputs()
        self.wrong_target = 0
        self.boots = 0
        self.faults = 0
        self.guard = Guard(self._send_all, self._flash_error, flash_root=flash.root)
        self._handlers: dict[str, TelemetryHandler] = {
            "FILE_TRANSFER_PROTOCOL": self._on_ftp,
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command_int,
            "PARAM_REQUEST_LIST": self._on_param,
            "PARAM_REQUEST_READ": self._on_param,
            "PARAM_SET": self._on_param,
            "SETUP_SIGNING": self._on_setup_signing,
        }
        self._pair: HilSample | None = None  # the HIL pair the guarded input handler accepted
        self._boot()

    # --- boot ---------------------------------------------------------------------------
    def _boot(self) -> None:
        """Power-on or reboot: everything from flash, core in BOOT (UART queues survive).
        A flash that fails here gives defaults, a STATUSTEXT and ``Fault.FLASH``, never a
        stop (the dispatch guard's tasks)."""
        self.boots += 1
        self.boot_us = self.clock.now_us
        self.faults = 0
        self.guard.task("removing stale temporaries", self._remove_stale_temporaries)
        self.params = ParamTable(self.flash)
        problems = self._load("loading parameters", self.params.load)
        self.param_service = ParamService(self.params)
        self.refstore = ReferenceStore(self.flash)
        ref_problem = self.refstore.boot_load()
        if ref_problem:
            problems.append(ref_problem)
        self.signing = SigningStore(self.flash)
        problems += self._load("loading the signing key", self.signing.load)
        self._apply_signing()
        old_ftp = getattr(self, "ftp", None)
        if old_ftp is not None:  # a reboot closes the open session's file
            self.guard.task("closing the FTP session", old_ftp.close)
        self.ftp = FtpServer(self.flash, rom=ROM_FILES)  # component metadata, read-only
        old_log = getattr(self, "flightlog", None)
        if old_log is not None:  # a reboot writes out the flight being recorded
            self._send_all(old_log.close())
        self.flightlog = FlightLogger(
            self.flash, self.params, self.refstore, self.cfg.sysid, self.cfg.compid,
            FLIGHT_SW_VERSION,
        )  # fmt: skip
        self.commands = CommandService(self)
        self.sched = TelemetryScheduler(
            self.dialect, self.cfg.telem_baud, TICK_US, self.signing.config is not None
        )
        self.hil_in = HilInput()
        self.core_cfg: CoreConfig = self.params.config()
        self.core_state: CoreState = core_init(self.core_cfg)
        self.last_out: TickOutputs | None = None
        self.latest: HilSample | None = None
        self._latest_new = False
        self.ticks = 0
        self._next_tick_us = self.clock.now_us
        self._arm = self._disarm = self._clear = False
        self._reboot = False
        self.board_faults()  # those before the reboot were latched before it
        if problems:
            self.faults |= Fault.FLASH
            for p in problems:
                self._send_all(statustexts(MavSeverity.WARNING, p))

    def _load(self, what: str, loader: Callable[[], list[str]]) -> list[str]:
        """The problems ``loader`` found in flash (none when the flash itself failed: the
        guard reported that)."""
        found: list[str] = []
        self.guard.task(what, lambda: found.extend(loader()))
        return found

    def _remove_stale_temporaries(self) -> list[Out]:
        removed = self.flash.remove_stale_temporaries()
        return [statustext(MavSeverity.NOTICE, f"removed {p} (a write cut short)") for p in removed]

    def _flash_error(self) -> None:
        self.faults |= Fault.FLASH

    def _apply_signing(self) -> None:
        sc = self.signing.config
        self.telem_parser.signing = sc
        self.telem_ser.signing = sc

    # --- CommandTarget ------------------------------------------------------------------
    def fc_state(self) -> int:
        return self.core_state.fc_state

    def request_arm(self, arm: bool) -> None:
        if arm:
            self._arm = True
        else:
            self._disarm = True

    def request_clear(self) -> None:
        self._clear = True
        self.faults = 0

    def activate_reference(self, identity: int) -> str | None:
        return self.refstore.activate(identity)

    def schedule_reboot(self) -> None:
        self._reboot = True

    def set_message_interval(self, msgid: int, interval_us: int) -> bool:
        return self.sched.set_interval(msgid, interval_us, self.clock.now_us)

    def request_message(self, msgid: int) -> bool:
        return self.sched.request(msgid)

    def _housekeeping(self) -> None:
        """Telemetry streams due, board faults, signing timestamp, a requested reboot."""
        self._abandon_on_idle()
        now = self.clock.now_us
        self._pump_ftp()
        for mid in self.sched.due(now):
            self._send_stream(mid)
        self.faults |= self.board_faults()
        signing_now = self.timebase.elapsed_us(now)  # the first HIL pair's jump left out
        self._send_all(self.flightlog.service())  # the flight log's flash writes
        if self.signing.config is not None:
            self.signing.config.advance_from_board_clock(signing_now)
        if self.signing.save_due(signing_now):
            self.guard.task("saving the signing timestamp", self.signing.save)
        if self._reboot:  # saved first, else the timestamp restarts from the last save
            self.guard.task("saving the signing timestamp", self.signing.save)
            self._boot()

    # --- control tick -------------------------------------------------------------------
    def _tick(self, sample: HilSample | None) -> None:
        s = sample.sensor if sample is not None else None
        inp = TickInputs(
            self.clock.now_us - self.boot_us,
            s is not None and s.fresh,
            s.pitch if s else 0,
            s.pitch_rate if s else 0,
            s.acc_x if s else 0,
            s.pressure if s else 0,
            self._arm,
            self._disarm,
            self._clear,
            True,
            s.roll if s else 0,
            s.roll_rate if s else 0,
            s.yaw if s else 0,
            s.yaw_rate if s else 0,
        )
        self._arm = self._disarm = self._clear = False
        self.core_state, out = self.core_step(
            self.core_cfg, self.core_state, inp, self.refstore.active
        )
        self.last_out = out
        self.flightlog.record(self.clock.now_us, self.core_state, out, s)  # RAM only
        self.pwm.write_ccr(
            out.ccr_left, out.ccr_right, out.ccr_throttle, out.ccr_fold_r, out.ccr_fold_l
        )
        self.ticks += 1
        if out.reason:
            sev = MavSeverity.ERROR if out.state == FcState.ABORT else MavSeverity.INFO
            self._send_all(statustexts(sev, REASON_TEXT[Reason(out.reason)]))
            self._send(Out("B2_FC_STATUS", status_fields(self.snapshot())))
        if self.commands.pending:
            texts = [PREARM_TEXT[PrearmFailure(p)] for p in out.prearm_failures]
            self._send_all(self.commands.tick_done(out.state, texts))
        if self.sched.control_due(self.ticks) and not self._telemetry_yields():
            self._send(Out("B2_CONTROL", control_fields(self._boot_ms(), out), priority=False))

    def _realtime_tick(self) -> None:
        sample = self.latest if self._latest_new else None
        self._latest_new = False
        self._tick(sample)
        self._send_actuators(self.latest.time_usec if self.latest else 0)

    def _send_actuators(self, time_usec: int) -> None:
        armed = self.last_out.armed if self.last_out else False
        fields = actuator_fields(time_usec, self.pwm.pulses(), armed, self.cfg.lockstep)
        self.hil_uart.send(self.hil_ser.pack("HIL_ACTUATOR_CONTROLS", **fields), priority=True)

    # --- dispatch (each handler under the guard: firmware_emulator/dispatch.py) ----------
    def _on_hil(self, frame: Frame) -> None:
        if frame.name not in ("HIL_SENSOR", "HIL_STATE_QUATERNION"):
            return
        self.guard.frame(frame, self._hil_input)
        sample, self._pair = self._pair, None
        if sample is None:
            return
        self.latest = sample
        if self.cfg.lockstep:
            t = self.timebase.on_pair(sample.time_usec, self.clock.now_us)
            # to the pair's time; the loop keeps draining the telemetry UART meanwhile
            self._advance_lockstep(t, hil=False)
            self._drain_telem()
            self._tick(sample)
            self._send_actuators(sample.time_usec)
            self._housekeeping()
        else:
            self._latest_new = True

    def _hil_input(self, frame: Frame) -> list[Out]:
        """Pair the HIL frames; a completed pair whose time jumps ahead is refused."""
        if frame.name == "HIL_SENSOR":
            self.hil_in.on_sensor(frame.fields)
            return []
        sample = self.hil_in.on_state(frame.fields)
        if sample is None:
            return []
        tb = self.timebase
        if not tb.admit(sample.time_usec, self.clock.now_us):
            n = tb.refused
            if n & (n - 1):  # told on the 1st, 2nd, 4th, 8th, ... refusal
                return []
            why = f"HIL pair refused ({n} so far): time_usec {sample.time_usec} jumps ahead"
            return statustexts(MavSeverity.WARNING, why)
        self._pair = sample
        return []

    def _on_telem(self, frame: Frame) -> None:
        f = frame.fields
        ts = f.get("target_system")
        if ts is not None:
            tc = f.get("target_component", 0)
            if ts not in (0, self.cfg.sysid) or tc not in (0, self.cfg.compid):
                self.wrong_target += 1
                return
        handler = self._handlers.get(frame.name)
        if handler is not None:
            self.guard.frame(frame, handler)

    def _on_ftp(self, frame: Frame) -> list[Out]:
        sender = (frame.sysid, frame.compid)
        reply = self.ftp.handle(bytes(frame.fields["payload"]), sender, self.clock.now_us)
        return [] if reply is None else [ftp_out(sender, reply)]

    def _on_command(self, frame: Frame) -> list[Out]:
        return self.commands.handle(frame)

    def _on_command_int(self, frame: Frame) -> list[Out]:
        """Unsupported (COMMAND_LONG carries every command): say so."""
        self.commands.counters.unsupported += 1
        cmd = frame.fields["command"]
        return [command_ack(cmd, MavResult.UNSUPPORTED, frame.sysid, frame.compid)]

    def _on_param(self, frame: Frame) -> list[Out]:
        version = self.params.version
        try:
            return self.param_service.handle(frame, self.core_state.fc_state)
        finally:  # the core follows the RAM table, also when the handler failed midway
            if self.params.version != version:
                self.core_cfg = self.params.config()
                self.core_state = core_reconfigure(self.core_cfg, self.core_state)

    def _on_setup_signing(self, frame: Frame) -> list[Out]:
        addressed = frame.fields["target_system"] == self.cfg.sysid
        now = self.timebase.elapsed_us(self.clock.now_us)
        outs = self.signing.setup(frame.fields, now, self.core_state.fc_state, addressed=addressed)
        self._apply_signing()
        self.sched.set_signed(self.signing.config is not None)
        return outs

    def shutdown(self) -> None:
        """Stop cleanly: close the FTP session and the flight log, persist the signing
        timestamp (each tried; the first flash error is raised)."""
        errors: list[OSError] = []
        for step in (self.ftp.close, self.flightlog.close, self.signing.save):
            try:
                step()
            except OSError as exc:
                errors.append(exc)
        if errors:
            raise errors[0]
