"""Hostile MAVLink FTP for the fuzz campaign: random requests over a path grammar, and the
scenarios the campaign counts, each from its own deterministic share of the stream.

Paths come from a grammar (a root, then up to five segments: ``ref``, ``..``, ``.``, empty,
the flight computer's own file names, a temporary's name, non-UTF-8 bytes, NUL, a backslash
climb, names of 50..230 characters), so they reach missing parents, paths under files,
``..`` and long names. The scenarios (:data:`SCENARIOS`):

=================  ===========================================================================
ftp_traversal      a path-taking opcode on a path with a ``..`` segment (refused, counted)
ftp_missing_parent CreateDirectory / CreateFile / OpenFileWO under a directory that is not there
ftp_under_file     any path-taking opcode on a path under a file (``/ref/active.b2r/x``)
ftp_long_name      CreateDirectory of a 200..230-character name, ListDirectory of ``/ref`` at
                   offsets 0..3, RemoveDirectory
ftp_budget         CreateFile, a WriteFile reaching past the 64 KiB RAM budget, TerminateSession,
                   RemoveFile (every one a write past the budget)
=================  ===========================================================================

Multi-request scenarios start with 280 zero bytes and ResetSessions, so that nothing before
them (a pending frame candidate, an open session) decides their outcome.
"""

from __future__ import annotations

import random
import struct

from bench.reliability import wire

FTP_PATHS = (
    b"/ref/staged.b2r", b"/ref/active.b2r", b"/params.bin", b"/signing.bin", b"/", b"/ref",
    b"/ref/a.b2r", b"/ref/b", b"/ref/.active.b2r.tmp", b"../../etc/passwd", b"/ref/../../x",
    b"//ref//a.b2r", b"/ref/./a.b2r", b"/etc/passwd", b"/ref/a\0b", b"\xff\xfe/ref/x",
    b"/ref/" + b"x" * 230, b"",
)  # fmt: skip
SEGMENTS = (
    b"ref", b"a", b"b", b"..", b".", b"", b"staged.b2r", b"active.b2r", b"params.bin",
    b"signing.bin", b".active.b2r.tmp", b"\xff\xfe", b"a\0b", b"~", b"ref\\..\\..",
)  # fmt: skip
ROOTS = (b"/", b"", b"//", b"/./", b"/ref/")
FILES = (b"/ref/active.b2r", b"/ref/staged.b2r", b"/params.bin", b"/signing.bin")
#: Opcodes that take a path (RemoveDirectory, TruncateFile and Rename included).
PATH_OPS = (3, 4, 6, 8, 9, 10, 11, 12, 13, 14)
ALL_OPS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15)
RESET, CREATE, WRITE, REMOVE, TERMINATE, LIST, MKDIR, RMDIR = 2, 6, 7, 8, 1, 3, 9, 10
BUDGET = 64 * 1024
SCENARIOS = ("ftp_traversal", "ftp_missing_parent", "ftp_under_file", "ftp_long_name",
             "ftp_budget")  # fmt: skip
FLUSH = bytes(280)


class FtpTraffic:
    """FILE_TRANSFER_PROTOCOL message payloads (target + 251-byte FTP payload)."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng
        self.seq = 0
        self._last: bytes | None = None
        self.retried = False  # the last random() was a retry (send it from the same sender)

    def _message(self, body: bytes, target: tuple[int, int] = wire.FC) -> bytes:
        return struct.pack("<BBB", 0, *target) + body

    def _next(self, opcode: int, *, data: bytes = b"", offset: int = 0) -> bytes:
        self.seq = (self.seq + 2) & 0xFFFF
        return self._message(wire.ftp_payload(self.seq, opcode, offset=offset, data=data))

    def path(self) -> bytes:
        """A path from the grammar (at most 239 bytes)."""
        rng = self.rng
        segs = [
            rng.choice(SEGMENTS) if rng.random() < 0.9 else b"x" * rng.randint(50, 230)
            for _ in range(rng.randint(0, 5))
        ]
        return (rng.choice(ROOTS) + b"/".join(segs))[:239]

    def _name(self) -> bytes:
        return self.rng.randbytes(4).hex().encode()

    # --- random requests -----------------------------------------------------------------
    def random(self) -> bytes:
        """Random opcodes, sessions, sizes, offsets, paths; sometimes a repeat (a retry)."""
        rng = self.rng
        self.retried = self._last is not None and rng.random() < 0.1
        if self._last is not None and self.retried:
            return self._last  # a retry: answered from the sender's cache
        op = rng.choice(ALL_OPS) if rng.random() < 0.85 else rng.randrange(256)
        self.seq = (self.seq + rng.choice((1, 2, 2, 2, 0, 7))) & 0xFFFF
        session = 0 if rng.random() < 0.8 else rng.randrange(256)
        if op in PATH_OPS:
            r = rng.random()
            data = rng.choice(FTP_PATHS) if r < 0.45 else self.path()
            if r > 0.85:
                data = rng.randbytes(rng.randint(0, 239))
        else:
            data = rng.randbytes(rng.randint(0, 239))
        size = None if rng.random() < 0.7 else rng.randrange(256)
        offset = rng.choice((0, 0, rng.randrange(4096), rng.randrange(BUDGET - 300, BUDGET + 300),
                             rng.randrange(1 << 32)))  # fmt: skip
        body = wire.ftp_payload(self.seq, op, session=session, size=size, offset=offset,
                                data=data, burst=rng.randrange(2))  # fmt: skip
        target = wire.FC if rng.random() < 0.9 else (0, 0)
        self._last = struct.pack("<BBB", rng.choice((0, 0, 7)), *target) + body
        return self._last

    # --- the counted scenarios ---------------------------------------------------------------
    def scenario(self, kind: str) -> tuple[bytes, list[bytes]]:
        """(bytes before the messages, the FTP message payloads) of one scenario."""
        rng = self.rng
        if kind == "ftp_traversal":
            climb = b"../" * rng.randint(1, 4)
            path = rng.choice((b"", b"/", b"/ref/", b"ref/a/")) + climb + rng.choice(
                (b"etc/passwd", b"x", b"", b"ref/active.b2r")
            )  # fmt: skip
            return b"", [self._next(rng.choice((3, 4, 6, 8, 9, 11, 14)), data=path)]
        if kind == "ftp_missing_parent":
            depth = rng.randint(1, 3)
            path = b"/ref/" + b"/".join(self._name() for _ in range(depth + 1))
            return b"", [self._next(rng.choice((MKDIR, CREATE, 11)), data=path)]
        if kind == "ftp_under_file":
            path = rng.choice(FILES) + b"/" + rng.choice((b"x", b"a/b", b"..", b"", b"x/"))
            return b"", [self._next(rng.choice(PATH_OPS), data=path)]
        if kind == "ftp_long_name":
            name = b"/ref/" + b"L" * rng.randint(200, 230)
            msgs = [self._next(RESET), self._next(MKDIR, data=name)]
            msgs += [self._next(LIST, data=b"/ref", offset=k) for k in range(4)]
            return FLUSH, [*msgs, self._next(RMDIR, data=name)]
        if kind == "ftp_budget":
            path = b"/ref/" + self._name() + b".b2r"
            offset = rng.randint(BUDGET - 238, BUDGET + 300)
            msgs = [self._next(RESET), self._next(CREATE, data=path),
                    self._next(WRITE, offset=offset, data=rng.randbytes(239)),
                    self._next(TERMINATE), self._next(REMOVE, data=path)]  # fmt: skip
            return FLUSH, msgs
        raise ValueError(f"no FTP scenario {kind!r}")
