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
import os
import shutil
import sys
import tempfile
from pathlib import Path

from protocols import dialect
from protocols.errors import DialectError

INSTALLED = (f"{dialect.DIALECT_NAME}.py", f"{dialect.DIALECT_NAME}.xml")


def _copy_atomic(src: Path, dest: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", dir=dest.parent)
    os.close(fd)
    try:
        shutil.copyfile(src, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def install(dest: Path | None = None) -> Path:
    """Copy the generated bindings into pymavlink's dialects/v20 (or ``dest``)."""
    generated = dialect.generated_path()
    xml = dialect.definition_dir() / f"{dialect.DIALECT_NAME}.xml"
    target = dest if dest is not None else dialect.pymavlink_xml_dir()
    target.mkdir(parents=True, exist_ok=True)
    try:
        _copy_atomic(generated, target / INSTALLED[0])
        _copy_atomic(xml, target / INSTALLED[1])
        if dest is not None:
            for name in ("common.xml", "standard.xml", "minimal.xml"):
                _copy_atomic(dialect.definition_dir() / name, target / name)
    except PermissionError as exc:
        raise DialectError(
            f"cannot write into {target} ({exc.strerror}): install b2gs in a virtualenv you "
            f"own, or run 'b2gs dialect install' with the rights to write there"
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
            path.unlink()
            removed.append(path)
    return removed


def _run(args: argparse.Namespace) -> int:
    if args.action == "path":
        print(dialect.definition_dir() / f"{dialect.DIALECT_NAME}.xml")
    elif args.action == "install":
        target = install(Path(args.dest) if args.dest else None)
        if args.dest:
            print(f"dialect files copied to {target}")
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
    p.set_defaults(func=_run)
