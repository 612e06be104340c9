"""The B2 MAVLink 2 dialect: where its XML lives, and its generated Python bindings.

Bindings are produced by pymavlink's own generator (``mavgen``) from ``b2.xml`` the first
time they are needed, into a cache directory keyed by the SHA-256 of the XML and the
pymavlink version, and never committed. ``b2.xml`` includes ``common.xml``; that file (and
what it includes) is taken from the installed pymavlink at generation time.

MAVLink 2 is selected once, here: the bindings are generated for wire protocol 2.0, and
``MAVLINK20`` is set in the environment before anything of pymavlink's is imported through
this module, because ``pymavlink.mavutil`` reads it at import time.

Cache location: ``$B2GS_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/b2gs``, else
``~/.cache/b2gs``.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import io
import logging
import os
import shutil
import sys
import tempfile
import threading
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import Any

from protocols.errors import DialectError

# pymavlink.mavutil reads MAVLINK20 when it is imported; set it before any pymavlink import.
os.environ.setdefault("MAVLINK20", "1")

DIALECT_NAME = "b2"
XML_PATH = Path(__file__).with_name("b2.xml")

#: Custom id ranges this dialect owns (checked against pymavlink's all.xml by the tests).
MESSAGE_ID_RANGE = range(52500, 52600)
COMMAND_ID_RANGE = range(45300, 45400)

_lock = threading.Lock()
log = logging.getLogger(__name__)


def _pymavlink_dir() -> Path:
    import pymavlink  # noqa: PLC0415  (lazy: after MAVLINK20 is set)

    return Path(pymavlink.__file__).resolve().parent


def pymavlink_xml_dir() -> Path:
    """The directory of the MAVLink 2 XML definitions bundled with pymavlink."""
    return _pymavlink_dir() / "dialects" / "v20"


def cache_dir() -> Path:
    env = os.environ.get("B2GS_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "b2gs"


def dialect_hash() -> str:
    """SHA-256 of the dialect XML and the pymavlink version the bindings are made with."""
    from importlib.metadata import version  # noqa: PLC0415

    h = hashlib.sha256(XML_PATH.read_bytes())
    h.update(version("pymavlink").encode())
    return h.hexdigest()[:16]


def _copy_definitions(dest: Path) -> None:
    """Lay b2.xml beside common.xml and its includes, so mavgen resolves the include."""
    src = pymavlink_xml_dir()
    for name in ("common.xml", "standard.xml", "minimal.xml"):
        shutil.copyfile(src / name, dest / name)
    shutil.copyfile(XML_PATH, dest / f"{DIALECT_NAME}.xml")


def generated_path() -> Path:
    """Path of the generated bindings, generating them first if the cache lacks them."""
    out_dir = cache_dir() / "dialects" / dialect_hash()
    target = out_dir / f"{DIALECT_NAME}.py"
    if target.exists():
        return target
    with _lock:
        if target.exists():
            return target
        from pymavlink.generator import mavgen, mavparse  # noqa: PLC0415

        log.info("generating the b2 dialect's pymavlink bindings into %s (first run only)", out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
            tmpdir = Path(tmp)
            _copy_definitions(tmpdir)
            opts = mavgen.Opts(
                output=str(tmpdir / DIALECT_NAME),
                wire_protocol=mavparse.PROTOCOL_2_0,
                language="Python3",
                validate=False,
            )
            chatter = io.StringIO()  # mavgen prints progress; keep stdout clean for b2fc
            try:
                with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
                    ok = mavgen.mavgen(opts, [str(tmpdir / f"{DIALECT_NAME}.xml")])
            except Exception as exc:  # mavgen raises bare Exceptions on XML errors
                raise DialectError(
                    f"mavgen failed on {XML_PATH}: {exc}\n{chatter.getvalue()}"
                ) from exc
            produced = tmpdir / f"{DIALECT_NAME}.py"
            if ok is False or not produced.exists():
                raise DialectError(f"mavgen produced no bindings for {XML_PATH}")
            for name in ("common.xml", "standard.xml", "minimal.xml", f"{DIALECT_NAME}.xml"):
                os.replace(tmpdir / name, out_dir / name)
            os.replace(produced, target)  # atomic: concurrent processes see all or nothing
    return target


@cache
def load() -> ModuleType:
    """Import the generated bindings (a pymavlink dialect module with ``MAVLink``)."""
    path = generated_path()
    name = f"b2_mavlink_{dialect_hash()}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise DialectError(f"cannot import generated bindings at {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def definition_dir() -> Path:
    """Directory holding b2.xml beside common.xml (what ``mavlogdump.py --dialect`` needs)."""
    generated_path()
    return cache_dir() / "dialects" / dialect_hash()


@cache
def parsed() -> list[Any]:
    """The dialect parsed by pymavlink's ``mavparse`` (b2.xml and all it includes).

    The flight computer's codec takes message layouts and CRC_EXTRA from here, never
    from hand-typed tables.
    """
    from pymavlink.generator import mavparse  # noqa: PLC0415

    xml_dir = definition_dir()
    files: list[Any] = []
    todo = [xml_dir / f"{DIALECT_NAME}.xml"]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                x = mavparse.MAVXML(str(path), mavparse.PROTOCOL_2_0)
        except Exception as exc:  # mavparse raises MAVParseError(Exception) and XML errors
            raise DialectError(f"cannot parse {path}: {exc}") from exc
        files.append(x)
        todo.extend(xml_dir / inc for inc in x.include)
    return files
