"""The telemetry link's downlink: what the flight computer sends on it, and when.

:class:`Downlink` sits between the board's servicing loop (:class:`BoardLoop`) and the
firmware (:class:`~firmware_emulator.firmware.Firmware`, which sets the state it reads):

* replies are packed all or nothing (:meth:`Downlink._send_all`: a message the codec cannot
  carry raises before any of them is queued, and the dispatch guard answers instead);
* telemetry streams, when the scheduler says they are due, are built from a
  :class:`TelemetrySnapshot` (never from the firmware itself); B2_CONTROL and B2_LATERAL
  from the last tick;
* FTP burst packets go in turn with telemetry (replies first) while the TX queue holds less
  than 3 FTP frames (2 when armed: telemetry keeps its share in flight); outside flight a
  burst download has the link, and telemetry but HEARTBEAT and B2_FC_STATUS yields.
"""

from __future__ import annotations

from firmware_emulator.board.pwm import PwmOutputs
from firmware_emulator.core import CoreState, TickOutputs
from firmware_emulator.hil_io import HilSample
from firmware_emulator.mainloop import BoardLoop
from firmware_emulator.mavlink import Serializer
from firmware_emulator.services import Out
from firmware_emulator.services.ftp import FRAME_MAX_BYTES, FtpServer
from firmware_emulator.services.refstore import ReferenceStore
from firmware_emulator.services.signing_store import SigningStore
from firmware_emulator.services.telemetry import (
    B2_CONTROL,
    B2_FC_STATUS,
    B2_LATERAL,
    HEARTBEAT,
)
from firmware_emulator.services.telemetry_msgs import (
    TelemetrySnapshot,
    boot_ms,
    build_stream,
    control_fields,
    lateral_fields,
)
from protocols.wire import FcState


def ftp_out(to: tuple[int, int], payload: bytes, priority: bool = True) -> Out:
    """A FILE_TRANSFER_PROTOCOL message to ``to`` (sysid, compid)."""
    fields = {"target_network": 0, "target_system": to[0], "target_component": to[1]}
    return Out("FILE_TRANSFER_PROTOCOL", {**fields, "payload": payload}, priority)


class Downlink(BoardLoop):
    """The frames the firmware puts on the telemetry UART (module docstring)."""

    # the firmware's state the downlink reports (set by Firmware at boot and every tick)
    telem_ser: Serializer
    pwm: PwmOutputs
    boot_us: int
    faults: int
    core_state: CoreState
    last_out: TickOutputs | None
    latest: HilSample | None
    refstore: ReferenceStore
    signing: SigningStore
    ftp: FtpServer

    def _send(self, out: Out) -> None:
        self._send_all([out])

    def _send_all(self, outs: list[Out]) -> None:
        """Pack every message, then queue them: a message that cannot be packed raises
        before any of them is sent (the guard then answers instead)."""
        packed = [(self.telem_ser.pack(o.name, **o.fields), o.priority) for o in outs]
        for frame, priority in packed:
            self.telem_uart.send(frame, priority=priority)

    def _boot_ms(self) -> int:
        return boot_ms(self.clock.now_us, self.boot_us)

    def snapshot(self) -> TelemetrySnapshot:
        """What the telemetry messages report, now."""
        tp, hp = self.telem_parser.counters, self.hil_parser.counters
        st = self.core_state
        return TelemetrySnapshot(
            now_us=self.clock.now_us,
            time_boot_ms=self._boot_ms(),
            fc_state=st.fc_state,
            held_pitch=st.pitch,
            trigger_time_us=st.trigger_time_us,
            faults=st.faults | self.faults,
            ref_id=self.refstore.identity if self.refstore.active is not None else 0,
            signing=self.signing.config is not None,
            tx_dropped=self.tx_drops(),
            uart_overruns=self.telem_uart.overruns + self.hil_uart.overruns,
            rx_bad_crc=tp.bad_crc + hp.bad_crc,
            rx_bad_signature=tp.bad_signature + tp.unsigned_refused + tp.replayed,
            rx_dropped_bytes=tp.dropped_bytes + hp.dropped_bytes,
            pulses=self.pwm.pulses(),
            sample=self.latest,
        )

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
            self._send(ftp_out(packet.to, packet.payload, priority=False))

    def _send_stream(self, msgid: int) -> None:
        if self._telemetry_yields() and msgid not in (HEARTBEAT, B2_FC_STATUS):
            return
        if msgid not in (B2_CONTROL, B2_LATERAL):
            self._send(build_stream(self.snapshot(), msgid))
        elif (out := self.last_out) is not None:  # both from the last tick
            t = self._boot_ms()
            if msgid == B2_CONTROL:
                self._send(Out("B2_CONTROL", control_fields(t, out), priority=False))
            else:
                fields = lateral_fields(t, self.core_state.roll_rate, out)
                self._send(Out("B2_LATERAL", fields, priority=False))
