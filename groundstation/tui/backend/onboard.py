"""The on-board flight logs side of the backend: list ``/log`` and download a ``.b2l`` into the
logs directory, by the same client calls as ``b2gs logs list | download``
(:meth:`FlightComputer.list_flight_logs`, :meth:`FlightComputer.download_flight_log`)."""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path

from groundstation.errors import LinkError
from groundstation.fileio import check_output, write_atomic
from groundstation.link.client import FlightComputer
from groundstation.telemetry.flightlog import decode_flight_log, describe_flight_log
from groundstation.tui.config import TuiConfig
from groundstation.tui.onboard import OnboardDownload, OnboardLog, OnboardLogs
from protocols import flightlog
from protocols.ftp import file_crc32


class OnboardLogsLink(OnboardLogs):
    """Mixed into :class:`groundstation.tui.backend.link.LinkBackend`, which provides the
    connected flight computer (``_require``) and the configuration (``config.log_dir``)."""

    config: TuiConfig

    @abstractmethod
    def _require(self) -> FlightComputer: ...

    def onboard_logs(self) -> Sequence[OnboardLog]:
        fc = self._require()
        return tuple(OnboardLog(i.flight, i.path, i.size) for i in fc.list_flight_logs())

    def onboard_log_target(self, flight: int) -> Path:
        return self.config.log_dir / flightlog.log_name(flight)

    def download_onboard_log(
        self, flight: int, progress: Callable[[int, int], None], *, force: bool = False
    ) -> OnboardDownload:
        target = self.onboard_log_target(flight)
        target.parent.mkdir(parents=True, exist_ok=True)
        check_output(target, force=force, what="flight log")  # refused before the transfer
        fc = self._require()
        res = fc.download_flight_log(flight, on_progress=progress)
        if file_crc32(res.data) != res.crc32:  # the FTP service checks this too
            raise LinkError(
                f"flight log {res.path}: CRC32 mismatch (data 0x{file_crc32(res.data):08x}, "
                f"flight computer 0x{res.crc32:08x})"
            )
        log = decode_flight_log(res.data, f"flight log {res.path}")
        check_output(target, force=force, what="flight log")  # none appeared meanwhile
        write_atomic(target, res.data)
        return OnboardDownload(
            flight,
            target,
            len(res.data),
            res.crc32,
            res.elapsed_s,
            res.retransmissions,
            describe_flight_log(log),
        )
