"""Seeded generator of hostile traffic for both links, and the oracle of what it may change.

Each chunk is a byte stream of ``n`` items whose kinds come from a deck (:data:`SHARES`:
each kind exactly its share of every 100 items, in a seeded random order), so every kind of
hostility the campaign counts is in every stream, whatever the seed:

=============  ==============================================================================
garbage        random bytes (1..300), rich in 0xFD/0xFE start markers
random_valid   any message id of the dialect, random payload, correct CRC (right CRC_EXTRA)
resized        a valid frame whose payload is cut (zero-extension!) or extended, CRC right
ftp            well-formed FTP: random opcodes, sessions, sizes, offsets, paths from a
               grammar (missing parents, paths under files, ``..``, long names), repeated
               requests (the retry cache); :mod:`bench.reliability.fuzzftp`
ftp_*          the FTP scenarios counted: traversal, missing parent, under a file, a long
               name listed, a write past the budget (``fuzzftp.SCENARIOS``)
param          PARAM_REQUEST_* with random indexes/names; PARAM_SET refused by construction:
               out of range, NaN/inf bit patterns, fractions of integer parameters, beyond
               Q16.16, wrong type (a valid value as anything but REAL32), not allowed,
               unknown names
command        COMMAND_LONG: every supported command with bad or random params, unknown
               commands, random confirmations
command_int    COMMAND_INT of any command (UNSUPPORTED)
setup_signing  SETUP_SIGNING for us that is refused by construction (initial_timestamp
               beyond 2^48-1, or broadcast) or, signing off, an all-zero key (signing stays off)
mavlink1       MAVLink 1 frames with correct CRCs (refused: MAVLink 2 only)
wrong_target   in-range PARAM_SET / commands addressed to another system or component
mutated        any of the above, then bit flips, byte edits, insertions, deletions,
               truncation, splices, bad length or incompat byte
unauth         (signing on) frames signed with a wrong key, with a broken signature, or
               replays of frames the flight computer accepted before
=============  ==============================================================================

plus, every :data:`EFFECT_EVERY` items, an ``effect``: an in-range PARAM_SET of a parameter
without cross-checks (signed when signing is on), preceded by 280 zero bytes so that no
pending candidate can swallow it. These are the only requests meant to change anything;
:class:`ParamOracle` applies them in stream order, using the ranges of ``docs/firmware.md``
written out here (not the firmware's table). Every :data:`RESTAGE_EVERY` items a
``restage`` uploads the active table again and activates it (the activation's flash write
path; the table stays the same). Random payloads never carry a SETUP_SIGNING for us (its
target is forced elsewhere) and SET_MESSAGE_INTERVAL never switches HEARTBEAT off (both are
valid requests that would end the campaign's own measurements).

With ``hil=True`` each chunk also carries HIL-link bytes (``Chunk.hil``,
:mod:`bench.reliability.fuzzhil`), and with ``flash_faults`` a flash fault to arm for it
(``Chunk.fault``): ``"any"``, in chunks without deliberate sets, on any operation and path
(on the activation's write of ``/ref/active.b2r`` in a chunk with a restage); ``"params"``,
on a write of ``/params.bin``, in chunks with them.
"""

from __future__ import annotations

import random
from collections import Counter
from dataclasses import dataclass

from bench.reliability import wire
from bench.reliability.fuzzftp import SCENARIOS, FtpTraffic
from bench.reliability.fuzzhil import FlashFaults, FlashFaultSpec, HilTraffic, deck
from bench.reliability.oracle import DOC_PARAMS, DOC_SCALE, SIMPLE, wire_bits
from protocols import b2r
from protocols.wire import ACTIVE_PATH

FLUSH = bytes(280)  # longer than any frame: whatever candidate is pending completes and fails

