"""Emulated flash: the firmware's data sectors kept as files under one host directory.

Layout (paths as the firmware and MAVLink FTP name them; ``/`` is the flash root)::

    /params.bin        parameter table (services/params.py), written atomically
    /signing.bin       MAVLink 2 signing key and last timestamp
    /ref/staged.b2r    reference table being uploaded by FTP
    /ref/active.b2r    the active reference table, replaced atomically on activation

Every path goes through :meth:`FlashStore.resolve`, which confines it to the root: ``..``
components, absolute host paths and symlinks leading out are refused with
:class:`FlashPathError`. Writes that must survive a power cut use :meth:`write_atomic`
(temporary file ``.NAME.tmp`` beside the target, ``fsync``, ``os.replace``, ``fsync`` of the
directory), so a reader sees either the old or the new contents, never a torn file; a write
that fails removes its temporary, and :meth:`remove_stale_temporaries` (run at boot) removes
those of a write cut short by a power loss.

Every operation on the host file system passes one fault point first (:class:`FlashOp`,
the firmware path): ``FlashStore(root, faults=hook)`` with ``hook(op, path) -> errno | None``
makes that operation raise ``OSError(errno)`` as the real flash driver would (ENOSPC on a full
sector, EIO, ENOTDIR, ...). :class:`FaultPlan` is such a hook with counted, filtered faults.
"""

from __future__ import annotations

import contextlib
import enum
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

#: Names of :meth:`FlashStore.write_atomic`'s temporaries: ``.NAME.tmp``.
TEMP_PREFIX, TEMP_SUFFIX = ".", ".tmp"


class FlashPathError(PermissionError):
    """A flash path leads outside the emulated flash root."""


class FlashOp(enum.Enum):
    """The operations that pass the fault point."""

    READ = "read"  # a file's contents, a directory's entries
    OPEN = "open"  # create or open a file for writing
    WRITE = "write"  # bytes into an open file
    SYNC = "sync"  # fsync of a file or of a directory
    RENAME = "rename"  # os.replace (the atomic write's commit, a rename)
    REMOVE = "remove"  # unlink a file
    MKDIR = "mkdir"
    RMDIR = "rmdir"
    TRUNCATE = "truncate"


#: ``hook(op, firmware_path)``: the errno that operation fails with, or None.
FaultHook = Callable[[FlashOp, str], int | None]


@dataclass
class Fault:
    """One injected fault: ``errno`` on matching operations (``ops`` None: every one; ``path``
    None: every path, ending in ``/``: everything under that directory), after ``skip``
    matching operations went through, ``times`` times (None: every time from then on)."""

    errno: int
    ops: frozenset[FlashOp] | None = None
    path: str | None = None
    skip: int = 0
    times: int | None = 1
    fired: int = 0

    def matches(self, op: FlashOp, path: str) -> bool:
        if self.ops is not None and op not in self.ops:
            return False
        if self.path is None:
            return True
        return path.startswith(self.path) if self.path.endswith("/") else path == self.path


@dataclass
class FaultPlan:
    """A :data:`FaultHook` of counted faults; ``log`` holds every ``(op, path, errno)`` fired."""

    faults: list[Fault] = field(default_factory=list)
    log: list[tuple[FlashOp, str, int]] = field(default_factory=list)

    def add(
        self,
        err: int,
        *,
        ops: Iterable[FlashOp] | None = None,
        path: str | None = None,
        skip: int = 0,
        times: int | None = 1,
    ) -> Fault:
        fault = Fault(err, None if ops is None else frozenset(ops), path, skip, times)
        self.faults.append(fault)
        return fault

    def clear(self) -> None:
        self.faults.clear()

    def __call__(self, op: FlashOp, path: str) -> int | None:
        for f in self.faults:
            if not f.matches(op, path):
                continue
            if f.skip > 0:
                f.skip -= 1
                continue
            if f.times is not None and f.fired >= f.times:
                continue
            f.fired += 1
            self.log.append((op, path, f.errno))
            return f.errno
        return None


@dataclass(frozen=True, slots=True)
class Entry:
    """One directory entry (:meth:`FlashStore.listdir`)."""

    name: str
    is_dir: bool
    size: int  # bytes (0 for a directory)


@dataclass(frozen=True, slots=True)
class Usage:
    """What a directory really holds on flash, temporaries included (:meth:`FlashStore.usage`)."""

    bytes: int
    entries: int  # files and directories below it


