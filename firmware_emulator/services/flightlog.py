"""The on-board flight log: every control tick of a flight, into flash (``/log/``).

Format: :mod:`protocols.flightlog` (``.b2l``: a header naming the vehicle, the firmware,
the parameters and the reference, then one 100-byte record per tick, each with its CRC).

**What is a flight.** Recording starts when the launch trigger fires (ARMED -> FLYING),
with the last :data:`PRETRIGGER_TICKS` ticks of ARMED kept in a RAM ring before it (the
hand holding the robot still, then the throw the trigger sensed), and stops
:data:`POST_TICKS` ticks after DONE or ABORT (the throttle cut and the descent), or at once
when the state machine leaves them (a new arming, a clear, a reboot). Being armed for a
minute without a throw costs nothing: the ring keeps only the last half second.

**Off the control path's hot loop.** The tick packs its record into a RAM block
(:meth:`FlightLogger.record`: a ``struct.pack`` and a CRC, no flash access); whole blocks
(:data:`BLOCK_RECORDS` records, 100 ms) are written to flash by :meth:`FlightLogger.service`,
which the main loop calls in housekeeping, after the tick, as a board's background flash
writer would. At most :data:`MAX_PENDING_BLOCKS` blocks wait in RAM (the budget in
``board.RAM_BUDGET``); records beyond that are dropped and counted. A block is written with
one ``pwrite`` at its offset: a flight computer killed mid-flight leaves every record that
reached flash readable (each has its CRC; a record cut by the kill is dropped by the reader),
and loses at most the RAM block.

**Bounded.** The logs share ``board.LOG_PARTITION_BYTES`` (512 KiB, about 52 s of flight).
When a flight opens, the oldest other flights are removed until the flight fits as its
reference says it will be (a STATUSTEXT says which; the running total of flights removed is
in every new log's header, ``flights_dropped``); a block that would still overflow the
partition removes the next oldest. When the flight being
recorded fills the partition alone, it is cut there (counted in ``dropped_records``).

**A failing flash never stops the flight.** Any flash error (ENOSPC, EIO, ...) ends the
recording of that flight with a STATUSTEXT naming it; the control loop goes on. At boot the
existing logs are listed to number the next flight; an unreadable one is skipped.
"""

from __future__ import annotations

import contextlib
from collections import deque
from dataclasses import dataclass

from firmware_emulator.board import LOG_PARTITION_BYTES, LOG_RAM_BYTES
from firmware_emulator.board.flash import FlashFile, FlashStore
from firmware_emulator.core import CoreState, SensorSample, TickOutputs
from firmware_emulator.services import Out, statustexts
from firmware_emulator.services.params import ParamTable
from firmware_emulator.services.refstore import ReferenceStore
from protocols.flightlog import (
    FLAG_BARO_ZEROED,
    FLAG_FRESH,
    FLAG_LATERAL,
    FLAG_SATURATED,
    PARAM_REAL32,
    POST_S,
    PRETRIGGER_S,
    RECORD,
    FlightLogError,
    Param,
    decode_header,
    encode_header,
    encode_record,
    flight_of,
    log_name,
)
from protocols.hil import TICK_US
from protocols.wire import LOG_DIR, FcState, MavSeverity

#: ARMED ticks kept before the trigger (the hold and the throw), and ticks recorded after
#: DONE / ABORT: the log's contract (``protocols.flightlog``) at the 100 Hz control rate.
PRETRIGGER_TICKS = round(PRETRIGGER_S * 1e6 / TICK_US)
POST_TICKS = round(POST_S * 1e6 / TICK_US)
#: Records per flash write (100 ms of flight, 1,000 bytes).
BLOCK_RECORDS = 10
#: Whole blocks that may wait in RAM for the flash.
MAX_PENDING_BLOCKS = 2
#: RAM the logger takes (``board.RAM_BUDGET``): the ring, the block being filled and the
#: blocks waiting for the flash (8,000 bytes).
RAM_BYTES = (PRETRIGGER_TICKS + (MAX_PENDING_BLOCKS + 1) * BLOCK_RECORDS) * RECORD.size
assert RAM_BYTES == LOG_RAM_BYTES, "board.LOG_RAM_BYTES is what the RAM budget reserves"
FIRMWARE = "b2fc 0.1.0"
_ARMED, _FLYING = int(FcState.ARMED), int(FcState.FLYING)
_ENDED = (int(FcState.DONE), int(FcState.ABORT))


@dataclass
class LogCounters:
    flights: int = 0  # logs opened since boot
    flights_dropped: int = 0  # removed to make room (total, as the headers carry it)
    records: int = 0  # records written to flash
    dropped_records: int = 0  # records lost (RAM full, partition full, flash error)
    write_errors: int = 0  # flash operations that failed


