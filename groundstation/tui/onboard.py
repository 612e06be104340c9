"""What the screens may ask of the flight computer's on-board flight logs (``/log``, ``.b2l``:
:mod:`protocols.flightlog`), and what they get back.

:class:`OnboardLogs` is part of :class:`groundstation.tui.model.Backend`; the real adapter is
:class:`groundstation.tui.backend.onboard.OnboardLogsLink`, over the same client as
``b2gs logs`` (:class:`groundstation.link.client.FlightComputer`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class OnboardLog:
    """One flight log in the flight computer's ``/log``, as its listing states it."""

    flight: int
    path: str  # on the flight computer: /log/NNNNNN.b2l
    size: int  # bytes


@dataclass(frozen=True)
class OnboardDownload:
    """A flight log downloaded (CRC-checked, decoded) and written."""

    flight: int
    target: Path
    size: int
    crc32: int  # CalcFileCRC32 of the transfer, equal to the bytes written
    elapsed_s: float
    retransmissions: int
    summary: str  # the log's one line, as b2gs logs download prints it


class OnboardLogs(ABC):
    """The on-board flight logs (blocking: run in thread workers)."""

    @abstractmethod
    def onboard_logs(self) -> Sequence[OnboardLog]:
        """The flight computer's ``/log`` by MAVLink FTP, oldest first (LinkError when not
        connected)."""

    @abstractmethod
    def onboard_log_target(self, flight: int) -> Path:
        """Where :meth:`download_onboard_log` writes flight ``flight`` (``NNNNNN.b2l`` in the
        logs directory), to ask before replacing it."""

    @abstractmethod
    def download_onboard_log(
        self, flight: int, progress: Callable[[int, int], None], *, force: bool = False
    ) -> OnboardDownload:
        """Download flight ``flight`` by FTP (BurstReadFile, checked by CalcFileCRC32), decode
        it and write it to :meth:`onboard_log_target`; an existing file is replaced only with
        ``force`` (OutputError otherwise)."""
