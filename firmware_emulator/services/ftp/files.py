"""What FTP may do to the flash: paths, confinement, the ROM mount, the /ref/ budgets.

Every operation takes the request's path bytes and either does what it asks or raises
:class:`Nak` with the spec's code; an ``OSError`` from the flash becomes ``FailErrno`` with
its errno (``ENOENT`` as ``FileNotFound`` and ``EEXIST`` as ``FileExists``, as ArduPilot's
``GCS_FTP::error`` translates them), never an exception out of the server.

Rules (``docs/firmware.md``, "MAVLink FTP"):

* a path is UTF-8 without NUL inside (one trailing NUL is allowed, as ArduPilot's
  ``check_name_len``); ``..`` or a symlink leading out of the flash root is
  ``FailErrno``/``EACCES``, counted in ``traversal_refused``;
* only ``/ref/``, ``/log/`` (the flight logs, ``services/flightlog.py``) and the ROM mount
  are readable (and listed, with the root): the parameters,
  the signing key and anything else the firmware keeps at the root are ``FileProtected``, so
  no file added there later can leak;
* only ``/ref/`` is writable (create, write, truncate, remove, rename, directories), and not
  ``/ref/active.b2r`` (replaced only by activation), names starting with ``.`` (the
  temporaries of atomic writes) or a directory at ``/ref/staged.b2r`` (it would block every
  upload); a rename needs both names writable;
* a file may not pass :data:`~firmware_emulator.board.REF_STORE_BYTES`, ``/ref/`` together not
  :data:`~firmware_emulator.board.REF_PARTITION_BYTES` nor hold more than
  :data:`~firmware_emulator.board.REF_PARTITION_ENTRIES` files and directories (as the flash
  really holds them, temporaries included): ``FailErrno``/``ENOSPC``, counted.
"""

from __future__ import annotations

import errno
from collections.abc import Mapping
from dataclasses import dataclass

from firmware_emulator.board import REF_PARTITION_BYTES, REF_PARTITION_ENTRIES, REF_STORE_BYTES
from firmware_emulator.board.flash import FlashFile, FlashPathError, FlashStore
from protocols.ftp import MAX_DATA, FtpError, ListEntry
from protocols.wire import ACTIVE_PATH, LOG_DIR, REF_DIR, STAGED_PATH


class Nak(Exception):
    """A request refused with ``code`` (and ``err`` for ``FailErrno``)."""

    def __init__(self, code: FtpError, err: int = 0) -> None:
        super().__init__(code, err)
        self.code = code
        self.err = err

    @classmethod
    def from_os(cls, exc: OSError) -> Nak:
        if exc.errno == errno.ENOENT:
            return cls(FtpError.FILE_NOT_FOUND)
        if exc.errno == errno.EEXIST:
            return cls(FtpError.FILE_EXISTS)
        return cls(FtpError.FAIL_ERRNO, (exc.errno or errno.EIO) & 0xFF)

    def body(self) -> bytes:
        if self.code == FtpError.FAIL_ERRNO:
            return bytes((self.code, self.err))
        return bytes((self.code,))


@dataclass
class FtpCounters:
    requests: int = 0  # requests executed (resends and ignored frames not included)
    acks: int = 0
    naks: int = 0
    resends: int = 0  # a repeated request answered from the sender's resend cache
    ignored: int = 0  # ACK/NAK frames sent to us (never answered)
    burst_packets: int = 0
    traversal_refused: int = 0
    protected_refused: int = 0
    budget_refused: int = 0
    invalid_session: int = 0  # a session request that is not the sender's open session
    sessions_refused: int = 0  # NoSessionsAvailable
    sessions_expired: int = 0  # an idle session closed for another open
    flash_errors: int = 0  # OSError from the flash (answered FailErrno and friends)


def _parts(text: str) -> list[str]:
    return [p for p in text.split("/") if p not in ("", ".")]


def request_path(raw: bytes) -> str:
    """The path of a request's data (``size`` bytes): UTF-8, one trailing NUL allowed."""
    if raw.endswith(b"\0"):
        raw = raw[:-1]
    if not raw or b"\0" in raw:
        raise Nak(FtpError.INVALID_DATA_SIZE)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise Nak(FtpError.FAIL_ERRNO, errno.EINVAL) from None


