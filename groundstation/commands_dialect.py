"""``b2gs dialect``: show or install the B2 dialect for stock pymavlink tools."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from protocols import dialect


def _run(args: argparse.Namespace) -> int:
    src = dialect.definition_dir()
    if args.action == "path":
        print(src / "b2.xml")
        return 0
    dest = Path(args.dest) if args.dest else src
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("b2.xml", "common.xml", "standard.xml", "minimal.xml", "b2.py"):
        if (src / name).resolve() != (dest / name).resolve():
            shutil.copyfile(src / name, dest / name)
    print(f"dialect installed in {dest}")
    print(f"use: mavlogdump.py --dialect b2 LOG.tlog  (with MAVLINK_DIALECT_PATH or PYTHONPATH={dest})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("dialect", help="locate or install the B2 MAVLink dialect")
    p.add_argument("action", choices=["path", "install"])
    p.add_argument("--dest", help="directory to install into (default: the cache)")
    p.set_defaults(func=_run)
