"""The flight computer's state machine: transitions are data, ``next_state`` is pure.

States are ``protocols.wire.FcState`` (``B2_FC_STATE`` of ``protocols/b2.xml``). Each row of
:data:`TRANSITIONS` names a source state, the conditions that must be true, the
conditions that must be false, the destination and a reason code. Within one source state
the rows are mutually exclusive (every pair differs in a condition that one row requires
and the other forbids; ``tests/firmware_core`` checks that over all condition vectors), so
no row order or priority is hidden in code: at most one row matches.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from enum import IntEnum

from protocols.wire import FcState


class Reason(IntEnum):
    """Why a transition happened (0: none this tick). Texts in :data:`REASON_TEXT`."""

    NONE = 0
    BOOT_NO_REFERENCE = 1
    BOOT_WITH_REFERENCE = 2
    REFERENCE_ACTIVATED = 3
    REFERENCE_LOST = 4
    ARMED = 5
    DISARMED = 6
    TRIGGERED = 7
    REFERENCE_FINISHED = 8
    PITCH_LIMIT = 9
    DISARMED_IN_FLIGHT = 10
    SENSOR_TIMEOUT = 11
    CLEARED = 12
    ROLL_LIMIT = 13


#: One-line texts for STATUSTEXT (each fits MAVLink's 50-character STATUSTEXT field).
REASON_TEXT: dict[Reason, str] = {
    Reason.NONE: "",
    Reason.BOOT_NO_REFERENCE: "boot done, no reference",
    Reason.BOOT_WITH_REFERENCE: "boot done, reference active",
    Reason.REFERENCE_ACTIVATED: "reference activated",
    Reason.REFERENCE_LOST: "reference no longer valid",
    Reason.ARMED: "armed, waiting for launch",
    Reason.DISARMED: "disarmed",
    Reason.TRIGGERED: "launch detected, following reference",
    Reason.REFERENCE_FINISHED: "reference finished, throttle cut",
    Reason.PITCH_LIMIT: "ABORT: pitch beyond limit",
    Reason.DISARMED_IN_FLIGHT: "ABORT: disarmed in flight",
    Reason.SENSOR_TIMEOUT: "ABORT: sensor timeout",
    Reason.CLEARED: "faults cleared",
    Reason.ROLL_LIMIT: "ABORT: roll beyond limit",
}


@dataclass(frozen=True, slots=True)
class Conditions:
    """Everything a transition may depend on, evaluated once per tick."""

    boot_done: bool = False
    reference_valid: bool = False
    arm_requested: bool = False
    prearm_ok: bool = False
    disarm_requested: bool = False
    triggered: bool = False
    reference_finished: bool = False
    pitch_limit: bool = False
    sensor_timeout: bool = False
    clear_requested: bool = False
    roll_limit: bool = False  # last: the masks of the ten conditions before it keep their bits

    def mask(self) -> int:
        """The conditions as a bit mask (bit i = i-th field, in declaration order)."""
        m = 0
        for i, name in enumerate(CONDITION_NAMES):
            if getattr(self, name):
                m |= 1 << i
        return m


CONDITION_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Conditions))
#: Bit of each condition in :meth:`Conditions.mask` / :func:`next_state_mask`.
COND_BIT: dict[str, int] = {name: 1 << i for i, name in enumerate(CONDITION_NAMES)}


@dataclass(frozen=True, slots=True)
class Transition:
    """One row: from ``src``, when all of ``when`` hold and none of ``unless``, go to ``dst``."""

    src: FcState
    when: frozenset[str]
    unless: frozenset[str]
    dst: FcState
    reason: Reason


def _row(src: FcState, when: str, unless: str, dst: FcState, reason: Reason) -> Transition:
    return Transition(src, frozenset(when.split()), frozenset(unless.split()), dst, reason)


S = FcState
R = Reason

#: The transition table. ``when`` / ``unless`` are space-separated condition names.
TRANSITIONS: tuple[Transition, ...] = (
    _row(S.BOOT, "boot_done", "reference_valid", S.IDLE, R.BOOT_NO_REFERENCE),
    _row(S.BOOT, "boot_done reference_valid", "", S.REFERENCE_LOADED, R.BOOT_WITH_REFERENCE),
    _row(S.IDLE, "reference_valid", "", S.REFERENCE_LOADED, R.REFERENCE_ACTIVATED),
    _row(S.REFERENCE_LOADED, "", "reference_valid", S.IDLE, R.REFERENCE_LOST),
    _row(S.REFERENCE_LOADED, "reference_valid arm_requested prearm_ok", "", S.ARMED, R.ARMED),
    _row(S.ARMED, "", "reference_valid", S.IDLE, R.REFERENCE_LOST),
    _row(S.ARMED, "reference_valid disarm_requested", "", S.REFERENCE_LOADED, R.DISARMED),
    _row(
        S.ARMED,
        "reference_valid sensor_timeout",
        "disarm_requested",
        S.ABORT,
        R.SENSOR_TIMEOUT,
    ),
    _row(
        S.ARMED,
        "reference_valid triggered",
        "disarm_requested sensor_timeout",
        S.FLYING,
        R.TRIGGERED,
    ),
    _row(S.FLYING, "disarm_requested", "", S.ABORT, R.DISARMED_IN_FLIGHT),
    _row(S.FLYING, "", "disarm_requested reference_valid", S.ABORT, R.REFERENCE_LOST),
    _row(S.FLYING, "reference_valid pitch_limit", "disarm_requested", S.ABORT, R.PITCH_LIMIT),
    _row(
        S.FLYING,
        "reference_valid roll_limit",
        "disarm_requested pitch_limit",
        S.ABORT,
        R.ROLL_LIMIT,
    ),
    _row(
        S.FLYING,
        "reference_valid sensor_timeout",
        "disarm_requested pitch_limit roll_limit",
        S.ABORT,
        R.SENSOR_TIMEOUT,
    ),
    _row(
        S.FLYING,
        "reference_valid reference_finished",
        "disarm_requested pitch_limit roll_limit sensor_timeout",
        S.DONE,
        R.REFERENCE_FINISHED,
    ),
    _row(S.DONE, "clear_requested", "reference_valid", S.IDLE, R.CLEARED),
    _row(S.DONE, "clear_requested reference_valid", "", S.REFERENCE_LOADED, R.CLEARED),
    _row(S.ABORT, "clear_requested", "reference_valid", S.IDLE, R.CLEARED),
    _row(S.ABORT, "clear_requested reference_valid", "", S.REFERENCE_LOADED, R.CLEARED),
)
del S, R


def _compile(
    rows: tuple[Transition, ...],
) -> dict[int, tuple[tuple[int, int, FcState, Reason], ...]]:
    bit = COND_BIT
    out: dict[int, list[tuple[int, int, FcState, Reason]]] = {int(s): [] for s in FcState}
    for r in rows:
        unknown = (r.when | r.unless) - set(CONDITION_NAMES)
        if unknown:
            raise ValueError(f"transition {r} names unknown conditions {sorted(unknown)}")
        need = sum(bit[n] for n in r.when)
        forbid = sum(bit[n] for n in r.unless)
        out[int(r.src)].append((need, forbid, r.dst, r.reason))
    return {k: tuple(v) for k, v in out.items()}


_BY_STATE = _compile(TRANSITIONS)


def matching_rows(state: int, conditions: Conditions) -> list[Transition]:
    """All rows of ``state`` whose guard holds (at most one, by construction; for tests)."""
    return [
        r
        for r in TRANSITIONS
        if r.src == state
        and all(getattr(conditions, n) for n in r.when)
        and not any(getattr(conditions, n) for n in r.unless)
    ]


def next_state_mask(state: int, mask: int) -> tuple[FcState, Reason]:
    """:func:`next_state` on a condition bit mask (the hot path of the control tick)."""
    for need, forbid, dst, reason in _BY_STATE[state]:
        if mask & need == need and not mask & forbid:
            return dst, reason
    return FcState(state), Reason.NONE


def next_state(state: int, conditions: Conditions) -> tuple[FcState, Reason]:
    """The state after one tick and why (``Reason.NONE`` when no row matched)."""
    return next_state_mask(state, conditions.mask())
