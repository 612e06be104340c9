"""Emulated flash: the firmware's data sectors kept as files under one host directory.

Layout (paths as the firmware and MAVLink FTP name them; ``/`` is the flash root)::

    /params.bin        parameter table (services/params.py), written atomically
    /signing.bin       MAVLink 2 signing key and last timestamp
    /ref/staged.b2r    reference table being uploaded by FTP
    /ref/active.b2r    the active reference table, replaced atomically on activation

Every path goes through :meth:`FlashStore.resolve`, which confines it to the root: ``..``
components, absolute host paths and symlinks leading out are refused with
:class:`FlashPathError`. Writes that must survive a power cut use :meth:`write_atomic`
(temporary file, ``fsync``, ``os.replace``, ``fsync`` of the directory), so a reader sees
either the old or the new contents, never a torn file.
"""

from __future__ import annotations

import os
from pathlib import Path


class FlashPathError(PermissionError):
    """A flash path leads outside the emulated flash root."""


class FlashStore:
    """Files under ``root`` addressed by firmware paths (``/ref/active.b2r``)."""

    def __init__(self, root: Path) -> None:
        root.mkdir(parents=True, exist_ok=True)
        self.root = root.resolve()
        (self.root / "ref").mkdir(exist_ok=True)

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

    def read(self, path: str) -> bytes | None:
        """Contents of a flash file, or None when it does not exist."""
        try:
            return self.resolve(path).read_bytes()
        except FileNotFoundError:
            return None

    def write_atomic(self, path: str, data: bytes) -> None:
        """Replace a flash file all at once (temp + fsync + rename + fsync dir)."""
        host = self.resolve(path)
        host.parent.mkdir(parents=True, exist_ok=True)
        tmp = host.with_name(f".{host.name}.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            view = memoryview(data)
            while view:
                n = os.write(fd, view)
                view = view[n:]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, host)
        dfd = os.open(host.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)

    def remove(self, path: str) -> None:
        self.resolve(path).unlink()
