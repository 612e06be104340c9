"""After a HIL flight: the flight computer's own log of it, downloaded as a user would.

The flight computer closes a flight's log ``protocols.flightlog.POST_S`` after it reached
DONE or ABORT (:mod:`firmware_emulator.services.flightlog`). :func:`fetch` keeps the
session ticking (the vehicle on the floor or still falling) while the ground waits for that,
lists ``/log`` by FTP and downloads the newest log by BurstReadFile (CalcFileCRC32 checked),
all on the virtual clock like the upload before the flight (``HilSession.run``, within its
setup timeout). The
bytes are the flight computer's flash, not the plant's truth: what ``b2gs fit-model`` fits.
"""

from __future__ import annotations

from collections.abc import Callable

from groundstation.errors import HilError
from groundstation.hil.ground import FcObserver
from groundstation.hil.lockstep import TickRecord
from groundstation.hil.session import HilSession
from groundstation.link.events import MessageEvent
from groundstation.link.ftp import DownloadResult, FtpDownload, FtpList
from groundstation.link.service import Outgoing, Service
from protocols import flightlog
from protocols.hil import TELEMETRY_BAUD
from protocols.wire import LOG_DIR, FcState

_ENDED = (FcState.DONE, FcState.ABORT)


class LogClosed(Service[float]):
    """Done once the flight computer has been in DONE or ABORT for ``POST_S`` (and a tick):
    its log of the flight is then complete in flash. Result: the virtual time it ended."""

    def __init__(self, observer: FcObserver) -> None:
        self.observer = observer
        self.ended_at: float | None = None

    def start(self, now: float) -> Outgoing:
        return self.poll(now)

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
        return self.poll(now)

    def poll(self, now: float) -> Outgoing:
        if self.ended_at is None and self.observer.state in _ENDED:
            self.ended_at = now
        if self.ended_at is not None and now >= self.ended_at + flightlog.POST_S + 0.05:
            self.done = True
        return []

    def result(self) -> float:
        assert self.ended_at is not None
        return self.ended_at


def fetch(session: HilSession, *, on_tick: Callable[[TickRecord], None] | None = None) -> bytes:
    """The newest flight log of the session's flight computer, after the flight that just
    ended (the session ticking on meanwhile)."""
    assert session.ground is not None
    found = session.run(
        [
            ("log closed", LogClosed(session.ground.observer)),
            # sessions and sequence numbers apart from the upload's (the server's resend cache)
            ("log list", FtpList(LOG_DIR, baud=TELEMETRY_BAUD, session=1, seq=4096)),
        ],
        on_tick=on_tick,
    )
    logs = sorted(n for e in found["log list"] if (n := flightlog.flight_of(e.name)) is not None)
    if not logs:
        raise HilError(f"the flight computer's {LOG_DIR} holds no flight log")
    path = f"{LOG_DIR}/{flightlog.log_name(logs[-1])}"
    download = FtpDownload(path, baud=TELEMETRY_BAUD, session=2, seq=8192)
    result: DownloadResult = session.run([("log", download)], on_tick=on_tick)["log"]
    return result.data
