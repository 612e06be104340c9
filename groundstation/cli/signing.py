"""``b2gs signing setup | rotate``: MAVLink 2 signing on the telemetry link, and key changes.

``setup --key-file F [--passphrase-env VAR]`` gives a flight computer that has no key one:
the key from the passphrase, else the key already in ``F`` (another vehicle on the same
key), else a new random one. ``rotate --key-file F [--passphrase-env VAR]`` changes the key
of a flight computer that signs with the key in ``F`` (the SETUP_SIGNING goes signed with
it) to the passphrase's key or a new random one.

A new key goes to ``F.pending`` first and replaces ``F`` only after a signed round trip with
it (:class:`groundstation.link.signing.KeyFile`). If a change was interrupted (``F.pending``
is there), the next ``setup`` or ``rotate`` first asks the flight computer which key it
answers to and keeps that one. ``F`` holding another key than the one asked for is replaced
only with ``--force``.
"""

from __future__ import annotations

import argparse
import os

from groundstation.cli.connect import add_port_arguments, connect
from groundstation.errors import InputError, LinkError
from groundstation.fileio import shown
from groundstation.link.client import FlightComputer
from groundstation.link.signing import KeyFile, key_from_env

Candidate = tuple[bytes | None, str]  # a key the flight computer may hold, and its name


def _answering(fc: FlightComputer, candidates: list[Candidate]) -> Candidate | None:
    """The first candidate the flight computer answers a signed round trip with (the
    connection is left signing with it), or None."""
    for key, name in candidates:
        fc.sign_with(key)
        if fc.answers_signed():
            return key, name
    return None


def _held(keys: KeyFile) -> list[Candidate]:
    """The keys a flight computer set up from ``keys`` may hold, the key file's first."""
    held: list[Candidate] = [(None, "no key")]
    if keys.exists():
        held.insert(0, (keys.read(), f"the key in {shown(keys.path)}"))
    return held


def _resolve_pending(fc: FlightComputer, keys: KeyFile) -> bytes | None:
    """Finish or undo a key change left half-done (``F.pending`` there); returns the key of
    a change it finished."""
    pending = keys.pending()
    if pending is None:
        return None
    found = _answering(fc, [(pending, "pending"), *_held(keys)])
    if found is None:
        raise LinkError(
            f"a key change was interrupted and the flight computer answers to neither "
            f"{shown(keys.pending_path)}, {shown(keys.path)} nor unsigned frames: check the "
            "link, or give the key it holds with --key-file"
        )
    if found[0] == pending:
        keys.commit()
        print(f"finished an interrupted key change: {shown(keys.path)} holds the new key")
        return pending
    keys.discard()
    print(f"the flight computer never took {shown(keys.pending_path)} (it has {found[1]}): "
          "removed it")  # fmt: skip
    return None


def _change(fc: FlightComputer, keys: KeyFile, new: bytes, current: bytes | None) -> None:
    """Give the flight computer ``new`` (it holds ``current`` now) through the pending
    file; ``keys.path`` keeps the key the flight computer holds whatever happens."""
    keys.stage(new)
    fc.sign_with(current)
    try:
        fc.setup_signing(new)
    except LinkError as exc:
        found = _answering(fc, _held(keys))
        if found is None:
            raise LinkError(
                f"{exc}, and it answers to no other key either: the new key is kept in "
                f"{shown(keys.pending_path)}; run the same command again to finish the change"
            ) from None
        keys.discard()
        hint = ": change it with 'b2gs signing rotate'" if found[0] is not None else ""
        raise LinkError(f"{exc}: it refused the new key and keeps {found[1]}{hint}") from None
    keys.commit()


def _signing(args: argparse.Namespace) -> int:
    keys = KeyFile(args.key_file)
    wanted = key_from_env(args.passphrase_env) if args.passphrase_env else None
    if args.action == "rotate" and not keys.exists():
        raise InputError(
            f"signing key file {shown(keys.path)} does not exist: rotate changes the key of "
            "a flight computer signing with that file's key ('b2gs signing setup' gives one)"
        )
    current = keys.read() if keys.exists() else None  # refuses a bad key file before the port
    replaces = args.action == "setup" and None not in (current, wanted) and wanted != current
    if replaces and not args.force:
        raise InputError(
            f"{shown(keys.path)} holds another key (perhaps a flight computer's): pass "
            "--force to replace it once the flight computer has the new one, or change "
            "a vehicle's key with 'b2gs signing rotate'"
        )
    plain = argparse.Namespace(**{**vars(args), "key_file": None, "passphrase_env": None})
    with connect(plain) as conn:  # an unsigned ground hears any flight computer's heartbeat
        fc = FlightComputer(conn)
        finished = _resolve_pending(fc, keys)
        if finished is not None and wanted in (None, finished):
            return 0  # the interrupted change was this one
        current = keys.read() if keys.exists() else None
        if args.action == "setup":
            new = wanted if wanted is not None else current or os.urandom(32)
            _change(fc, keys, new, None)
            print(f"signing enabled on the flight computer; key in {shown(keys.path)} (mode 600)")
        else:
            new = wanted if wanted is not None else os.urandom(32)
            if new == current:
                raise InputError("the new key is the one the flight computer has already")
            _change(fc, keys, new, current)
            print(f"signing key changed on the flight computer; new key in {shown(keys.path)}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "signing",
        help="MAVLink 2 signing: give a flight computer a key, or change it",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None,
    )
    p.add_argument("action", choices=["setup", "rotate"])
    p.add_argument("--key-file", required=True, help="key file (written with mode 600)")
    p.add_argument("--passphrase-env", metavar="VAR", help="derive the new key from env VAR")
    p.add_argument(
        "--force", action="store_true", help="setup: replace a key file holding another key"
    )
    add_port_arguments(p, signing=False)
    p.set_defaults(func=_signing)
