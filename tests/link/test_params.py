"""The parameter client against a scripted pymavlink parameter server (virtual time).

The server is written with pymavlink alone and behaves as the protocol (and ``b2fc``) does:
REAL32 values, the stored value echoed, a refusal answered with STATUSTEXT, PARAM_ERROR and
the old value, an unknown name with PARAM_ERROR ``DOES_NOT_EXIST`` only.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from groundstation.errors import LinkTimeout
from groundstation.link.params import (
    ParamInputError,
    ParamRead,
    ParamReadAll,
    ParamRefused,
    ParamWrite,
)
from tests.link.peer import Peer, SimLink, pym

REAL32 = 9
DOES_NOT_EXIST, OUT_OF_RANGE = 1, 2  # MAV_PARAM_ERROR
TABLE = {f"P{i:02d}": float(i * 1000 - 7000) for i in range(25)}


def q16(x: float) -> float:
    """What a Q16.16 store keeps: the nearest multiple of 2^-16 (as b2fc does)."""
    return float(np.float32(round(float(np.float32(x)) * 65536) / 65536))


class ParamPeer:
    """Streams the table on PARAM_REQUEST_LIST (losing ``lose``), stores sets to the nearest
    2^-16, refuses ``refuse`` (with ``texts`` first, and PARAM_ERROR unless ``silent``)."""

    def __init__(
        self,
        lose: set[int] | None = None,
        refuse: set[str] | None = None,
        texts: tuple[str, ...] = (),
        silent: bool = False,
    ) -> None:
        self.m = pym()
        self.values = dict(TABLE)
        self.lose = set(lose or ())
        self.refuse = set(refuse or ())
        self.texts = texts
        self.silent = silent
        self.reads: list[Any] = []
        self.sets: list[Any] = []

    def value(self, name: str) -> Any:
        names = list(self.values)
        return self.m.MAVLink_param_value_message(
            name.encode(), self.values[name], REAL32, len(names), names.index(name)
        )

    def error(self, name: str, code: int) -> Any:
        return self.m.MAVLink_param_error_message(255, 190, name.encode(), -1, code)

    def __call__(self, msg: Any) -> list[Any]:
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            return [self.value(n) for i, n in enumerate(self.values) if i not in self.lose]
        if t == "PARAM_REQUEST_READ":
            self.reads.append(msg)
            name = list(self.values)[msg.param_index] if msg.param_index >= 0 else msg.param_id
            if name not in self.values:
                return [self.error(name, DOES_NOT_EXIST)]
            return [self.value(name)]
        if t == "PARAM_SET":
            self.sets.append(msg)
            name = msg.param_id
            if name not in self.values:
                return [self.error(name, DOES_NOT_EXIST)]
            if name in self.refuse:
                out = [self.m.MAVLink_statustext_message(3, t.encode(), i, c)
                       for t, i, c in _chunks(self.texts)]  # fmt: skip
                if not self.silent:
                    out.append(self.error(name, OUT_OF_RANGE))
                return [*out, self.value(name)]
            self.values[name] = q16(msg.param_value)
            return [self.value(name)]
        return []


def _chunks(texts: tuple[str, ...]) -> list[tuple[str, int, int]]:
    """STATUSTEXTs as MAVLink 2 sends them: over 50 characters, chunks with one id."""
    out = []
    for k, text in enumerate(texts, start=1):
        if len(text) <= 50:
            out.append((text, 0, 0))
        else:
            out += [(text[i : i + 50], k, i // 50) for i in range(0, len(text), 50)]
    return out


def run(responder: Any, service: Any) -> tuple[Any, SimLink, Peer]:
    peer = Peer()
    peer.on_message = responder
    sim = SimLink(peer)
    return sim.run(service), sim, peer


def test_read_all_rerequests_missing_indices_one_by_one() -> None:
    server = ParamPeer(lose={3, 17, 24})
    params, _, _ = run(server, ParamReadAll())
    assert {n: p.value for n, p in params.items()} == TABLE
    assert list(params) == list(TABLE)  # index order
    assert {p.type for p in params.values()} == {REAL32}
    assert [r.param_index for r in server.reads] == [3, 17, 24]


def test_read_all_retries_the_list_and_gives_up() -> None:
    calls = []

    def deaf(msg: Any) -> list[Any]:
        calls.append(msg.get_type())
        return []

    with pytest.raises(LinkTimeout, match="no parameters"):
        run(deaf, ParamReadAll(first_timeout_s=0.2, retries=3))
    assert calls == ["PARAM_REQUEST_LIST"] * 4


def test_set_sends_real32_and_returns_the_stored_value() -> None:
    server = ParamPeer()
    p, _, _ = run(server, ParamRead("P05"))
    assert p.value == TABLE["P05"] and p.index == 5
    p, _, _ = run(server, ParamWrite("P05", 0.05))
    assert server.sets[0].param_type == REAL32
    assert server.sets[0].param_value == pytest.approx(0.05, abs=1e-8)
    assert p.value == 3277 / 65536  # stored to the nearest step: a confirmation
    p, _, _ = run(server, ParamWrite("P06", -37.0))
    assert p.value == -37.0 and server.values["P06"] == -37.0


def test_refusal_names_the_code_and_the_flight_computers_reason() -> None:
    long = "P07=99 refused: the core says SRV_MIN must not exceed SRV_MAX (1600 > 1500)"
    server = ParamPeer(refuse={"P07"}, texts=("armed", long))
    with pytest.raises(ParamRefused) as exc:
        run(server, ParamWrite("P07", 99.0))
    msg = str(exc.value)
    assert "refused P07 = 99 (VALUE_OUT_OF_RANGE)" in msg
    assert long in msg  # the chunks joined; the text not about P07 left out
    assert "armed" not in msg
    assert server.values["P07"] == TABLE["P07"]


def test_an_echo_of_the_old_value_is_a_refusal() -> None:
    """No PARAM_ERROR (a flash write failed: the XML has no code for it): the echo decides."""
    server = ParamPeer(refuse={"P07"}, texts=("P07 not set: flash write ENOSPC",), silent=True)
    with pytest.raises(ParamRefused, match=r"it kept 0 \(P07 not set: flash write ENOSPC\)"):
        run(server, ParamWrite("P07", 99.0))


def test_unknown_name_fails_at_once_on_param_error() -> None:
    server = ParamPeer()
    with pytest.raises(ParamRefused, match="no parameter 'NOPE'"):
        run(server, ParamRead("NOPE"))
    with pytest.raises(ParamRefused, match="DOES_NOT_EXIST"):
        run(server, ParamWrite("NOPE", 1.0))
    assert len(server.reads) == 1 and len(server.sets) == 1  # no retries


def test_param_error_about_another_name_or_from_another_system_is_ignored() -> None:
    server = ParamPeer()
    m = server.m

    def noisy(msg: Any) -> list[Any]:
        other_name = m.MAVLink_param_error_message(255, 190, b"P09", -1, OUT_OF_RANGE)
        other_gcs = m.MAVLink_param_error_message(254, 190, b"P05", -1, OUT_OF_RANGE)
        return [other_name, other_gcs, *server(msg)]

    p, _, _ = run(noisy, ParamWrite("P05", 2.0))
    assert p.value == 2.0


def test_silence_times_out_after_retries() -> None:
    sent = []

    def deaf(msg: Any) -> list[Any]:
        sent.append(msg.get_type())
        return []

    with pytest.raises(LinkTimeout, match=r"no PARAM_VALUE echo for P01 \(3 retries in silence\)"):
        run(deaf, ParamWrite("P01", 1.0))
    assert sent == ["PARAM_SET"] * 4


def test_a_lossy_live_link_is_retried_beyond_the_silent_retries() -> None:
    """The flight computer is heard (a heartbeat per request) but the first 7 answers are
    lost: not silence, so the read goes on and succeeds, as the FTP client does."""
    server = ParamPeer()
    hb = server.m.MAVLink_heartbeat_message(16, 0, 33, 1, 3, 3)
    asked: list[int] = []

    def lossy(msg: Any) -> list[Any]:
        asked.append(msg.param_index)
        return [hb] if len(asked) <= 7 else server(msg)

    p, _, _ = run(lossy, ParamRead("P05"))
    assert p.value == TABLE["P05"] and len(asked) == 8


def test_a_live_link_that_never_answers_gives_up_after_the_send_limit() -> None:
    m = pym()
    hb = m.MAVLink_heartbeat_message(16, 0, 33, 1, 3, 3)
    sent = []

    def heartbeats_only(msg: Any) -> list[Any]:
        sent.append(msg)
        return [hb]

    with pytest.raises(LinkTimeout, match=r"no answer for parameter 'P05' \(32 sends\)"):
        run(heartbeats_only, ParamRead("P05"))
    assert len(sent) == 32


@pytest.mark.parametrize("name", ["", "PÄRAM", "X" * 17, "A\0B", "TAB\tNAME"])
def test_names_that_cannot_be_a_param_id_are_refused_before_sending(name: str) -> None:
    with pytest.raises(ParamInputError, match=r"not 1\.\.16 printable ASCII"):
        ParamRead(name)
    with pytest.raises(ParamInputError):
        ParamWrite(name, 1.0)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_values_are_refused_before_sending(value: float) -> None:
    with pytest.raises(ParamInputError, match="finite"):
        ParamWrite("P01", value)
