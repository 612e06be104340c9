"""``b2gs ref ls | rm | get``: what the flight computer's reference store (``/ref``) holds.

Uploads stage ``/ref/staged.b2r``; activation replaces ``/ref/active.b2r``. Anything else
there (files a stock tool put, directories) counts towards the store's budget, and a full
store refuses every upload: ``ls`` shows it, ``rm`` frees it, ``get`` downloads a file
(BurstReadFile, checked by CalcFileCRC32).
"""

from __future__ import annotations

import argparse
import posixpath

from groundstation.cli.connect import add_port_arguments, connect, transfer_progress
from groundstation.errors import B2Error
from groundstation.fileio import check_output, write_atomic
from groundstation.link.client import FlightComputer
from protocols import b2r
from protocols.errors import ReferenceFormatError
from protocols.wire import ACTIVE_PATH, REF_DIR, STAGED_PATH

ROLES = {ACTIVE_PATH: "the active table", STAGED_PATH: "the last upload"}


def ref_path(name: str) -> str:
    """``NAME`` as a flight-computer path: relative names are under ``/ref``."""
    return name if name.startswith("/") else posixpath.join(REF_DIR, name)


def _ls(args: argparse.Namespace) -> int:
    path = ref_path(args.dir)
    with connect(args) as conn:
        entries = FlightComputer(conn).list_directory(path)
    total = 0
    for e in entries:
        full = posixpath.join(path, e.name)
        role = ROLES.get(full, "")
        if e.is_dir:
            print(f"{'dir':>9}  {e.name}/")
        else:
            total += e.size
            print(f"{e.size:9d}  {e.name}" + (f"  ({role})" if role else ""))
    n = len(entries)
    print(f"{path}: {n} {'entry' if n == 1 else 'entries'}, {total} bytes in files")
    return 0


def _rm(args: argparse.Namespace) -> int:
    paths = [ref_path(n).rstrip("/") or "/" for n in args.names]
    with connect(args) as conn:
        fc = FlightComputer(conn)
        listed = {d: fc.list_directory(d) for d in {posixpath.dirname(p) for p in paths}}
        for p in paths:
            kinds = {e.name: e.is_dir for e in listed[posixpath.dirname(p)]}
            name = posixpath.basename(p)
            if name not in kinds:
                raise B2Error(f"no {p} on the flight computer (see 'b2gs ref ls')")
            if kinds[name]:
                fc.remove_directory(p)
            else:
                fc.remove_file(p)
            print(f"removed {p}")
    return 0


def _get(args: argparse.Namespace) -> int:
    path = ref_path(args.name)
    out = check_output(args.out or posixpath.basename(path), force=args.force)
    progress = transfer_progress(args.quiet)

    with connect(args) as conn:
        res = FlightComputer(conn).download(path, on_progress=progress)
    write_atomic(out, res.data)
    line = (
        f"downloaded {path} to {out}: {len(res.data)} bytes in {res.elapsed_s:.2f} s "
        f"(transfer CRC32 0x{res.crc32:08x}, {res.retransmissions} re-sent)"
    )
    if path.endswith(".b2r"):
        try:
            line += f"; table 0x{b2r.identity(res.data):08x}"
        except ReferenceFormatError as exc:
            line += f"; not a valid table: {exc}"
    print(line)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ref", help="list, remove or download files of the reference store")
    cmds = p.add_subparsers(dest="ref_command", metavar="ACTION", required=True)
    ls = cmds.add_parser("ls", help="list /ref (or DIR) on the flight computer")
    ls.add_argument("dir", nargs="?", default=REF_DIR, metavar="DIR")
    add_port_arguments(ls)
    ls.set_defaults(func=_ls)
    rm = cmds.add_parser("rm", help="remove files or empty directories from /ref")
    rm.add_argument("names", nargs="+", metavar="NAME", help="under /ref unless absolute")
    add_port_arguments(rm)
    rm.set_defaults(func=_rm)
    get = cmds.add_parser("get", help="download a file of the flight computer")
    get.add_argument("name", metavar="NAME", help="under /ref unless absolute")
    get.add_argument("--out", help="local file (default: the file's name, here)")
    get.add_argument("--force", action="store_true", help="replace an existing --out")
    get.add_argument("--quiet", action="store_true", help="no progress lines")
    add_port_arguments(get)
    get.set_defaults(func=_get)