def rename_paths(raw: bytes) -> tuple[str, str]:
    """``old\\0new`` (one trailing NUL allowed) of a Rename request."""
    old, sep, new = raw.partition(b"\0")
    if not sep:
        raise Nak(FtpError.INVALID_DATA_SIZE)
    return request_path(old), request_path(new)


class FtpFiles:
    """The flash as FTP sees it, plus a read-only ``rom`` of ``{absolute path: bytes}``."""

    def __init__(
        self,
        flash: FlashStore,
        counters: FtpCounters,
        rom: Mapping[str, bytes] | None = None,
        *,
        budget: int = REF_STORE_BYTES,
        partition_bytes: int = REF_PARTITION_BYTES,
        partition_entries: int = REF_PARTITION_ENTRIES,
    ) -> None:
        self.flash = flash
        self.counters = counters
        self.budget = budget
        self.partition_bytes = partition_bytes
        self.partition_entries = partition_entries
        self.rom: dict[str, bytes] = {}
        self._rom_dirs: dict[str, set[tuple[str, bool]]] = {}
        for path, data in (rom or {}).items():
            self._mount(path, bytes(data))

    def _mount(self, path: str, data: bytes) -> None:
        parts = _parts(path)
        if not path.startswith("/") or not parts or ".." in parts or parts[0] == REF_DIR[1:]:
            raise ValueError(f"ROM path {path!r}: an absolute path outside {REF_DIR}/ is needed")
        if any(p.startswith(".") for p in parts) or len(path.encode()) > MAX_DATA - 1:
            raise ValueError(f"ROM path {path!r}: no hidden names, at most {MAX_DATA - 1} bytes")
        norm = "/" + "/".join(parts)
        self.rom[norm] = data
        for k in range(len(parts)):
            parent = "/" + "/".join(parts[:k]) if k else "/"
            self._rom_dirs.setdefault(parent, set()).add((parts[k], k < len(parts) - 1))

    # --- paths ------------------------------------------------------------------------------
    def resolve(self, raw: bytes) -> str:
        """The firmware path a request names (ROM paths as written, flash paths resolved)."""
        text = request_path(raw)
        parts = _parts(text)
        norm = "/" + "/".join(parts)
        if ".." not in parts and (norm in self.rom or norm in self._rom_dirs):
            return norm
        try:
            return self.flash.firmware_path(self.flash.resolve(text))
        except FlashPathError:
            self.counters.traversal_refused += 1
            raise Nak(FtpError.FAIL_ERRNO, errno.EACCES) from None

    def _refuse(self) -> Nak:
        self.counters.protected_refused += 1
        return Nak(FtpError.FILE_PROTECTED)

    def _in_ref(self, path: str) -> list[str]:
        parts = _parts(path)
        if parts[:1] != [REF_DIR[1:]] or any(p.startswith(".") for p in parts):
            return []
        return parts

    def _in_logs(self, path: str) -> bool:
        """Under ``/log/`` (read-only: only the flight computer writes its logs)."""
        parts = _parts(path)
        return parts[:1] == [LOG_DIR[1:]] and not any(p.startswith(".") for p in parts)

    def check_readable(self, path: str) -> None:
        if path in self.rom or path in self._rom_dirs or self._in_ref(path):
            return
        if not self._in_logs(path):
            raise self._refuse()

    def check_writable(self, path: str) -> None:
        if path in self.rom or path == ACTIVE_PATH or len(self._in_ref(path)) < 2:
            raise self._refuse()

    def _flash(self, exc: OSError) -> Nak:
        self.counters.flash_errors += 1
        return Nak.from_os(exc)

    def _no_space(self) -> Nak:
        self.counters.budget_refused += 1
        return Nak(FtpError.FAIL_ERRNO, errno.ENOSPC)

    # --- reads ------------------------------------------------------------------------------
    def read(self, path: str) -> bytes:
        """A whole file (the F429's flash is memory-mapped: a read session is a pointer and a
        length, modelled as the file's bytes at open)."""
        self.check_readable(path)
        if path in self.rom:
            return self.rom[path]
        if path in self._rom_dirs:
            raise Nak(FtpError.FAIL_ERRNO, errno.EISDIR)
        try:
            data = self.flash.read(path)
        except OSError as exc:
            raise self._flash(exc) from None
        if data is None:
            raise Nak(FtpError.FILE_NOT_FOUND)
        return data

    def listing(self, path: str) -> list[ListEntry]:
        """The entries of a directory (the flash's and the ROM's), by name, hidden names left
        out; an entry too long for one payload is a skip (``S``), so the client's index still
        advances past it. The root may be listed (names and sizes are not contents)."""
        if path != "/":
            self.check_readable(path)
        entries: dict[str, ListEntry] = {}
        try:
            for f in self.flash.listdir(path):
                entries[f.name] = ListEntry("D" if f.is_dir else "F", f.name, f.size)
        except FileNotFoundError:
            if path not in self._rom_dirs:
                raise Nak(FtpError.FILE_NOT_FOUND) from None
        except OSError as exc:
            raise self._flash(exc) from None
        for name, is_dir in self._rom_dirs.get(path, ()):
            child = self.rom.get(f"{path.rstrip('/')}/{name}", b"")
            entries[name] = ListEntry("D", name) if is_dir else ListEntry("F", name, len(child))
        shown = (entries[name] for name in sorted(entries) if not name.startswith("."))
        return [e if len(e.encode()) <= MAX_DATA else ListEntry("S", "") for e in shown]

    # --- writes -----------------------------------------------------------------------------
    def _ref_usage(self) -> tuple[int, int]:
        try:
            u = self.flash.usage(REF_DIR)
        except OSError as exc:
            raise self._flash(exc) from None
        return u.bytes, u.entries

    def _exists(self, path: str) -> bool:
        return self.flash.resolve(path).exists()

    def _size(self, path: str) -> int:
        host = self.flash.resolve(path)
        return host.stat().st_size if host.is_file() else 0

    def open_write(self, path: str, *, truncate: bool) -> tuple[FlashFile, int]:
        """Open for writing (created when missing); returns the file and the bytes of every
        other file under /ref/ (the partition budget of its writes)."""
        self.check_writable(path)
        used, entries = self._ref_usage()
        if not self._exists(path) and entries >= self.partition_entries:
            raise self._no_space()
        others = used - self._size(path)
        try:
            return self.flash.open_write(path, truncate=truncate), others
        except OSError as exc:
            raise self._flash(exc) from None

    def write(self, f: FlashFile, others: int, offset: int, data: bytes) -> None:
        try:
            end = max(offset + len(data), f.size())
            if offset + len(data) > self.budget or others + end > self.partition_bytes:
                raise self._no_space()
            f.write_at(offset, data)
        except OSError as exc:
            raise self._flash(exc) from None

    def truncate(self, path: str, length: int) -> None:
        self.check_writable(path)
        host = self.flash.resolve(path)
        if host.is_dir():
            raise Nak(FtpError.FAIL_ERRNO, errno.EISDIR)
        if not host.exists():
            raise Nak(FtpError.FILE_NOT_FOUND)
        used, _ = self._ref_usage()
        if length > self.budget or used - self._size(path) + length > self.partition_bytes:
            raise self._no_space()
        try:
            self.flash.truncate(path, length)
        except OSError as exc:
            raise self._flash(exc) from None

    def remove(self, path: str) -> None:
        self.check_writable(path)
        try:
            self.flash.remove(path)
        except OSError as exc:
            raise self._flash(exc) from None

    def mkdir(self, path: str) -> None:
        self.check_writable(path)
        if self._exists(path):
            raise Nak(FtpError.FILE_EXISTS)
        if path == STAGED_PATH:
            raise self._refuse()
        if self._ref_usage()[1] >= self.partition_entries:
            raise self._no_space()
        try:
            self.flash.mkdir(path)
        except OSError as exc:
            raise self._flash(exc) from None

    def rmdir(self, path: str) -> None:
        self.check_writable(path)
        try:
            self.flash.rmdir(path)
        except OSError as exc:
            raise self._flash(exc) from None

    def rename(self, old: str, new: str) -> None:
        self.check_writable(old)
        self.check_writable(new)
        if new == STAGED_PATH and self.flash.resolve(old).is_dir():
            raise self._refuse()
        try:
            self.flash.rename(old, new)
        except OSError as exc:
            raise self._flash(exc) from None
