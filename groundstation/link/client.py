"""Blocking calls on a connection, for the CLI, the TUI's workers and the HIL driver.

Each call runs one sans-I/O service with :func:`~groundstation.link.service.run_service`
in the calling thread. Never call these from the reader thread (a subscriber callback).
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from groundstation.errors import CommandRefused, LinkError, LinkTimeout
from groundstation.link import commands, ftp
from groundstation.link.b2_messages import B2FcStatus
from groundstation.link.commands import CommandResult, CommandService
from groundstation.link.connection import Connection
from groundstation.link.events import MessageEvent
from groundstation.link.ftp import DownloadResult, FtpDownload, FtpList, FtpUpload, UploadResult
from groundstation.link.params import Param, ParamRead, ParamReadAll, ParamWrite
from groundstation.link.service import run_service
from groundstation.link.signing import setup_signing_message
from protocols import b2r, dialect, flightlog
from protocols.ftp import MAX_DATA, ListEntry
from protocols.wire import (
    LOG_DIR,
    REF_DIR,
    REF_STORE_BYTES,
    STAGED_PATH,
    B2Command,
    FcState,
    MavCmd,
)

#: How long B2_FC_STATUS (2 Hz) may take to show a table active after its activation.
ACTIVATION_STATUS_TIMEOUT_S = 2.0


@dataclass(frozen=True, slots=True)
class ReferenceUpload:
    upload: UploadResult
    identity: int  # the table's content identity (protocols.b2r), confirmed active
    n_samples: int
    n_channels: int


def validate_reference(data: bytes, source: str = "reference") -> b2r.ReferenceTable:
    """Decode and check a ``.b2r`` locally, before anything is sent (ProtocolError if bad,
    or larger than the flight computer's reference store)."""
    try:
        if len(data) > REF_STORE_BYTES:
            raise b2r.ReferenceFormatError(
                f"{len(data)} bytes, larger than the flight computer's reference store "
                f"({REF_STORE_BYTES} bytes)"
            )
        table = b2r.decode(data)
        b2r.validate_for_flight(table)
    except b2r.ReferenceFormatError as exc:
        raise b2r.ReferenceFormatError(f"{source} is not a valid .b2r: {exc}") from exc
    return table


_ARMED = frozenset(s for s in FcState if s.armed)


@dataclass(frozen=True, slots=True)
class FlightLogInfo:
    """One on-board flight log as ``/log`` lists it."""

    flight: int
    path: str
    size: int  # bytes


class FlightComputer:
    """The flight computer's services over one :class:`Connection`."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn
        # FTP session ids and sequence numbers start at random, as MAVProxy's do: a reply
        # cached by the server for an earlier process (or one still on the link) never
        # answers a request of this one
        rng = random.SystemRandom()
        self._ftp_session = rng.randrange(256)
        self._ftp_seq = rng.randrange(65536)

    def _target(self) -> tuple[int, int]:
        return (self.conn.target_system, self.conn.target_component)

    # ---- parameters ----------------------------------------------------------------

    def read_params(self) -> dict[str, Param]:
        return run_service(self.conn, ParamReadAll(target=self._target()))

    def read_param(self, name: str) -> Param:
        return run_service(self.conn, ParamRead(name, target=self._target()))

    def set_param(self, name: str, value: float) -> Param:
        """Set (REAL32, engineering units) and confirm; returns the value the FC stored."""
        return run_service(self.conn, ParamWrite(name, value, target=self._target()))

    # ---- commands ------------------------------------------------------------------

    def command(self, service: CommandService) -> CommandResult:
        return run_service(self.conn, service)

    def arm(self) -> None:
        """Arm; confirmed by COMMAND_ACK, or by B2_FC_STATUS when the ACK is lost."""
        self._confirmed(lambda: commands.arm(True), lambda st: st.state in _ARMED)

    def disarm(self) -> None:
        """Disarm; confirmed by COMMAND_ACK, or by B2_FC_STATUS when the ACK is lost."""
        self._confirmed(lambda: commands.arm(False), lambda st: st.state not in _ARMED)

    def _confirmed(
        self,
        make: Callable[[], CommandService],
        done: Callable[[B2FcStatus], bool],
        *,
        rounds: int = 2,
        status_timeout_s: float = 2.0,
    ) -> None:
        """Run an idempotent command, confirmed by its COMMAND_ACK or by the flight
        computer's own B2_FC_STATUS showing its effect.

        On a lossy link the ACK can be lost after the command took effect; the status
        stream then decides, and only when it does not show the effect is the command
        sent again. A refusal (DENIED, ...) is final at once.
        """
        last: LinkTimeout | None = None
        for _ in range(rounds):
            try:
                self.command(make())
                return
            except LinkTimeout as exc:
                last = exc
            try:
                self.wait_for(
                    B2FcStatus,
                    status_timeout_s,
                    lambda ev: isinstance(ev.message, B2FcStatus) and done(ev.message),
                )
                return
            except LinkTimeout:
                continue
        assert last is not None
        raise last

    def clear_faults(self) -> CommandResult:
        return self.command(CommandService(B2Command.CLEAR_FAULTS))

    # ---- files (MAVLink FTP) ------------------------------------------------------

    def _ftp_kw(self) -> dict[str, Any]:
        """The link's facts and fresh ids (next session, seqs far from the last ones) for
        the next FTP service."""
        self._ftp_session = (self._ftp_session + 1) & 0xFF
        self._ftp_seq = (self._ftp_seq + 4096) & 0xFFFF
        return {
            "baud": self.conn.baud,
            "signed": self.conn.codec.signing_enabled,
            "target": self._target(),
            "session": self._ftp_session,
            "seq": self._ftp_seq,
        }

    def stage_reference(
        self,
        data: bytes,
        *,
        on_progress: Callable[[int, int], None] | None = None,
        window: int = 6,
        chunk_size: int = MAX_DATA,
    ) -> UploadResult:
        """Validate locally and upload to ``/ref/staged.b2r``, checked by CalcFileCRC32;
        the table is not activated (:meth:`upload_reference` does both)."""
        validate_reference(data)
        up = FtpUpload(
            data,
            STAGED_PATH,
            window=window,
            chunk_size=chunk_size,
            on_progress=on_progress,
            **self._ftp_kw(),
        )
        try:
            result = run_service(self.conn, up)
        except (LinkError, CommandRefused) as exc:
            raise type(exc)(
                f"upload of the reference failed: {exc}; the previous reference stays active"
            ) from exc
        return result

    def download(
        self, path: str, *, on_progress: Callable[[int, int], None] | None = None
    ) -> DownloadResult:
        """A file of the flight computer by BurstReadFile, checked by CalcFileCRC32."""
        return run_service(self.conn, FtpDownload(path, on_progress=on_progress, **self._ftp_kw()))

    def list_directory(self, path: str = REF_DIR) -> list[ListEntry]:
        """The entries of a directory of the flight computer (skips left out)."""
        entries = run_service(self.conn, FtpList(path, **self._ftp_kw()))
        return [e for e in entries if e.kind != "S"]

    def list_flight_logs(self) -> list[FlightLogInfo]:
        """The on-board flight logs in ``/log`` (``protocols.flightlog``), oldest first."""
        logs = []
        for e in self.list_directory(LOG_DIR):
            n = flightlog.flight_of(e.name)
            if n is not None and not e.is_dir:
                logs.append(FlightLogInfo(n, f"{LOG_DIR}/{e.name}", e.size))
        return sorted(logs, key=lambda i: i.flight)

    def download_flight_log(
        self, flight: int, *, on_progress: Callable[[int, int], None] | None = None
    ) -> DownloadResult:
        """Flight ``flight``'s log by BurstReadFile, checked by CalcFileCRC32 (its content
        is checked by whoever decodes it: ``protocols.flightlog.decode``)."""
        return self.download(f"{LOG_DIR}/{flightlog.log_name(flight)}", on_progress=on_progress)

    def remove_file(self, path: str) -> None:
        run_service(self.conn, ftp.remove_file(path, **self._ftp_kw()))

    def remove_directory(self, path: str) -> None:
        run_service(self.conn, ftp.remove_directory(path, **self._ftp_kw()))

    def rename(self, old: str, new: str) -> None:
        run_service(self.conn, ftp.rename(old, new, **self._ftp_kw()))

    def file_crc32(self, path: str) -> int:
        """CalcFileCRC32 of a file of the flight computer (``protocols.ftp.file_crc32``)."""
        reply = run_service(self.conn, ftp.calc_crc32(path, **self._ftp_kw()))
        return int.from_bytes(reply.data[:4], "little")

    # ---- reference upload ----------------------------------------------------------

    def upload_reference(
        self,
        data: bytes,
        *,
        on_progress: Callable[[int, int], None] | None = None,
        window: int = 6,
        chunk_size: int = MAX_DATA,
    ) -> ReferenceUpload:
        """Validate locally, upload by FTP, check the transfer's CRC, activate the table by
        its identity and confirm that identity in B2_FC_STATUS.

        A failure at any step leaves the flight computer's previous reference active
        (the staged file is only activated when its identity is the one asked for).
        """
        table = validate_reference(data)
        result = self.stage_reference(
            data, on_progress=on_progress, window=window, chunk_size=chunk_size
        )
        try:
            self._activate(table.identity)
        except (LinkError, CommandRefused) as exc:
            raise type(exc)(f"{exc}; the previous reference stays active") from exc
        return ReferenceUpload(result, table.identity, table.n_samples, len(table.channels))

    def _activate(self, identity: int) -> None:
        """Activate the staged table by its identity (idempotent), then confirm that the
        flight computer reports it active: an ACK alone is not enough."""

        def active(st: B2FcStatus) -> bool:
            return st.ref_id == identity

        self._confirmed(lambda: commands.activate_reference(identity), active)
        try:
            self.wait_for(
                B2FcStatus,
                ACTIVATION_STATUS_TIMEOUT_S,
                lambda ev: isinstance(ev.message, B2FcStatus) and active(ev.message),
            )
        except LinkTimeout:
            raise LinkError(
                f"the flight computer did not report table 0x{identity:08x} active within "
                f"{ACTIVATION_STATUS_TIMEOUT_S:g} s of activating it"
            ) from None

    # ---- status and signing --------------------------------------------------------

    def wait_status(self, timeout: float) -> B2FcStatus:
        """The next B2_FC_STATUS (LinkTimeout if none within ``timeout`` s)."""
        ev = self.wait_for(B2FcStatus, timeout)
        assert isinstance(ev.message, B2FcStatus)
        return ev.message

    def wait_for(
        self,
        kind: type,
        timeout: float,
        predicate: Callable[[MessageEvent], bool] | None = None,
    ) -> MessageEvent:
        clock = self.conn.clock
        with self.conn.queue((kind,)) as q:
            deadline = clock.monotonic() + timeout
            while clock.monotonic() < deadline:
                ev = q.get(timeout=min(0.05, max(0.0, deadline - clock.monotonic())))
                if (
                    isinstance(ev, MessageEvent)
                    and (ev.sysid, ev.compid) == self._target()
                    and (predicate is None or predicate(ev))
                ):
                    return ev
        raise LinkTimeout(f"no {kind.__name__} from the flight computer within {timeout:g} s")

    def sign_with(self, key: bytes | None) -> None:
        """Sign this connection's traffic with ``key`` and accept only frames signed with it
        (``None``: unsigned both ways)."""
        if key is None:
            self.conn.disable_signing()
        else:
            self.conn.enable_signing(key)

    def answers_signed(self, timeout: float = 2.0) -> bool:
        """A signed round trip with the connection's key: does the flight computer answer a
        command signed with it, with an answer signed with it?

        The command is REQUEST_MESSAGE(HEARTBEAT) (harmless, answered in any state); any
        COMMAND_ACK counts, a refusal too, since the codec accepts only frames that verify
        with the key and the flight computer answers only frames that verify with its own."""
        probe = CommandService(
            MavCmd.REQUEST_MESSAGE,
            (dialect.load().MAVLINK_MSG_ID_HEARTBEAT,),
            target=self._target(),
            timeout_s=timeout / 4,
            retries=3,
        )
        try:
            self.command(probe)
        except CommandRefused:
            return True
        except LinkTimeout:
            return False
        return True

    def setup_signing(self, key: bytes, *, attempts: int = 3, timeout: float = 2.0) -> None:
        """Give the flight computer ``key`` and sign everything with it from now on.

        The SETUP_SIGNING goes as the connection signs now: unsigned to a flight computer
        without a key, signed with its key to change it (one that signs drops anything
        else). SETUP_SIGNING has no ACK: success is a signed round trip with the new key
        (:meth:`answers_signed`). After ``attempts`` without one, LinkError, and the
        connection signs as before (the flight computer may hold either key: a lost answer
        and a refusal look the same).
        """
        current = self.conn.codec.signing_key
        for _ in range(attempts):
            self.sign_with(current)
            msg = setup_signing_message(key, self.conn.clock.time_us(), target=self._target())
            self.conn.send(msg)
            self.conn.enable_signing(key, initial_timestamp=msg.initial_timestamp)
            if self.answers_signed(timeout):
                return
        self.sign_with(current)
        raise LinkError(
            f"the flight computer did not answer signed with the new key after {attempts} "
            "SETUP_SIGNING"
        )