class FlightLogger:
    """Records flights into ``/log/`` (see the module doc)."""

    def __init__(  # noqa: PLR0917
        self,
        flash: FlashStore,
        params: ParamTable,
        refstore: ReferenceStore,
        sysid: int,
        compid: int,
        sw_version: int,
        *,
        partition_bytes: int = LOG_PARTITION_BYTES,
    ) -> None:
        self.flash = flash
        self.params = params
        self.refstore = refstore
        self.sysid, self.compid, self.sw_version = sysid, compid, sw_version
        self.partition_bytes = partition_bytes
        self.counters = LogCounters()
        self._ring: deque[tuple[int, bytes]] = deque(maxlen=PRETRIGGER_TICKS)
        self._block = bytearray()
        #: flash work for service(): ("open", start_us), ("block", bytes), ("close", None)
        self._pending: deque[tuple[str, object]] = deque()
        self._pending_bytes = 0
        self._recording = False
        self._post = 0
        self._file: FlashFile | None = None
        self._flight = -1
        self._offset = 0
        self._sizes: dict[int, int] = {}  # flight -> bytes it holds on flash
        self._held = (0, 0, 0)  # (acc_y, acc_z, pressure): the last fresh sample's
        self._messages: list[Out] = []
        self._next_flight, self.counters.flights_dropped = self._scan()

    # --- boot -------------------------------------------------------------------------------
    def _scan(self) -> tuple[int, int]:
        """``(next flight number, flights dropped so far)`` from the logs in flash."""
        try:
            entries = self.flash.listdir(LOG_DIR)
        except FileNotFoundError:  # a new flash: the directory exists from now on, so a
            try:  # ground station listing it before the first flight sees it empty
                self.flash.mkdir(LOG_DIR)
            except OSError as exc:
                self._fail(f"making {LOG_DIR}", exc)
            return 0, 0
        except OSError as exc:
            self._fail("listing the logs", exc)
            return 0, 0
        for e in entries:
            n = flight_of(e.name)
            if n is not None and not e.is_dir:
                self._sizes[n] = e.size
        if not self._sizes:
            return 0, 0
        newest = max(self._sizes)
        dropped = 0
        try:
            data = self.flash.read(f"{LOG_DIR}/{log_name(newest)}")
            if data is not None:
                dropped = decode_header(data).flights_dropped
        except (OSError, FlightLogError):
            pass  # an unreadable newest log: the count restarts, the numbering goes on
        return newest + 1, dropped

    # --- the tick (RAM only) ------------------------------------------------------------
    def record(
        self, now_us: int, st: CoreState, out: TickOutputs, sensor: SensorSample | None
    ) -> None:
        """Pack this tick's record (called by the control tick; never touches flash).
        ``sensor``: the tick's converted sample (None on a stale tick)."""
        fresh = sensor is not None and sensor.fresh
        if sensor is not None and fresh:
            self._held = (sensor.acc_y, sensor.acc_z, sensor.pressure)
        flags = (
            (FLAG_FRESH if fresh else 0)
            | (FLAG_SATURATED if out.saturated else 0)
            | (FLAG_BARO_ZEROED if out.baro_zeroed else 0)
            | (FLAG_LATERAL if out.lateral_active else 0)
        )
        acc_y, acc_z, pressure = self._held
        rec = encode_record((
            now_us & 0xFFFFFFFF, out.state, out.reason, flags, out.faults & 0xFF,
            st.pitch, st.pitch_rate, st.roll, st.roll_rate, st.yaw, st.yaw_rate,
            st.acc_x, acc_y, acc_z, pressure, out.alt_meas, out.climb_meas,
            out.ref_index & 0xFFFF, 0, out.pitch_ref, out.alt_ref, out.pitch_err, out.alt_err,
            out.tail_cmd, out.tail_rot_cmd, out.servo_left_us, out.servo_right_us,
            out.throttle_us, out.servo_fold_r_us, out.servo_fold_l_us, 0,
        ))  # fmt: skip
        state = out.state
        if not self._recording:
            if state == _FLYING and out.prev_state == _ARMED:
                self._begin(now_us)
            else:
                if state == _ARMED:
                    self._ring.append((now_us, rec))
                else:
                    self._ring.clear()
                return
        self._append(rec)
        if state in _ENDED:
            self._post -= 1
            if self._post <= 0:
                self._end()
        elif state != _FLYING:
            self._end()

    def _begin(self, now_us: int) -> None:
        """The trigger: a flight opens with the ring's records (their RAM is the blocks')."""
        self._recording = True
        self._post = POST_TICKS
        start = self._ring[0][0] if self._ring else now_us
        self._pending.append(("open", start))
        for _, rec in self._ring:
            self._append(rec, ring=True)
        self._ring.clear()

    def _append(self, rec: bytes, *, ring: bool = False) -> None:
        self._block += rec
        if len(self._block) < BLOCK_RECORDS * RECORD.size:
            return
        # RAM: the ring's records become blocks in place; live blocks wait in the rest
        if not ring and self._pending_bytes + len(self._block) > RAM_BYTES - len(self._block):
            self.counters.dropped_records += BLOCK_RECORDS
        else:
            self._pending.append(("block", bytes(self._block)))
            self._pending_bytes += len(self._block)
        self._block.clear()

    def _end(self) -> None:
        if self._block:
            self._pending.append(("block", bytes(self._block)))
            self._pending_bytes += len(self._block)
            self._block.clear()
        self._pending.append(("close", None))
        self._recording = False

    # --- housekeeping (the flash) --------------------------------------------------------
    def service(self) -> list[Out]:
        """Write what is due to flash; returns the STATUSTEXTs to send."""
        while self._pending:
            what, item = self._pending.popleft()
            if what == "open":
                assert isinstance(item, int)
                self._open(item)
            elif what == "block":
                assert isinstance(item, bytes)
                self._pending_bytes -= len(item)
                if self._file is not None:
                    self._write(item)
                else:  # the flight's log could not be opened or was cut
                    self.counters.dropped_records += len(item) // RECORD.size
            else:
                self._close_file()
        out, self._messages = self._messages, []
        return out

    def _header(self, flight: int, start_us: int) -> bytes:
        ref = self.refstore.active
        # as the parameter protocol shows them: REAL32 in engineering units (param_table.py)
        params = [Param(name, PARAM_REAL32, self.params.si(name)) for name in self.params.values]
        return encode_header(
            flight=flight,
            flights_dropped=self.counters.flights_dropped,
            start_us=start_us,
            firmware=FIRMWARE,
            sw_version=self.sw_version,
            sysid=self.sysid,
            compid=self.compid,
            ref_identity=self.refstore.identity if ref is not None else 0,
            ref_samples=ref.n_samples if ref is not None else 0,
            ref_period_us=ref.sample_period_us if ref is not None else 0,
            params=params,
        )

    def _open(self, start_us: int) -> None:
        self._flight = flight = self._next_flight
        self._next_flight += 1
        path = f"{LOG_DIR}/{log_name(flight)}"
        try:
            with contextlib.suppress(FileExistsError):
                self.flash.mkdir(LOG_DIR)
            # room for the whole flight as the reference says it will be, made now, so this
            # log's header counts the flights it displaced
            ref = self.refstore.active
            ticks = PRETRIGGER_TICKS + (ref.n_samples if ref is not None else 0) + POST_TICKS
            if not self._make_room(min(ticks * RECORD.size, self.partition_bytes // 2)):
                return
            header = self._header(flight, start_us)
            self._file = self.flash.open_write(path, truncate=True)
            self._sizes[flight] = 0
            self._file.write_at(0, header)
        except OSError as exc:
            self._fail(f"opening {path}", exc)
            self._abandon()
            return
        self._offset = self._sizes[flight] = len(header)
        self.counters.flights += 1

    def _make_room(self, size: int) -> bool:
        """Remove the oldest other flights until ``size`` more bytes fit; False (and the
        flight cut) when the flight being recorded fills the partition alone."""
        while sum(self._sizes.values()) + size > self.partition_bytes:
            others = sorted(n for n in self._sizes if n != self._flight)
            if not others:
                self._messages += statustexts(
                    MavSeverity.WARNING, f"flight log {self._flight}: partition full, cut here"
                )
                self._abandon()
                return False
            oldest = others[0]
            self.flash.remove(f"{LOG_DIR}/{log_name(oldest)}")
            del self._sizes[oldest]
            self.counters.flights_dropped += 1
            self._messages += statustexts(
                MavSeverity.NOTICE, f"flight log {oldest} removed to make room"
            )
        return True

    def _write(self, block: bytes) -> None:
        assert self._file is not None
        try:
            if not self._make_room(len(block)):
                self.counters.dropped_records += len(block) // RECORD.size
                return
            self._file.write_at(self._offset, block)
        except OSError as exc:
            self.counters.dropped_records += len(block) // RECORD.size
            self._fail(f"writing flight log {self._flight}", exc)
            self._abandon()
            return
        self._offset += len(block)
        self._sizes[self._flight] = self._offset
        self.counters.records += len(block) // RECORD.size

    def _close_file(self) -> None:
        if self._file is None:
            return
        f, self._file = self._file, None
        try:
            f.close()
        except OSError as exc:
            self._fail(f"closing flight log {self._flight}", exc)

    def _abandon(self) -> None:
        """Stop writing this flight (its file keeps what reached it)."""
        if self._file is not None:
            with contextlib.suppress(OSError):  # the failure that brought us here is reported
                self._file.close()
            self._file = None

    def _fail(self, what: str, exc: OSError) -> None:
        self.counters.write_errors += 1
        reason = exc.strerror or type(exc).__name__
        self._messages += statustexts(MavSeverity.WARNING, f"flight log: {what}: {reason}")

    @property
    def recording(self) -> bool:
        return self._recording

    def close(self) -> list[Out]:
        """Shutdown or reboot: the flight being recorded is written out and closed."""
        if self._recording:
            self._end()
        return self.service()