#: Items of each kind in every 100 (the deck).
SHARES: dict[str, int] = {
    "garbage": 8, "random_valid": 16, "resized": 9, "ftp": 10, "ftp_traversal": 2,
    "ftp_missing_parent": 1, "ftp_under_file": 2, "ftp_long_name": 1, "ftp_budget": 1,
    "param": 12, "command": 9, "command_int": 2, "setup_signing": 2, "mavlink1": 3,
    "wrong_target": 3, "mutated": 19,
}  # fmt: skip
UNAUTH_SHARE = 8  # with signing on, added to every 100
#: Kinds whose frames arrive whole with a valid CRC (with signing on: each one refused).
INTACT = frozenset({"random_valid", "resized", "ftp", "param", "command", "command_int",
                    "setup_signing", "wrong_target", "unauth", *SCENARIOS})  # fmt: skip
EFFECT_EVERY = 250
RESTAGE_EVERY = 1100  # not a multiple of EFFECT_EVERY: restages in chunks without effects
PROBE_BASE = 31_000  # probe: unsupported COMMAND_LONG 31000 + k -> COMMAND_ACK UNSUPPORTED
HIL_PER_ITEM = 0.25  # HIL items per telemetry item (hil=True)
TIMESTAMP_MAX = (1 << 48) - 1

NAN_BITS = (0x7FC00000, 0xFFC00000, 0x7F800000, 0xFF800000, 0x7FA00000, 0x7F800001)
COMMANDS = (400, 246, 511, 512, 520, 45300, 45301, 176, 179, 31, 0, 65535)
STREAM_IDS = (30, 29, 36, 52501, 52500, 148, 0, 99, 65535)


@dataclass
class Chunk:
    data: bytes
    kinds: Counter[str]
    effects: list[tuple[str, int]]  # deliberate in-range PARAM_SETs in order (name, value)
    probe: int  # the COMMAND_ACK command id that answers this chunk's closing probe
    intact_refusable: int = 0  # signing on: CRC-valid frames that must be refused
    replays: int = 0
    hil: bytes = b""  # HIL-link bytes to send alongside
    fault: FlashFaultSpec | None = None  # a flash fault to arm for this chunk


