"""The board's main loop: time, UARTs and when the firmware is serviced (:class:`BoardLoop`).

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

What happens at those points is the firmware's (:class:`~firmware_emulator.firmware.Firmware`
implements the hooks): a frame from either link, a real-time tick, housekeeping.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from firmware_emulator.board import HIL_TX_QUEUE_BYTES, TELEM_TX_QUEUE_BYTES, UART_RX_DMA_BYTES
from firmware_emulator.board.clock import BoardClock, HilTimebase, HostClock
from firmware_emulator.board.hostport import HostPort
from firmware_emulator.board.uart import Uart
from firmware_emulator.mavlink import Dialect, Frame, Parser
from protocols.hil import TICK_US
from protocols.wire import Fault

SUBSTEP_US = 1000
#: Bytes a UART's wire may hold ahead of the line (1.4 s at 115200 baud); see step().
HOST_RX_BACKLOG = 16384
#: A frame still incomplete after the RX line has been idle this long is abandoned (the IDLE
#: flag after DMA reception, as STM32 firmware uses it). Well above the 1 ms gaps a USB
#: full-speed serial adapter leaves between the 64-byte packets of one frame, and above the
#: scheduling stalls of a loaded host feeding a pty; below the 50 ms FTP ACK timeout, so a
#: corrupt LEN costs at most the first retry.
RX_IDLE_ABANDON_US = 20_000


class BoardLoop(ABC):
    """Clock, the two UARTs with their parsers, and the servicing schedule (module docstring)."""

    def __init__(
        self,
        telem: HostPort,
        hil: HostPort,
        host_clock: HostClock | None,
        *,
        telem_baud: int,
        hil_baud: int,
        lockstep: bool,
    ) -> None:
        self.lockstep = lockstep
        self.telem_port = telem
        self.hil_port = hil
        self.host = host_clock or HostClock()
        self.clock = BoardClock()
        self.timebase = HilTimebase()
        self.telem_uart = Uart(
            "USART1", telem_baud, self.clock,
            rx_buffer=UART_RX_DMA_BYTES, tx_queue_bytes=TELEM_TX_QUEUE_BYTES,
        )  # fmt: skip
        self.hil_uart = Uart(
            "USART2", hil_baud, self.clock,
            rx_buffer=UART_RX_DMA_BYTES, tx_queue_bytes=HIL_TX_QUEUE_BYTES,
        )  # fmt: skip
        self.dialect = Dialect.load()
        self.telem_parser = Parser(self.dialect)
        self.hil_parser = Parser(self.dialect)
        self._next_tick_us = 0
        self._seen_overruns = self._seen_drops = 0
        self._anchor = (0, self.host.now_us())  # (board us, host us): real-time board clock

    # --- what the firmware does at the servicing points ------------------------------------
    @abstractmethod
    def _on_telem(self, frame: Frame) -> None: ...

    @abstractmethod
    def _on_hil(self, frame: Frame) -> None: ...

    @abstractmethod
    def _realtime_tick(self) -> None:
        """Real time: one control tick is due."""

    @abstractmethod
    def _housekeeping(self) -> None:
        """Telemetry due, board faults, ...: after every drain of the telemetry UART."""

    # --- the loop ----------------------------------------------------------------------------
    def session_active(self) -> bool:
        """Lockstep and the plant's first HIL pair has arrived (board time follows it)."""
        return self.lockstep and self.timebase.active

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
        if self.lockstep:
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
        if self.lockstep:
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
            self._realtime_tick()
        self._housekeeping()

    def _abandon_on_idle(self) -> None:
        """Give up a partial frame once its UART has been idle (see RX_IDLE_ABANDON_US)."""
        if self.telem_parser.pending and self.telem_uart.rx_idle_us() >= RX_IDLE_ABANDON_US:
            for frame in self.telem_parser.abandon_partial():
                self._on_telem(frame)
        if self.hil_parser.pending and self.hil_uart.rx_idle_us() >= RX_IDLE_ABANDON_US:
            for frame in self.hil_parser.abandon_partial():
                self._on_hil(frame)

    def tx_drops(self) -> int:
        t, h = self.telem_uart, self.hil_uart
        return t.tx_dropped + t.tx_dropped_priority + h.tx_dropped + h.tx_dropped_priority

    def board_faults(self) -> Fault:
        """``UART_OVERRUN`` / ``TX_DROP`` when either UART overran (ORE, then cleared) or
        dropped a frame since the last call."""
        found = Fault(0)
        ovr = self.telem_uart.overruns + self.hil_uart.overruns
        if ovr != self._seen_overruns:
            self._seen_overruns = ovr
            found |= Fault.UART_OVERRUN
            self.telem_uart.clear_ore()
            self.hil_uart.clear_ore()
        drops = self.tx_drops()
        if drops != self._seen_drops:
            self._seen_drops = drops
            found |= Fault.TX_DROP
        return found