@contextlib.contextmanager
def _named(path: str) -> Iterator[None]:
    """An OSError of an operation on a file descriptor names the firmware path it was for."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None:
            raise OSError(exc.errno, exc.strerror, path) from exc
        raise


class FlashFile:
    """A flash file open for writing (an FTP write session); :meth:`close` syncs it."""

    def __init__(self, store: FlashStore, path: str, fd: int) -> None:
        self._store = store
        self.path = path
        self._fd = fd

    def size(self) -> int:
        return os.fstat(self._fd).st_size

    def write_at(self, offset: int, data: bytes) -> None:
        self._store.fault_point(FlashOp.WRITE, self.path)
        view = memoryview(data)
        with _named(self.path):
            while view:
                n = os.pwrite(self._fd, view, offset)
                view, offset = view[n:], offset + n

    def close(self) -> None:
        """Sync and close (closed even when the sync fails; the failure is raised)."""
        if self._fd < 0:
            return
        fd, self._fd = self._fd, -1
        try:
            self._store.fault_point(FlashOp.SYNC, self.path)
            with _named(self.path):
                os.fsync(fd)
        finally:
            os.close(fd)


class FlashStore:
    """Files under ``root`` addressed by firmware paths (``/ref/active.b2r``)."""

    def __init__(self, root: Path, *, faults: FaultHook | None = None) -> None:
        root.mkdir(parents=True, exist_ok=True)
        self.root = root.resolve()
        (self.root / "ref").mkdir(exist_ok=True)
        self.faults = faults

    # --- paths and the fault point --------------------------------------------------------
    def resolve(self, path: str) -> Path:
        """Host path of a firmware path; refuses anything that leaves the root."""
        if "\0" in path:
            raise FlashPathError(f"flash path {path!r} contains NUL")
        parts = [p for p in path.replace("\\", "/").split("/") if p not in ("", ".")]
        if any(p == ".." for p in parts):
            raise FlashPathError(f"flash path {path!r} climbs out of the flash root")
        host = self.root.joinpath(*parts).resolve()
        if host != self.root and self.root not in host.parents:
            raise FlashPathError(f"flash path {path!r} resolves outside the flash root")
        return host

    def firmware_path(self, host: Path) -> str:
        """The firmware path (``/ref/a.b2r``) of a host path under the root."""
        rel = host.relative_to(self.root).as_posix()
        return "/" if rel == "." else "/" + rel

    def fault_point(self, op: FlashOp, path: str) -> None:
        """Raise the injected fault of ``op`` on ``path``, if any (see module docstring)."""
        if self.faults is not None:
            err = self.faults(op, path)
            if err is not None:
                raise OSError(err, os.strerror(err), path)

    def _host(self, op: FlashOp, path: str) -> Path:
        host = self.resolve(path)
        self.fault_point(op, self.firmware_path(host))
        return host

    # --- whole files ---------------------------------------------------------------------
    def read(self, path: str) -> bytes | None:
        """Contents of a flash file, or None when it does not exist."""
        try:
            return self._host(FlashOp.READ, path).read_bytes()
        except FileNotFoundError:
            return None

    def write_atomic(self, path: str, data: bytes) -> None:
        """Replace a flash file all at once (temp + fsync + rename + fsync dir). On failure
        the old file is untouched and the temporary removed; the OSError is raised."""
        host = self.resolve(path)
        fw = self.firmware_path(host)
        if not host.parent.is_dir():
            self.fault_point(FlashOp.MKDIR, self.firmware_path(host.parent))
            host.parent.mkdir(parents=True)
        tmp = host.with_name(f"{TEMP_PREFIX}{host.name}{TEMP_SUFFIX}")
        self.fault_point(FlashOp.OPEN, fw)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            with _named(fw):
                try:
                    self.fault_point(FlashOp.WRITE, fw)
                    view = memoryview(data)
                    while view:
                        n = os.write(fd, view)
                        view = view[n:]
                    self.fault_point(FlashOp.SYNC, fw)
                    os.fsync(fd)
                finally:
                    os.close(fd)
                self.fault_point(FlashOp.RENAME, fw)
                os.replace(tmp, host)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        with _named(fw):
            self._sync_dir(host.parent)

    def _sync_dir(self, host_dir: Path) -> None:
        self.fault_point(FlashOp.SYNC, self.firmware_path(host_dir))
        dfd = os.open(host_dir, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)

    def open_write(self, path: str, *, truncate: bool) -> FlashFile:
        """Open (creating it when missing) a file for writing at offsets."""
        host = self._host(FlashOp.OPEN, path)
        flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if truncate else 0)
        return FlashFile(self, self.firmware_path(host), os.open(host, flags, 0o644))

    def truncate(self, path: str, size: int) -> None:
        os.truncate(self._host(FlashOp.TRUNCATE, path), size)

    def remove(self, path: str) -> None:
        self._host(FlashOp.REMOVE, path).unlink()

    def rename(self, src: str, dst: str) -> None:
        host_src = self.resolve(src)
        host_dst = self._host(FlashOp.RENAME, dst)
        os.replace(host_src, host_dst)

    # --- directories ---------------------------------------------------------------------
    def mkdir(self, path: str) -> None:
        """Make one directory (its parent must exist: ENOENT otherwise)."""
        self._host(FlashOp.MKDIR, path).mkdir()

    def rmdir(self, path: str) -> None:
        self._host(FlashOp.RMDIR, path).rmdir()

    def listdir(self, path: str) -> list[Entry]:
        """Entries of a directory, sorted by name (temporaries included)."""
        host = self._host(FlashOp.READ, path)
        out = []
        for p in sorted(host.iterdir()):
            st = p.lstat()
            is_dir = p.is_dir() and not p.is_symlink()
            out.append(Entry(p.name, is_dir, 0 if is_dir else st.st_size))
        return out

    def usage(self, path: str) -> Usage:
        """Bytes and entries below a directory as they are on flash (temporaries included)."""
        host = self._host(FlashOp.READ, path)
        size = n = 0
        for p in host.rglob("*"):
            n += 1
            if p.is_file():
                size += p.stat().st_size
        return Usage(size, n)

    def remove_stale_temporaries(self) -> list[str]:
        """Remove the temporaries of atomic writes cut short (boot); returns the firmware
        paths removed, and raises the first OSError after trying every one."""
        removed: list[str] = []
        first: OSError | None = None
        for host in sorted(self.root.rglob(f"{TEMP_PREFIX}*{TEMP_SUFFIX}")):
            if not host.is_file():
                continue  # a directory at such a name is not ours to remove
            fw = self.firmware_path(host)
            try:
                self.fault_point(FlashOp.REMOVE, fw)
                host.unlink()
            except OSError as exc:
                first = first or exc
                continue
            removed.append(fw)
        if first is not None:
            raise first
        return removed
