"""``b2gs dialect``: show, install or remove the B2 dialect for stock pymavlink tools.

pymavlink's tools find a dialect by importing ``pymavlink.dialects.v20.<name>``
(``mavutil.set_dialect``, called by ``mavlogdump.py --dialect b2`` and by
``mavlink_connection(..., dialect="b2")``); failing that they try to generate it from
``<name>.xml`` beside pymavlink's own definitions. ``pymavlink.dialects.v20`` is a regular
package, so no environment variable or PYTHONPATH entry can add a module to it: installing
means copying the generated ``b2.py`` (and ``b2.xml``) into that package directory of the
current environment. ``install`` does that atomically and checks the import; ``status``
says whether the installed copy matches the current ``b2.xml``; ``uninstall`` removes it.
``path`` prints the cache directory holding ``b2.xml`` beside ``common.xml`` (for mavgen).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from groundstation.errors import OutputError
from groundstation.fileio import shown, write_atomic
from protocols import dialect
from protocols.errors import DialectError

INSTALLED = (f"{dialect.DIALECT_NAME}.py", f"{dialect.DIALECT_NAME}.xml")


def install(dest: Path | None = None, *, force: bool = False) -> Path:
    """Copy the generated bindings into pymavlink's dialects/v20 (an earlier install there is
    replaced) or into ``dest``, a directory made if missing, where a file of the same name
    holding something else is replaced only with ``force``."""
    sources = [dialect.generated_path(), dialect.definition_dir() / INSTALLED[1]]
    if dest is not None:  # mavgen wants the included definitions beside b2.xml
        sources += [
            dialect.definition_dir() / n for n in ("common.xml", "standard.xml", "minimal.xml")
        ]
    files = {INSTALLED[0]: sources[0].read_bytes()} | {p.name: p.read_bytes() for p in sources[1:]}
    target = dest if dest is not None else dialect.pymavlink_xml_dir()
    if target.exists() and not target.is_dir():
        raise OutputError(f"--dest {shown(target)} is a file; name a directory")
    if dest is not None and not force:
        for name, data in files.items():
            path = target / name
            if path.exists() and (not path.is_file() or path.read_bytes() != data):
                raise OutputError(f"{shown(path)} exists; pass --force to replace it")
    try:
        target.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            write_atomic(target / name, data)
    except OSError as exc:
        raise DialectError(
            f"cannot write into {shown(target)} ({exc.strerror}): install b2gs in a virtualenv "
            f"you own, or run 'b2gs dialect install' with the rights to write there"
        ) from None
    if dest is None:
        importlib.invalidate_caches()
        mod = importlib.import_module(f"pymavlink.dialects.v20.{dialect.DIALECT_NAME}")
        if not hasattr(mod, "MAVLINK_MSG_ID_B2_CONTROL"):
            raise DialectError(f"{target / INSTALLED[0]} does not define the B2 messages")
    return target


def installed_state() -> str:
    """``current``, ``stale`` (an older b2.xml) or ``absent``."""
    path = dialect.pymavlink_xml_dir() / INSTALLED[0]
    if not path.exists():
        return "absent"
    return "current" if path.read_bytes() == dialect.generated_path().read_bytes() else "stale"


def uninstall() -> list[Path]:
    removed = []
    for name in INSTALLED:
        path = dialect.pymavlink_xml_dir() / name
        if path.exists():
            try:
                path.unlink()
            except OSError as exc:
                raise DialectError(f"cannot remove {shown(path)}: {exc.strerror}") from None
            removed.append(path)
    return removed


def _run(args: argparse.Namespace) -> int:
    if args.action == "path":
        print(dialect.definition_dir() / f"{dialect.DIALECT_NAME}.xml")
    elif args.action == "install":
        target = install(Path(args.dest) if args.dest else None, force=args.force)
        if args.dest:
            print(f"dialect files copied to {shown(target)}")
        else:
            print(
                f"B2 dialect installed in {target} for {sys.executable}; "
                f"'mavlogdump.py --dialect b2 LOG.tlog' now decodes B2_* messages"
            )
    elif args.action == "status":
        print(f"{installed_state()} ({dialect.pymavlink_xml_dir() / INSTALLED[0]})")
    else:
        removed = uninstall()
        print("removed " + ", ".join(map(str, removed)) if removed else "nothing installed")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("dialect", help="install the B2 MAVLink dialect for pymavlink tools")
    p.add_argument("action", choices=["install", "status", "uninstall", "path"])
    p.add_argument(
        "--dest",
        help="install: copy b2.py and the XML definitions here instead of into pymavlink",
    )
    p.add_argument("--force", action="store_true", help="install --dest: replace other files")
    p.set_defaults(func=_run)
