"""Hostile HIL-link traffic and flash faults for the fuzz campaign.

The HIL link (:class:`HilTraffic`) carries what a plant, or an attacker on that unsigned
link, could send: plausible pairs, pairs with NaN/inf/huge fields, pairs whose ``time_usec``
jumps far ahead (refused and counted, :data:`firmware_emulator.board.clock.MAX_HIL_STEP_US`)
or goes back, a sensor frame without its attitude and the reverse, garbage, and pairs cut or
with a byte flipped. Every pair's pressure is outside the barometer table (or not finite), so
the pre-arm check always refuses to arm: the campaign keeps the flight computer on the ground,
where its deliberate parameter sets must be accepted.

Flash faults (:class:`FlashFaults`): per chunk, one fault (ENOSPC, EIO or ENOTDIR) on one
kind of flash operation on one path, firing after a random number of matching operations,
from a deterministic share of the chunks; the campaign arms it in the flight computer's fault
plan for that chunk only. Reads only fail on ``/ref/staged.b2r``: a boot that cannot read
the parameters, the key or the active table runs on the defaults, unsigned or without a
table by design (``B2_FAULT_FLASH``, tested on its own), which is not what the campaign's
oracle measures.
"""

from __future__ import annotations

import errno
import math
import random
from collections import Counter
from dataclasses import dataclass

from bench.reliability import wire
from firmware_emulator.board.flash import FlashOp

PLANT = (1, 26)
#: Shares (per 100 HIL items) of the kinds of HIL traffic.
HIL_SHARES: dict[str, int] = {
    "pair": 40, "odd_values": 20, "time_jump": 10, "time_back": 5, "unpaired": 10,
    "hil_garbage": 5, "hil_mutated": 10,
}  # fmt: skip
ODD = (math.nan, math.inf, -math.inf, 1e38, -1e38, 0.0, -0.0, 3.4e38, 1e-45)
#: Out of the baro table (300..1200 hPa) or not finite: arming always refused.
BAD_PRESSURE = (0.0, 299.0, 1201.0, 5000.0, -1.0, math.nan, math.inf)


def deck(rng: random.Random, shares: dict[str, int]) -> list[str]:
    """One cycle of kinds: each exactly its share, in a random order."""
    cards = [kind for kind, n in shares.items() for _ in range(n)]
    rng.shuffle(cards)
    return cards


class HilTraffic:
    """HIL-link bytes from the plant's system (1/26), with the kinds drawn from a deck."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng
        self.t_us = 1_000_000
        self.seq = 0
        self._deck: list[str] = []

    def _frame(self, msgid_payload: tuple[int, bytes]) -> bytes:
        self.seq = (self.seq + 1) & 0xFF
        return wire.frame_v2(*msgid_payload, seq=self.seq, src=PLANT)

    def _frames(self, t: int, *, odd: bool = False) -> tuple[bytes, bytes]:
        """(HIL_SENSOR, HIL_STATE_QUATERNION) stamped ``t``."""
        rng = self.rng

        def v(scale: float) -> float:
            return rng.choice(ODD) if odd and rng.random() < 0.4 else rng.uniform(-scale, scale)

        sensors = [v(40.0) for _ in range(9)]
        sensors[0] = abs(sensors[0]) if math.isfinite(sensors[0]) else sensors[0]
        sensors += [rng.choice(BAD_PRESSURE), v(10.0), v(1000.0), v(80.0)]
        w, x, y, z = (1.0, 0.0, 0.0, 0.0) if not odd else (v(1.0), v(1.0), v(1.0), v(1.0))
        sensor = self._frame(wire.hil_sensor(t, tuple(sensors)))
        return sensor, self._frame(wire.hil_state(t, (w, x, y, z)))

    def _pair(self, t: int, *, odd: bool = False) -> bytes:
        sensor, state = self._frames(t, odd=odd)
        return sensor + state

    def item(self, kind: str) -> bytes:
        rng = self.rng
        if kind in ("pair", "odd_values"):
            self.t_us += 10_000
            return self._pair(self.t_us, odd=kind == "odd_values")
        if kind == "time_jump":  # far ahead: refused, and the plant's clock does not move
            ahead = self.t_us + rng.choice((2_000_000, 10**9, 1 << 62, 1 << 63))
            return self._pair(min(ahead, 2**64 - 1))
        if kind == "time_back":
            self.t_us = max(0, self.t_us - rng.randint(1, 10**6))
            return self._pair(self.t_us)
        if kind == "unpaired":  # one frame of the pair only
            self.t_us += 10_000
            return self._frames(self.t_us)[rng.randrange(2)]
        if kind == "hil_garbage":
            return rng.randbytes(rng.randint(1, 200))
        if kind == "hil_mutated":
            self.t_us += 10_000
            raw = bytearray(self._pair(self.t_us))
            raw[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)
            return bytes(raw)
        raise ValueError(f"no HIL kind {kind!r}")

    def chunk(self, n: int) -> tuple[bytes, Counter[str]]:
        kinds: Counter[str] = Counter()
        parts = []
        for _ in range(n):
            if not self._deck:
                self._deck = deck(self.rng, HIL_SHARES)
            kind = self._deck.pop()
            kinds[kind] += 1
            parts.append(self.item(kind))
        return b"".join(parts), kinds


@dataclass(frozen=True, slots=True)
class FlashFaultSpec:
    """One fault to arm in the flight computer's FaultPlan for one chunk."""

    errno: int
    ops: tuple[FlashOp, ...]
    path: str | None  # a firmware path, a directory prefix (``/ref/``) or any
    skip: int


