"""The transition table: every row fires on its own guard, and rows never overlap."""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET

import pytest

from firmware_emulator.core.state_machine import (
    CONDITION_NAMES,
    REASON_TEXT,
    TRANSITIONS,
    Conditions,
    FcState,
    Reason,
    Transition,
    matching_rows,
    next_state,
    next_state_mask,
)
from protocols.dialect import XML_PATH


def conds(names: frozenset[str] | set[str]) -> Conditions:
    return Conditions(**{n: True for n in names})


def all_condition_vectors() -> list[Conditions]:
    return [
        Conditions(**dict(zip(CONDITION_NAMES, bits, strict=True)))
        for bits in itertools.product((False, True), repeat=len(CONDITION_NAMES))
    ]


def test_states_match_b2_fc_state_enum_in_the_dialect() -> None:
    root = ET.parse(XML_PATH).getroot()
    enum = next(e for e in root.iter("enum") if e.get("name") == "B2_FC_STATE")
    values = {e.get("name"): int(e.get("value", "-1")) for e in enum.iter("entry")}
    assert values == {f"B2_FC_STATE_{s.name}": int(s) for s in FcState}


@pytest.mark.parametrize(
    "row", TRANSITIONS, ids=lambda r: f"{r.src.name}->{r.dst.name}:{r.reason.name}"
)
def test_every_row_fires_on_exactly_its_guard(row: Transition) -> None:
    c = conds(row.when)
    assert next_state(row.src, c) == (row.dst, row.reason)
    assert matching_rows(row.src, c) == [row]
    # each forbidding condition blocks the row
    for name in row.unless:
        blocked = conds(row.when | {name})
        assert row not in matching_rows(row.src, blocked)
    # each required condition is needed
    for name in row.when:
        assert row not in matching_rows(row.src, conds(row.when - {name}))


def test_rows_are_unambiguous_for_every_condition_vector() -> None:
    vectors = all_condition_vectors()
    assert len(vectors) == 2 ** len(CONDITION_NAMES)
    for state in FcState:
        for c in vectors:
            rows = matching_rows(state, c)
            assert len(rows) <= 1, (state, c, rows)
            expected = (rows[0].dst, rows[0].reason) if rows else (state, Reason.NONE)
            assert next_state(state, c) == expected
            assert next_state_mask(state, c.mask()) == expected


def test_no_conditions_no_transition_and_terminal_states_need_a_clear() -> None:
    # with a valid reference and nothing else happening, only IDLE moves (to LOADED)
    assert next_state(FcState.IDLE, Conditions(reference_valid=True))[0] == FcState.REFERENCE_LOADED
    for state in set(FcState) - {FcState.IDLE}:
        assert next_state(state, Conditions(reference_valid=True)) == (state, Reason.NONE)
    everything_but_clear = Conditions(**{n: n != "clear_requested" for n in CONDITION_NAMES})
    for state in (FcState.DONE, FcState.ABORT):
        assert next_state(state, everything_but_clear) == (state, Reason.NONE)


def test_flight_paths() -> None:
    s = FcState.BOOT
    s, r = next_state(s, Conditions(boot_done=True))
    assert (s, r) == (FcState.IDLE, Reason.BOOT_NO_REFERENCE)
    s, r = next_state(s, Conditions(boot_done=True, reference_valid=True))
    assert (s, r) == (FcState.REFERENCE_LOADED, Reason.REFERENCE_ACTIVATED)
    # arm refused by a failed pre-arm check
    assert next_state(s, conds({"reference_valid", "arm_requested"}))[0] == s
    s, r = next_state(s, conds({"reference_valid", "arm_requested", "prearm_ok"}))
    assert (s, r) == (FcState.ARMED, Reason.ARMED)
    # disarm wins over a simultaneous trigger
    assert next_state(s, conds({"reference_valid", "triggered", "disarm_requested"})) == (
        FcState.REFERENCE_LOADED,
        Reason.DISARMED,
    )
    # a sensor timeout while armed aborts even if the trigger fired
    assert next_state(s, conds({"reference_valid", "triggered", "sensor_timeout"})) == (
        FcState.ABORT,
        Reason.SENSOR_TIMEOUT,
    )
    # pitch is not checked before launch (the vehicle is in a hand)
    assert next_state(s, conds({"reference_valid", "pitch_limit"})) == (s, Reason.NONE)
    s, r = next_state(s, conds({"reference_valid", "triggered"}))
    assert (s, r) == (FcState.FLYING, Reason.TRIGGERED)
    assert next_state(s, conds({"reference_valid", "pitch_limit", "reference_finished"})) == (
        FcState.ABORT,
        Reason.PITCH_LIMIT,
    )
    assert next_state(s, conds({"reference_valid", "disarm_requested", "pitch_limit"})) == (
        FcState.ABORT,
        Reason.DISARMED_IN_FLIGHT,
    )
    assert next_state(s, conds(set())) == (FcState.ABORT, Reason.REFERENCE_LOST)
    s, r = next_state(s, conds({"reference_valid", "reference_finished"}))
    assert (s, r) == (FcState.DONE, Reason.REFERENCE_FINISHED)
    assert next_state(s, conds({"clear_requested"})) == (FcState.IDLE, Reason.CLEARED)
    assert next_state(s, conds({"clear_requested", "reference_valid"})) == (
        FcState.REFERENCE_LOADED,
        Reason.CLEARED,
    )


def test_every_state_is_reachable_and_leavable() -> None:
    assert {r.dst for r in TRANSITIONS} == set(FcState) - {FcState.BOOT}
    assert {r.src for r in TRANSITIONS} == set(FcState)


def test_reason_texts_fit_statustext() -> None:
    assert set(REASON_TEXT) == set(Reason)
    assert all(len(t) <= 50 for t in REASON_TEXT.values())
    assert all(REASON_TEXT[r.reason] for r in TRANSITIONS)
