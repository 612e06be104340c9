"""MAVLink FTP server of the flight computer (https://mavlink.io/en/services/ftp.html).

Every opcode of the spec, with the reply and NAK rules of PX4's ``MavlinkFTP`` and
ArduPilot's ``GCS_FTP`` (read, not copied), so MAVProxy, QGroundControl, MAVSDK and
pymavlink's ``mavftp`` work with it unchanged:

* :mod:`.server`: sessions bound to the sender, the per-sender resend cache, BurstReadFile;
* :mod:`.files`: what a request may do to the flash (confinement, the ROM mount, the /ref/
  budgets) and how a flash error becomes a NAK.

``FtpServer(flash, rom={"/etc/parameters.json": data})`` adds read-only files;
``handle(payload, sender, now_us)`` answers a request; ``streaming()`` / ``next_burst(now_us)``
feed a burst to the TX queue.
"""

from firmware_emulator.services.ftp.files import FtpCounters
from firmware_emulator.services.ftp.server import (
    FRAME_MAX_BYTES,
    RAM_BYTES,
    BurstPacket,
    FtpServer,
    Sender,
)

__all__ = ["FRAME_MAX_BYTES", "RAM_BYTES", "BurstPacket", "FtpCounters", "FtpServer", "Sender"]
