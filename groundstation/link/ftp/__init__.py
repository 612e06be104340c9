"""MAVLink FTP client services (https://mavlink.io/en/services/ftp.html), sans-I/O.

* :class:`FtpUpload`: CreateFile, pipelined WriteFile, TerminateSession, CalcFileCRC32;
* :class:`FtpDownload`: OpenFileRO, BurstReadFile (holes by ReadFile), TerminateSession,
  CalcFileCRC32;
* :class:`FtpList`, and one-request services (:func:`remove_file`, :func:`remove_directory`,
  :func:`rename`, :func:`calc_crc32`).

Run them with :func:`groundstation.link.service.run_service`, or through
:class:`groundstation.link.client.FlightComputer`. The timing and retry rules they share are
in :mod:`groundstation.link.ftp.base` and :mod:`groundstation.link.ftp.window`.
"""

from groundstation.link.ftp.base import FtpRefused
from groundstation.link.ftp.download import DownloadResult, FtpDownload
from groundstation.link.ftp.simple import (
    FtpList,
    FtpRequest,
    calc_crc32,
    remove_directory,
    remove_file,
    rename,
)
from groundstation.link.ftp.upload import FtpUpload, UploadResult
from groundstation.link.ftp.window import ChunkSizer

__all__ = [
    "ChunkSizer",
    "DownloadResult",
    "FtpDownload",
    "FtpList",
    "FtpRefused",
    "FtpRequest",
    "FtpUpload",
    "UploadResult",
    "calc_crc32",
    "remove_directory",
    "remove_file",
    "rename",
]
