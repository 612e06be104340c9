"""``b2gs signing setup``: MAVLink 2 signing on the telemetry link."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from groundstation.cli.connect import add_port_arguments, connect
from groundstation.link.client import FlightComputer
from groundstation.link.signing import key_from_env, read_key_file, write_key_file


def _signing(args: argparse.Namespace) -> int:
    key_path = Path(args.key_file)
    if args.passphrase_env:
        key = key_from_env(args.passphrase_env)
        write_key_file(key_path, key)
    elif key_path.exists():
        key = read_key_file(key_path)
    else:
        key = os.urandom(32)
        write_key_file(key_path, key)
    plain = argparse.Namespace(**{**vars(args), "key_file": None, "passphrase_env": None})
    with connect(plain) as conn:
        FlightComputer(conn).setup_signing(key)
    print(f"signing enabled on the flight computer; key in {key_path} (mode 600)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("signing", help="MAVLink 2 signing")
    p.add_argument("action", choices=["setup"])
    p.add_argument("--key-file", required=True, help="key file (created with mode 600)")
    p.add_argument("--passphrase-env", metavar="VAR", help="derive the key from env VAR")
    add_port_arguments(p, signing=False)
    p.set_defaults(func=_signing)