class FuzzStream:
    """Chunks of hostile traffic (see module docstring); same seed, same bytes."""

    def __init__(
        self,
        seed: int,
        *,
        key: bytes | None = None,
        ts0: int = 0,
        reference: bytes | None = None,
        hil: bool = False,
        flash_faults: str | None = None,  # "any", "params" (module docstring)
    ) -> None:
        self.rng = random.Random(seed)
        self.key = key  # signing on: the flight computer's key (effects and probes signed)
        self.ts = ts0  # next signing timestamp of our (255, 190, link 0) stream
        self.seq = 0
        self.probes = 0
        self.items = 0
        self.ftp_traffic = FtpTraffic(self.rng)
        self.hil = HilTraffic(self.rng) if hil else None
        if flash_faults not in (None, "any", "params"):
            raise ValueError(f"flash_faults {flash_faults!r}: 'any', 'params' or None")
        self.fault_mode = flash_faults
        self.faults = FlashFaults(self.rng) if flash_faults else None
        self.reference = reference  # restaged every RESTAGE_EVERY items (None: never)
        self._accepted: list[bytes] = []  # signed frames accepted before (replay material)
        self._ftp_src = wire.GCS
        self.mutated_intact = False
        self._shares = dict(SHARES)
        if key is not None:
            self._shares["unauth"] = UNAUTH_SHARE
        self._deck: list[str] = []

    # --- framing --------------------------------------------------------------------
    def _seq(self) -> int:
        self.seq = (self.seq + 1) & 0xFF
        return self.seq

    def _frame(self, msgid: int, payload: bytes) -> bytes:
        return wire.frame_v2(msgid, payload, seq=self._seq(), src=self._src())

    def _src(self) -> tuple[int, int]:
        r = self.rng.random()
        return wire.GCS if r < 0.7 else (self.rng.randrange(256), self.rng.randrange(256))

    def signed(self, msgid: int, payload: bytes) -> bytes:
        """A frame signed with the true key (an authenticated request)."""
        assert self.key is not None
        self.ts += 1
        return wire.sign(msgid, payload, self.key, self.ts, seq=self._seq())

    def advance_ts(self, ts: int) -> None:
        """Keep our stream's timestamps near the flight computer's clock (never back)."""
        self.ts = max(self.ts, ts)

    def _request(self, msgid: int, payload: bytes) -> bytes:
        """An effect/probe frame: signed when signing is on."""
        if self.key is not None:
            raw = self.signed(msgid, payload)
            self._accepted.append(raw)
            del self._accepted[:-64]
            return raw
        return wire.frame_v2(msgid, payload, seq=self._seq())

    # --- kinds ----------------------------------------------------------------------
    def garbage(self) -> bytes:
        rng = self.rng
        n = rng.randint(1, 300)
        data = bytearray(rng.randbytes(n))
        for _ in range(rng.randint(0, 6)):
            data[rng.randrange(n)] = rng.choice((0xFD, 0xFE))
        return bytes(data)

    def random_payload(self) -> tuple[int, bytes]:
        rng = self.rng
        msgid = rng.choice(wire.known_ids()) if rng.random() < 0.6 else rng.choice(
            (20, 21, 23, 76, 110, 256, 75, 11, 43, 44, 45, 47, 51, 66, 69, 109, 111, 300)
        )  # fmt: skip
        if msgid not in wire.known_ids():
            msgid = 76
        payload = bytearray(rng.randbytes(wire.payload_len(msgid)))
        if msgid == 256 and len(payload) >= 10:  # SETUP_SIGNING: never for us
            payload[8] = rng.randrange(2, 255)
        return msgid, bytes(payload)

    def random_valid(self) -> bytes:
        return self._frame(*self.random_payload())

    def resized(self) -> bytes:
        rng = self.rng
        msgid, payload = self.random_payload() if rng.random() < 0.5 else self._semantic()
        if rng.random() < 0.5:
            payload = payload[: rng.randint(0, len(payload))]
        else:
            payload = payload + rng.randbytes(rng.randint(1, max(1, 255 - len(payload))))
            payload = payload[:255]
        if msgid == 256 and len(payload) >= 10:
            payload = payload[:8] + bytes((rng.randrange(2, 255),)) + payload[9:]
        return self._frame(msgid, payload)

    def _semantic(self) -> tuple[int, bytes]:
        r = self.rng.random()
        if r < 0.4:
            return 110, self._ftp_body()
        if r < 0.7:
            return self._param_msg()
        return self._command_msg()

    def _ftp_body(self) -> bytes:
        return self.ftp_traffic.random()

    def ftp(self) -> bytes:
        body = self._ftp_body()
        if not self.ftp_traffic.retried:  # a retry comes from the sender of the original
            self._ftp_src = self._src()
        return wire.frame_v2(110, body, seq=self._seq(), src=self._ftp_src)

    def ftp_scenario(self, kind: str) -> tuple[bytes, int]:
        """(bytes, frames) of one counted FTP scenario, from the ground station's system."""
        before, msgs = self.ftp_traffic.scenario(kind)
        frames = [wire.frame_v2(110, m, seq=self._seq()) for m in msgs]
        return before + b"".join(frames), len(frames)

    def _bad_value(self, name: str) -> int:
        """REAL32 bits of a value the parameter cannot take (range, NaN, no stored form)."""
        lo, hi, _d, allowed = DOC_PARAMS[name]
        rng = self.rng
        r = rng.random()
        if r < 0.3:
            return wire_bits(name, rng.choice((lo - 1, hi + 1, lo - rng.randint(1, 1 << 20),
                                               hi + rng.randint(1, 1 << 20))))  # fmt: skip
        if r < 0.55:
            return rng.choice(NAN_BITS)
        gaps = [v for v in range(lo, hi + 1) if v not in allowed] if allowed else []
        if r < 0.7 and gaps:
            return wire_bits(name, rng.choice(gaps))  # inside min..max but not allowed
        if r < 0.85 and DOC_SCALE[name] != 65536:  # between two stored values
            return wire.float_bits((rng.randint(lo, hi - 1) + 0.5) / DOC_SCALE[name])
        return wire.float_bits(rng.choice((65536.0, -1e10, 3e38)))  # no Q16.16 / int32 form

    def _param_msg(self) -> tuple[int, bytes]:
        rng = self.rng
        r = rng.random()
        names = list(DOC_PARAMS)
        if r < 0.15:
            return wire.pack("PARAM_REQUEST_LIST", *rng.choice((wire.FC, (0, 0), (1, 0))))
        if r < 0.4:
            index = rng.choice((-1, -1, rng.randrange(21), 21, 32767, -32768, rng.randint(-5, 40)))
            asked = rng.choice((rng.choice(names).encode(), rng.randbytes(16), b"", b"NOPE"))
            return wire.param_read(index, asked)
        name = rng.choice(names)
        raw = name.encode()
        if rng.random() < 0.15:
            raw = rng.choice((raw.lower(), raw + b"X", raw[:-1], rng.randbytes(16), b"\0" + raw))
            if raw.split(b"\0", 1)[0].decode("ascii", "replace") in DOC_PARAMS:
                raw = b"UNKNOWN_" + raw[:8]
            return wire.param_set(raw[:16], rng.randrange(1 << 32), ptype=rng.choice((6, 9)))
        if rng.random() < 0.15:
            lo, hi, _d, allowed = DOC_PARAMS[name]
            ok = rng.choice(allowed) if allowed else rng.randint(lo, hi)
            ptype = rng.choice((1, 2, 3, 4, 5, 6, 7, 8, 10, 0, 255))  # all but REAL32
            bits = rng.choice((wire_bits(name, ok), wire.int32_bits(ok)))  # C-cast, byte-wise
            return wire.param_set(raw, bits, ptype=ptype)
        return wire.param_set(raw, self._bad_value(name))

    def param(self) -> bytes:
        return self._frame(*self._param_msg())

    def _command_msg(self) -> tuple[int, bytes]:
        rng = self.rng
        cmd = rng.choice(COMMANDS) if rng.random() < 0.8 else rng.randrange(65536)
        odd = (float("nan"), float("inf"), -1.0, 2.0, 0.5, 1e30, 65536.0, 3.0)

        def p() -> float:
            return rng.choice(odd) if rng.random() < 0.5 else rng.uniform(-1e6, 1e6)

        params = [p() for _ in range(7)]
        if cmd == 511:  # SET_MESSAGE_INTERVAL: never switch the heartbeat off
            params[0] = float(rng.choice((*STREAM_IDS[:-3], 99, 65535)))
            params[1] = rng.choice((-1.0, 0.0, 1.0, 1000.0, 1e6, 1e9, float("nan")))
        elif cmd in (400, 246):
            params[0] = rng.choice((0.0, 1.0, 2.0, 3.0, float("nan"), -1.0))
        elif cmd == 45300:
            params[0], params[1] = float(rng.randrange(65536)), float(rng.randrange(65536))
        elif cmd == 512:
            params[0] = float(rng.choice(STREAM_IDS))
        return wire.command_long(cmd, *params, confirmation=rng.randrange(256) if
                                 rng.random() < 0.3 else 0)  # fmt: skip

    def command(self) -> bytes:
        return self._frame(*self._command_msg())

    def command_int(self) -> bytes:
        rng = self.rng
        cmd = rng.choice(COMMANDS) if rng.random() < 0.8 else rng.randrange(65536)
        params = [rng.uniform(-1e6, 1e6) for _ in range(5)]
        target = wire.FC if rng.random() < 0.8 else (0, 0)
        x, y = rng.randrange(-(1 << 31), 1 << 31), rng.randrange(-(1 << 31), 1 << 31)
        return self._frame(*wire.command_int(cmd, *params, x=x, y=y, target=target))

    def setup_signing(self) -> bytes:
        """SETUP_SIGNING for us that changes nothing (see module docstring)."""
        rng = self.rng
        key = rng.randbytes(32)
        r = rng.random()
        if r < 0.5:
            ts, target = rng.randint(TIMESTAMP_MAX + 1, (1 << 64) - 1), wire.FC
        elif r < 0.8 or self.key is not None:
            ts, target = rng.randrange(1 << 48), (0, rng.choice((0, 1)))  # broadcast
        else:
            ts, target, key = rng.randrange(1 << 48), wire.FC, bytes(32)  # off, stays off
        return wire.frame_v2(*wire.pack("SETUP_SIGNING", ts, *target, key), seq=self._seq())

    def mavlink1(self) -> bytes:
        rng = self.rng
        msgid = rng.choice((0, 20, 21, 23, 76, 110))
        payload = rng.randbytes(wire.payload_len(msgid))
        return wire.frame_v1(msgid, payload, seq=self._seq())

    def wrong_target(self) -> bytes:
        rng = self.rng
        target = rng.choice(((2, 1), (1, 2), (255, 190), (rng.randrange(2, 256), 0),
                             (0, rng.randrange(2, 256))))  # fmt: skip
        if rng.random() < 0.6:
            name = rng.choice(SIMPLE)
            lo, hi, _d, _a = DOC_PARAMS[name]
            value = wire_bits(name, rng.randint(lo, hi))
            return self._frame(*wire.param_set(name.encode(), value, target=target))
        cmd = rng.choice((45301, 246, 400, 45300, 511))
        return self._frame(*wire.command_long(cmd, 1.0, target=target))

    def mutated(self) -> bytes:
        rng = self.rng
        orig = getattr(self, rng.choice(("random_valid", "ftp", "param", "command")))()
        base = bytearray(orig)
        for _ in range(rng.randint(1, 3)):
            n = len(base)
            op = rng.randrange(9)
            if op == 0 and n:
                for _ in range(rng.randint(1, 8)):
                    base[rng.randrange(n)] ^= 1 << rng.randrange(8)
            elif op == 1 and n:
                base[rng.randrange(n)] = rng.randrange(256)
            elif op == 2:
                at = rng.randrange(n + 1)
                base[at:at] = rng.randbytes(rng.randint(1, 20))
            elif op == 3 and n > 1:
                at = rng.randrange(n)
                del base[at : at + rng.randint(1, 20)]
            elif op == 4 and n > 3:  # cut >= 3 bytes: a frame missing only its last CRC
                del base[rng.randrange(1, n - 2) :]  # byte is completed by the next byte 1 in 256
            elif op == 5 and n > 2:
                base[1] = rng.randrange(256)  # length byte
            elif op == 6 and n > 3:
                base[2] = rng.choice((0x02, 0x80, 0xFF, 0x01))  # incompat flags
            elif op == 7:  # the start of another frame, never all of it
                other = self.random_valid()
                base += other[: rng.randint(1, min(30, len(other) - 1))]
            elif op == 8 and n > 10:
                base[7:10] = rng.randbytes(3)  # message id
        self.mutated_intact = orig in base  # edits only before or after the frame
        return bytes(base)

    def unauth(self) -> bytes:
        """Signing on: a forged or replayed frame (all must be refused and counted)."""
        rng = self.rng
        r = rng.random()
        if r < 0.35 and self._accepted:
            return rng.choice(self._accepted)  # replay, byte for byte
        name = rng.choice(SIMPLE)
        lo, hi, _d, _a = DOC_PARAMS[name]
        msgid, payload = wire.param_set(name.encode(), wire_bits(name, rng.randint(lo, hi)))
        if r < 0.7:
            wrong = rng.randbytes(32)
            return wire.sign(msgid, payload, wrong, self.ts + rng.randrange(1, 1000),
                             seq=self._seq())  # fmt: skip
        assert self.key is not None
        raw = bytearray(wire.sign(msgid, payload, self.key, self.ts + 5, seq=self._seq()))
        raw[-1 - rng.randrange(6)] ^= 1 << rng.randrange(8)  # a broken signature
        return bytes(raw)

    # --- chunks ---------------------------------------------------------------------
    def effect(self) -> tuple[bytes, tuple[str, int]]:
        rng = self.rng
        name = rng.choice(SIMPLE)
        lo, hi, _d, _a = DOC_PARAMS[name]
        value = rng.randint(lo, hi)
        target = rng.choice((wire.FC, (0, 0), (1, 0), (0, 1)))
        bits = wire_bits(name, value)
        return FLUSH + self._request(*wire.param_set(name.encode(), bits, target=target)), (
            name,
            value,
        )

    def probe(self) -> tuple[bytes, int]:
        """A closing request whose answer (COMMAND_ACK of an unsupported command) proves
        the flight computer got through everything before it."""
        cmd = PROBE_BASE + self.probes % 1000
        self.probes += 1
        return FLUSH + self._request(*wire.command_long(cmd)), cmd

    def restage(self) -> bytes:
        """Upload the active table again (CreateFile, WriteFile, TerminateSession) and
        activate it: the activation's flash write, nothing changed."""
        assert self.reference is not None
        ftp = self.ftp_traffic
        msgs = [ftp._next(2), ftp._next(6, data=b"/ref/staged.b2r")]
        ref = self.reference
        msgs += [ftp._next(7, offset=o, data=ref[o : o + 239]) for o in range(0, len(ref), 239)]
        msgs.append(ftp._next(1))
        frames = [self._request(110, m) for m in msgs]
        ident = b2r.identity(ref)
        frames.append(self._request(*wire.command_long(45300, ident & 0xFFFF, ident >> 16)))
        return FLUSH + b"".join(frames)

    def _next_kind(self) -> str:
        if not self._deck:
            self._deck = deck(self.rng, self._shares)
        return self._deck.pop()

    def chunk(self, n: int) -> Chunk:
        parts: list[bytes] = []
        kinds: Counter[str] = Counter()
        effects: list[tuple[str, int]] = []
        refusable = replays = 0
        restaged = False
        signing = self.key is not None
        for _ in range(n):
            self.items += 1
            if self.items % EFFECT_EVERY == 0:
                raw, eff = self.effect()
                parts.append(raw)
                effects.append(eff)
                kinds["effect"] += 1
            if self.reference is not None and self.items % RESTAGE_EVERY == 0:
                parts.append(self.restage())
                kinds["restage"] += 1
                restaged = True
            kind = self._next_kind()
            before = self._accepted[:] if kind == "unauth" else None
            frames = 1
            if kind in SCENARIOS:
                raw, frames = self.ftp_scenario(kind)
            else:
                raw = getattr(self, kind)()
            parts.append(raw)
            kinds[kind] += 1
            if signing and (kind in INTACT or (kind == "mutated" and self.mutated_intact)):
                refusable += frames
                if kind == "unauth" and before is not None and raw in before:
                    replays += 1
        raw, cmd = self.probe()
        parts.append(raw)
        hil = b""
        if self.hil is not None:
            hil, hil_kinds = self.hil.chunk(max(1, round(n * HIL_PER_ITEM)))
            kinds.update(hil_kinds)
        fault = None
        if self.faults is not None and (self.fault_mode == "params") == bool(effects):
            write_of = "/params.bin" if effects else ACTIVE_PATH if restaged else None
            fault = self.faults.next(write_of=write_of)  # params: the oracle knows
        data = b"".join(parts)
        return Chunk(data, kinds, effects, cmd, refusable, replays, hil, fault)
