"""The reference store: the active table in RAM, its flash copy, and activation.

Flow (``docs/architecture.md``): FTP writes ``/ref/staged.b2r``; the ground checks the
transfer with CalcFileCRC32; ``MAV_CMD_B2_ACTIVATE_REFERENCE(id_lo16, id_hi16)`` makes the
firmware

1. read the staged file (refused when missing or larger than the RAM budget),
2. decode it (``protocols.b2r.decode``: magic, version, sizes, trailer CRC) and compare its
   identity (``protocols.b2r.identity``: the trailer's value) with the command's,
3. check it for flight (``validate_for_flight``, then the core's ``ref_view``),
4. write it atomically to ``/ref/active.b2r`` and only then swap the RAM copy.

:attr:`ReferenceStore.identity` is what ``B2_FC_STATUS.ref_id`` reports (0: none).

Any failure leaves the previous table active and returns the cause. Reading ``.b2r`` through
``protocols.b2r`` is the flash loader, not the control path; the control path only ever sees
the integer columns of :class:`~firmware_emulator.core.RefView`.
"""

from __future__ import annotations

from firmware_emulator.board import REF_STORE_BYTES
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.core import RefView, ref_view
from protocols.b2r import decode, identity, validate_for_flight
from protocols.errors import ReferenceFormatError
from protocols.wire import ACTIVE_PATH, STAGED_PATH


class ReferenceStore:
    def __init__(self, flash: FlashStore, budget: int = REF_STORE_BYTES) -> None:
        self.flash = flash
        self.budget = budget
        self.active: RefView | None = None
        self.identity = 0
        self.activations = 0
        self.refusals = 0

    def _check(self, data: bytes | None, what: str) -> RefView:
        if data is None:
            raise ReferenceFormatError(f"no {what} reference in flash")
        if len(data) > self.budget:
            raise ReferenceFormatError(
                f"{what} reference is {len(data)} B, RAM budget {self.budget} B"
            )
        table = decode(data)
        validate_for_flight(table)
        return ref_view(table)

    def boot_load(self) -> str | None:
        """Load ``/ref/active.b2r`` at boot; returns why a stored table was refused (None
        when it was loaded or when there is none)."""
        try:
            data = self.flash.read(ACTIVE_PATH)
        except OSError as exc:  # not a file (e.g. a directory): no table, say why
            return f"active reference unreadable: {exc.strerror}"
        if data is None:
            return None
        try:
            view = self._check(data, "active")
        except ReferenceFormatError as exc:
            return f"active reference invalid: {exc}"
        self.active, self.identity = view, identity(data)
        return None

    def activate(self, expected_identity: int) -> str | None:
        """Validate the staged file and make it active; returns the refusal cause or None."""
        try:
            data = self.flash.read(STAGED_PATH)
        except OSError as exc:  # a directory made by FTP CreateDirectory, say
            self.refusals += 1
            return f"reference refused: staged file unreadable ({exc.strerror})"
        try:
            view = self._check(data, "staged")
            assert data is not None
            staged = identity(data)
            if staged != expected_identity:
                raise ReferenceFormatError(
                    f"staged table is 0x{staged:08x}, expected 0x{expected_identity:08x}"
                )
        except ReferenceFormatError as exc:
            self.refusals += 1
            return f"reference refused: {exc}"
        assert data is not None
        try:
            self.flash.write_atomic(ACTIVE_PATH, data)
        except OSError as exc:
            self.refusals += 1
            return f"reference refused: flash write failed ({exc.strerror})"
        self.active, self.identity = view, staged
        self.activations += 1
        return None
