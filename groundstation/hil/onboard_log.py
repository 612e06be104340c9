"""After a HIL flight: the flight computer's own log of it, downloaded as a user would.

The flight computer closes a flight's log ``protocols.flightlog.POST_S`` after it reached
DONE or ABORT (:mod:`firmware_emulator.services.flightlog`). :func:`fetch` keeps the
lockstep loop running (the vehicle on the floor or still falling) while the ground session
waits for that, lists ``/log`` by FTP and downloads the newest log by BurstReadFile
(CalcFileCRC32 checked), all on the virtual clock like the upload before the flight. The
bytes are the flight computer's flash, not the plant's truth: what ``b2gs fit-model`` fits.
"""

from __future__ import annotations

from groundstation.errors import HilError
from groundstation.hil.ground import FcObserver, GroundSession
from groundstation.hil.lockstep import LockstepDriver
from groundstation.link.events import MessageEvent
from groundstation.link.ftp import DownloadResult, FtpDownload, FtpList
from groundstation.link.service import Outgoing, Service
from protocols import flightlog
from protocols.hil import TELEMETRY_BAUD
from protocols.wire import LOG_DIR, FcState

#: Virtual seconds the download may take after the flight (a 30 kB log takes about 3).
FETCH_TIMEOUT_S = 30.0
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


def fetch(driver: LockstepDriver, session: GroundSession) -> bytes:
    """The newest flight log of the flight computer, after the flight that just ended."""
    found: dict[str, DownloadResult] = {}

    def on_done(name: str, result: object) -> None:
        if name == "log list":
            assert isinstance(result, list)
            logs = sorted(n for e in result if (n := flightlog.flight_of(e.name)) is not None)
            if not logs:
                raise HilError(f"the flight computer's {LOG_DIR} holds no flight log")
            path = f"{LOG_DIR}/{flightlog.log_name(logs[-1])}"
            session.add("log", FtpDownload(path, baud=TELEMETRY_BAUD, session=2, seq=8192))
        elif name == "log":
            assert isinstance(result, DownloadResult)
            found["log"] = result

    session.on_done = on_done
    session.add("log closed", LogClosed(session.observer))
    # sessions and sequence numbers apart from the upload's (the server's resend cache)
    session.add("log list", FtpList(LOG_DIR, baud=TELEMETRY_BAUD, session=1, seq=4096))
    start = driver.records[-1].time_usec if driver.records else 0
    while "log" not in found:
        rec = driver.step()
        if rec.time_usec - start > FETCH_TIMEOUT_S * 1e6:
            raise HilError(
                f"the flight log was not downloaded within {FETCH_TIMEOUT_S:g} s of virtual "
                "time after the flight"
            )
    return found["log"].data