#: Shares (per 10 chunks) of chunks with a flash fault, by errno.
FAULT_SHARES = {"none": 4, "ENOSPC": 3, "EIO": 2, "ENOTDIR": 1}
_WRITE_OPS = (FlashOp.OPEN, FlashOp.WRITE, FlashOp.SYNC, FlashOp.RENAME, FlashOp.MKDIR,
              FlashOp.REMOVE, FlashOp.TRUNCATE, FlashOp.RMDIR)  # fmt: skip
_ATOMIC_OPS = (FlashOp.OPEN, FlashOp.WRITE, FlashOp.SYNC, FlashOp.RENAME)  # one each per write
PARAMS_PATH = "/params.bin"
_PATHS = (None, PARAMS_PATH, "/signing.bin", "/ref/", "/ref/active.b2r", "/ref/staged.b2r")
_READ_PATHS = ("/ref/staged.b2r",)  # read by an activation (and FTP); the rest only at boot


class FlashFaults:
    """Per chunk: the flash fault to arm, from a deck of :data:`FAULT_SHARES`."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng
        self._deck: list[str] = []

    def next(self, *, write_of: str | None = None) -> FlashFaultSpec | None:
        """The next chunk's fault; ``write_of`` a path: on the first atomic write of that
        file (a chunk with a deliberate parameter set: ``/params.bin``, so that set is the
        one refused; with a restage: ``/ref/active.b2r``, the activation's write)."""
        rng = self.rng
        if not self._deck:
            self._deck = deck(rng, FAULT_SHARES)
        kind = self._deck.pop()
        if kind == "none":
            return None
        err, skip = getattr(errno, kind), rng.randrange(4)
        if write_of is not None:  # a chunk holds at most one such write: the first fails
            return FlashFaultSpec(err, (rng.choice(_ATOMIC_OPS),), write_of, 0)
        if rng.random() < 0.3:  # not what boot reads: a boot that cannot read runs on defaults
            return FlashFaultSpec(err, (FlashOp.READ,), rng.choice(_READ_PATHS), skip)
        ops = (rng.choice(_WRITE_OPS),)
        path = rng.choice(_PATHS)
        if path is None and ops == (FlashOp.SYNC,):
            path = "/ref/"  # (SYNC, any path) would hit a directory's sync after a rename
        return FlashFaultSpec(err, ops, path, skip)
