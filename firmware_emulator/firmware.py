"""The flight computer's main loop: one :class:`Firmware` owns the board, services and core.

``step()`` moves host bytes onto the UARTs' RX pins, brings the board clock up to date
(``board/clock.py``) servicing the board on the way (RX rings drained into the parsers,
frames dispatched, control ticks, telemetry), and hands the bytes that left the TX pins to
the host. Nothing here sleeps; the caller decides when to step again (:meth:`wait_hint_s`).

UARTs are serviced on a 1 ms grid of board time (:data:`SUBSTEP_US`), at the grid points
where bytes have completed since the last drain (computed, not stepped through), so a host
hiccup never looks like firmware that failed to drain. Real time: the clock follows the
host, ticks every 10 ms. Lockstep: the clock follows the plant's ``time_usec`` only; one
tick per HIL pair, answered by one HIL_ACTUATOR_CONTROLS; telemetry is serviced on its grid
and at ticks only, so its bytes depend on what the plant and the ground sent, never on the
host's timing (``docs/firmware.md``, "Clock and lockstep").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from firmware_emulator.board import HIL_TX_QUEUE_BYTES, TELEM_TX_QUEUE_BYTES, UART_RX_DMA_BYTES
from firmware_emulator.board.clock import BoardClock, HilTimebase, HostClock
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.board.hostport import HostPort
from firmware_emulator.board.pwm import PwmOutputs
from firmware_emulator.board.uart import Uart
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
from firmware_emulator.hil_io import HilInput, HilSample, actuator_fields
from firmware_emulator.mavlink import Dialect, Frame, Parser, Serializer
from firmware_emulator.services import SEV_ERROR, SEV_INFO, SEV_WARNING, Out, statustexts
from firmware_emulator.services.commands import CommandService
from firmware_emulator.services.flightlog import FlightLogger
from firmware_emulator.services.ftp import FRAME_MAX_BYTES, FtpServer
from firmware_emulator.services.param_metadata import ROM_FILES
from firmware_emulator.services.params import ParamService, ParamTable
from firmware_emulator.services.refstore import ReferenceStore
from firmware_emulator.services.signing_store import SigningStore
from firmware_emulator.services.telemetry import (
    B2_CONTROL,
    B2_FC_STATUS,
    B2_LATERAL,
    HEARTBEAT,
    TelemetryScheduler,
)
from firmware_emulator.services.telemetry_msgs import (
    FLIGHT_SW_VERSION,
    build_stream,
    control_fields,
    lateral_fields,
    status_fields,
)
from protocols.hil import HIL_BAUD, TELEMETRY_BAUD, TICK_US
from protocols.wire import FcState

SUBSTEP_US = 1000
#: Bytes a UART's wire may hold ahead of the line (1.4 s at 115200 baud); see step().
HOST_RX_BACKLOG = 16384
#: A frame still incomplete after the RX line has been idle this long is abandoned (the IDLE
#: flag after DMA reception, as STM32 firmware uses it). Well above the 1 ms gaps a USB
#: full-speed serial adapter leaves between the 64-byte packets of one frame, and above the
#: scheduling stalls of a loaded host feeding a pty; below the 50 ms FTP ACK timeout, so a
#: corrupt LEN costs at most the first retry.
RX_IDLE_ABANDON_US = 20_000
B2_FAULT_UART_OVERRUN = 4
B2_FAULT_TX_DROP = 8
B2_FAULT_FLASH = 32


@dataclass(frozen=True, slots=True)
class FirmwareConfig:
    sysid: int = 1
    compid: int = 1
    telem_baud: int = TELEMETRY_BAUD
    hil_baud: int = HIL_BAUD
    lockstep: bool = False


class Firmware:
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
        self.cfg = cfg
        self.core_step = core or core_step
        self.flash = flash
        self.telem_port = telem
        self.hil_port = hil
        self.host = host_clock or HostClock()
        self.clock = BoardClock()
        self.timebase = HilTimebase()
        self.telem_uart = Uart(
            "USART1", cfg.telem_baud, self.clock,
            rx_buffer=UART_RX_DMA_BYTES, tx_queue_bytes=TELEM_TX_QUEUE_BYTES,
        )  # fmt: skip
        self.hil_uart = Uart(
            "USART2", cfg.hil_baud, self.clock,
            rx_buffer=UART_RX_DMA_BYTES, tx_queue_bytes=HIL_TX_QUEUE_BYTES,
        )  # fmt: skip
        self.dialect = Dialect.load()
        self.telem_parser = Parser(self.dialect)
        self.hil_parser = Parser(self.dialect)
        self.telem_ser = Serializer(self.dialect, cfg.sysid, cfg.compid)
        self.hil_ser = Serializer(self.dialect, cfg.sysid, cfg.compid)
        self.pwm = PwmOutputs()
        self.wrong_target = 0
        self.boots = 0
        self._anchor = (0, self.host.now_us())  # (board us, host us): real-time board clock
        self._boot()

    # --- boot ---------------------------------------------------------------------------
    def _boot(self) -> None:
        """Power-on or reboot: everything from flash, core in BOOT (UART queues survive)."""
        self.boots += 1
        self.boot_us = self.clock.now_us
        self.faults = 0
        self.params = ParamTable(self.flash)
        problems = self.params.load()
        self.param_service = ParamService(self.params)
        self.refstore = ReferenceStore(self.flash)
        ref_problem = self.refstore.boot_load()
        if ref_problem:
            problems.append(ref_problem)
        self.signing = SigningStore(self.flash)
        problems += self.signing.load()
        self._apply_signing()
        old_ftp = getattr(self, "ftp", None)
        if old_ftp is not None:
            old_ftp.close()  # a reboot closes the open session's file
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
        self._seen_overruns = self.telem_uart.overruns + self.hil_uart.overruns
        self._seen_drops = self.tx_drops()
        if problems:
            self.faults |= B2_FAULT_FLASH
            for p in problems:
                self._send_all(statustexts(SEV_WARNING, p))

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

    # --- main loop ----------------------------------------------------------------------
    def session_active(self) -> bool:
        """Lockstep and the plant's first HIL pair has arrived (board time follows it)."""
        return self.cfg.lockstep and self.timebase.active

    def step(self) -> None:
        """Bring the board up to the present and service it (never blocks)."""
        # HIL first: once a byte of the plant's next pair is seen, everything the ground wrote
        # before it (it writes telemetry before the pair) is readable, so it goes on the
        # telemetry wire at the same board time whatever the host's scheduling.
        # A peer writing faster than the line carries (a pty has no baud) waits in the host's
        # buffer, not in the wire model: at most HOST_RX_BACKLOG bytes are on a wire (bounded
        # memory); a lockstep peer never has that much outstanding, so timing is unchanged.
        if self.hil_uart.rx_pending() < HOST_RX_BACKLOG:
            self.hil_uart.line_receive(self.hil_port.read(HOST_RX_BACKLOG))
        if self.telem_uart.rx_pending() < HOST_RX_BACKLOG:
            self.telem_uart.line_receive(self.telem_port.read(HOST_RX_BACKLOG))
        if self.cfg.lockstep:
            self._run_lockstep()
        else:
            self._run_realtime(self._anchor[0] + self.host.now_us() - self._anchor[1])
        # telemetry before the HIL answer: by the time the plant has the answer, the ground
        # can read every telemetry byte of that tick
        self.telem_port.write(self.telem_uart.take_output())  # b"" retries a host backlog
        self.hil_port.write(self.hil_uart.take_output())

    def _run_realtime(self, target: int) -> None:
        clock = self.clock
        self._service()
        while clock.now_us < target:
            nxt = min(target, self._next_tick_us)
            for uart in (self.telem_uart, self.hil_uart):
                g = uart.rx_next_service_us(SUBSTEP_US)
                if g is not None and g < nxt:
                    nxt = g
            clock.advance_to(nxt)
            self._service()

    def _run_lockstep(self) -> None:
        """The CPU waits on its HIL UART: time passes until the wire is idle both ways."""
        uart = self.hil_uart
        clock = self.clock
        while True:
            t = uart.rx_wire_done_us()
            tx = uart.tx_done_us()
            if tx is not None and (t is None or tx > t):
                t = tx
            if t is None or t <= clock.now_us:
                return
            self._advance_lockstep(t, hil=True)

    def _advance_lockstep(self, t: int, *, hil: bool) -> None:
        """Lockstep: move the clock to ``t``. Telemetry is serviced on its 1 ms grid before
        ``t`` (and at ``t`` with ``hil``; without, the caller services ``t``: a tick); with
        ``hil`` the HIL UART is drained on its grid and at ``t``, the end of its wire."""
        clock = self.clock
        telem, hil_uart = self.telem_uart, self.hil_uart
        while True:
            nxt = t
            g = telem.rx_next_service_us(SUBSTEP_US)
            if g is not None and g < nxt:
                nxt = g
            h = hil_uart.rx_next_service_us(SUBSTEP_US) if hil else None
            if h is not None and h < nxt:
                nxt = h
            clock.advance_to(nxt)
            if nxt == t:
                if hil:
                    if g == t:
                        self._drain_telem()
                        self._housekeeping()
                    if h is not None:  # else nothing on the HIL wire nor in its ring
                        self._drain_hil()
                return
            if nxt == g:
                self._drain_telem()
                self._housekeeping()
            if nxt == h:
                self._drain_hil()

    def wait_hint_s(self) -> float | None:
        """How long the caller may wait for input before calling :meth:`step` again
        (``None``: until the HIL link has bytes; in lockstep only the plant moves time)."""
        if self.cfg.lockstep:
            return None
        if self.telem_uart.rx_pending() or not self.telem_uart.tx_idle():
            return 0.001
        due = self._next_tick_us - self.clock.now_us
        return min(max(due, 0) / 1e6, 0.01)

    def _drain_telem(self) -> None:
        data = self.telem_uart.read()
        if data:
            for frame in self.telem_parser.feed(data):
                self._on_telem(frame)

    def _drain_hil(self) -> None:
        data = self.hil_uart.read()
        if data:
            for frame in self.hil_parser.feed(data):
                self._on_hil(frame)

    def _service(self) -> None:
        """Real time: drain both UARTs, run the ticks that are due, then housekeeping."""
        self._drain_telem()
        self._drain_hil()
        while self.clock.now_us >= self._next_tick_us:
            self._next_tick_us += TICK_US
            sample = self.latest if self._latest_new else None
            self._latest_new = False
            self._tick(sample)
            self._send_actuators(self.latest.time_usec if self.latest else 0)
        self._housekeeping()

    def _abandon_on_idle(self) -> None:
        """Give up a partial frame once its UART has been idle (see RX_IDLE_ABANDON_US)."""
        if self.telem_parser.pending and self.telem_uart.rx_idle_us() >= RX_IDLE_ABANDON_US:
            for frame in self.telem_parser.abandon_partial():
                self._on_telem(frame)
        if self.hil_parser.pending and self.hil_uart.rx_idle_us() >= RX_IDLE_ABANDON_US:
            for frame in self.hil_parser.abandon_partial():
                self._on_hil(frame)

    def _housekeeping(self) -> None:
        """Telemetry streams due, board faults, signing timestamp, a requested reboot."""
        self._abandon_on_idle()
        now = self.clock.now_us
        self._pump_ftp()
        for mid in self.sched.due(now):
            self._send_stream(mid)
        self._check_board_faults()
        self._send_all(self.flightlog.service())  # the flight log's flash writes
        if self.signing.config is not None:
            self.signing.config.advance_from_board_clock(now)
            self.signing.save_periodically(now)
        if self._reboot:
            self.signing.save()  # else the timestamp restarts from the last save
            self._boot()

    def tx_drops(self) -> int:
        t, h = self.telem_uart, self.hil_uart
        return t.tx_dropped + t.tx_dropped_priority + h.tx_dropped + h.tx_dropped_priority

    def _check_board_faults(self) -> None:
        ovr = self.telem_uart.overruns + self.hil_uart.overruns
        if ovr != self._seen_overruns:
            self._seen_overruns = ovr
            self.faults |= B2_FAULT_UART_OVERRUN
            self.telem_uart.clear_ore()
            self.hil_uart.clear_ore()
        drops = self.tx_drops()
        if drops != self._seen_drops:
            self._seen_drops = drops
            self.faults |= B2_FAULT_TX_DROP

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
            sev = SEV_ERROR if out.state == 6 else SEV_INFO
            self._send_all(statustexts(sev, REASON_TEXT[Reason(out.reason)]))
            self._send(Out("B2_FC_STATUS", status_fields(self)))
        if self.commands.pending:
            texts = [PREARM_TEXT[PrearmFailure(p)] for p in out.prearm_failures]
            self._send_all(self.commands.tick_done(out.state, texts))
        if self.sched.control_due(self.ticks) and not self._telemetry_yields():
            self._send(Out("B2_CONTROL", control_fields(self, out), priority=False))

    def _send_actuators(self, time_usec: int) -> None:
        armed = self.last_out.armed if self.last_out else False
        fields = actuator_fields(time_usec, self.pwm.pulses(), armed, self.cfg.lockstep)
        self.hil_uart.send(self.hil_ser.pack("HIL_ACTUATOR_CONTROLS", **fields), priority=True)

    # --- dispatch -----------------------------------------------------------------------
    def _on_hil(self, frame: Frame) -> None:
        name = frame.name
        if name == "HIL_SENSOR":
            self.hil_in.on_sensor(frame.fields)
        elif name == "HIL_STATE_QUATERNION":
            sample = self.hil_in.on_state(frame.fields)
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

    def _on_telem(self, frame: Frame) -> None:
        f = frame.fields
        ts = f.get("target_system")
        if ts is not None:
            tc = f.get("target_component", 0)
            if ts not in (0, self.cfg.sysid) or tc not in (0, self.cfg.compid):
                self.wrong_target += 1
                return
        name = frame.name
        if name == "FILE_TRANSFER_PROTOCOL":
            sender = (frame.sysid, frame.compid)
            reply = self.ftp.handle(bytes(f["payload"]), sender, self.clock.now_us)
            if reply is not None:
                self._send_ftp(sender, reply)
        elif name == "COMMAND_LONG":
            self._send_all(self.commands.handle(frame))
        elif name == "COMMAND_INT":  # unsupported (COMMAND_LONG carries every command): say so
            self.commands.counters.unsupported += 1
            ack = {"command": f["command"], "result": 3, "target_system": frame.sysid,
                   "target_component": frame.compid}  # fmt: skip
            self._send(Out("COMMAND_ACK", ack))
        elif name in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            version = self.params.version
            self._send_all(self.param_service.handle(frame, self.core_state.fc_state))
            if self.params.version != version:
                self.core_cfg = self.params.config()
                self.core_state = core_reconfigure(self.core_cfg, self.core_state)
        elif name == "SETUP_SIGNING":
            outs = self.signing.setup(f, self.clock.now_us)
            self._apply_signing()
            self._send_all(outs)
            self.sched.set_signed(self.signing.config is not None)

    # --- output -------------------------------------------------------------------------
    def _send(self, out: Out) -> None:
        frame = self.telem_ser.pack(out.name, **out.fields)
        self.telem_uart.send(frame, priority=out.priority)

    def _send_all(self, outs: list[Out]) -> None:
        for o in outs:
            self._send(o)

    def _send_ftp(self, to: tuple[int, int], payload: bytes, priority: bool = True) -> None:
        fields = {"target_network": 0, "target_system": to[0], "target_component": to[1]}
        self._send(Out("FILE_TRANSFER_PROTOCOL", {**fields, "payload": payload}, priority))

    def _telemetry_yields(self) -> bool:
        """Outside flight a burst download has the link: only HEARTBEAT and B2_FC_STATUS go."""
        transfer = self.ftp.transferring(self.clock.now_us)
        return transfer and not FcState(self.core_state.fc_state).armed

    def _pump_ftp(self) -> None:
        """Burst packets, in turn with telemetry (replies go first), while the TX queue
        holds less than 3 FTP frames (2 when armed: telemetry keeps its share in flight)."""
        uart = self.telem_uart
        cap = (2 if FcState(self.core_state.fc_state).armed else 3) * FRAME_MAX_BYTES
        while uart.tx_queued_bytes() + FRAME_MAX_BYTES <= cap:
            packet = self.ftp.next_burst(self.clock.now_us)
            if packet is None:
                return
            self._send_ftp(packet.to, packet.payload, priority=False)

    def _send_stream(self, msgid: int) -> None:
        if self._telemetry_yields() and msgid not in (HEARTBEAT, B2_FC_STATUS):
            return
        if msgid == B2_CONTROL:
            if self.last_out is not None:
                self._send(Out("B2_CONTROL", control_fields(self, self.last_out), False))
            return
        if msgid == B2_LATERAL:
            if self.last_out is not None:
                self._send(Out("B2_LATERAL", lateral_fields(self, self.last_out), False))
            return
        self._send(build_stream(self, msgid))

    def shutdown(self) -> None:
        """Stop cleanly: close the FTP session, persist the signing timestamp."""
        self.ftp.close()
        self.flightlog.close()
        self.signing.save()
