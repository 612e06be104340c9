"""``b2gs upload``: a ``.b2r`` reference by MAVLink FTP, activated by its identity.

The file is checked before the port is opened: a regular file (a FIFO would hang, a device
never ends), no larger than the flight computer's reference store
(:data:`protocols.wire.REF_STORE_BYTES`), a valid ``.b2r`` with the channels the flight
computer needs.
"""

from __future__ import annotations

import argparse

from groundstation.cli.connect import add_port_arguments, connect, transfer_progress
from groundstation.fileio import read_input, shown
from groundstation.link.client import FlightComputer, validate_reference
from protocols.wire import REF_STORE_BYTES


def _upload(args: argparse.Namespace) -> int:
    name = shown(args.file)
    data = read_input(
        args.file,
        what="reference",
        max_bytes=REF_STORE_BYTES,
        limit="the flight computer's reference store",
    )
    table = validate_reference(data, f"reference {name}")  # before anything is sent
    progress = transfer_progress(args.quiet)

    with connect(args) as conn:
        result = FlightComputer(conn).upload_reference(data, on_progress=progress)
    up = result.upload
    print(
        f"uploaded {name}: {up.size} bytes, {table.n_samples} samples x "
        f"{len(table.channels)} channels, transfer CRC32 0x{up.crc32:08x}, "
        f"in {up.elapsed_s:.2f} s ({up.retransmissions} re-sent); "
        f"table 0x{result.identity:08x} active (confirmed by the flight computer)"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "upload",
        help="upload a .b2r reference by MAVLink FTP and activate it",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None,
    )
    p.add_argument("file", metavar="FILE.b2r")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_port_arguments(p)
    p.set_defaults(func=_upload)
