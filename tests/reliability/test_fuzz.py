"""Fuzzing the flight computer's parser, FTP server and parameter handler (fast slices of
``python -m bench.reliability fuzz``; the long campaigns and their figures are in
docs/reliability.md). Seeded: the same seed feeds the same bytes."""

from __future__ import annotations

import struct
from typing import Any

import pytest

from bench.reliability import wire
from bench.reliability.fuzz import inprocess, reference
from bench.reliability.fuzzgen import EFFECT_EVERY, SHARES, FuzzStream
from bench.reliability.oracle import DOC_PARAMS, DOC_SCALE
from bench.reliability.ptyfuzz import over_pty
from firmware_emulator.services.params import PARAMS
from protocols import b2r


def test_frames_built_here_are_the_frames_pymavlink_packs() -> None:
    """The campaign's own packer (spec layouts, fastcrc, CRC_EXTRA) against pymavlink."""
    m = wire.mav()
    mav = m.MAVLink(None, srcSystem=255, srcComponent=190)
    for name, (msgid, st) in wire.LAYOUTS.items():
        assert st.size == wire.payload_len(msgid), name
    ours = wire.frame_v2(*wire.param_set(b"TRIG_COUNT", wire.float_bits(1.5)), seq=0)
    theirs = bytes(m.MAVLink_param_set_message(1, 1, b"TRIG_COUNT", 1.5, 9).pack(mav))
    assert ours == theirs
    mav.seq = 7
    cmd = m.MAVLink_command_long_message(1, 1, 45301, 3, 1, 2, 3, 4, 5, 6, 7)
    ours = wire.frame_v2(*wire.command_long(45301, 1, 2, 3, 4, 5, 6, 7, confirmation=3), seq=7)
    assert ours == bytes(cmd.pack(mav))
    key, ts = bytes(range(32)), 123_456_789
    signed = wire.sign(*wire.param_read(3), key, ts, link_id=2, seq=9)
    mav2 = m.MAVLink(None, 1, 1)
    mav2.signing.secret_key = key
    mav2.signing.timestamp = ts - 1
    decoded = mav2.decode(bytearray(signed))
    assert decoded.get_signed() and decoded.param_index == 3


def test_doc_ranges_written_out_for_the_oracle_are_the_firmwares() -> None:
    assert {p.name: (p.minimum, p.maximum, p.default) for p in PARAMS} == {
        k: v[:3] for k, v in DOC_PARAMS.items()
    }
    assert {p.name: p.encoding.scale for p in PARAMS} == DOC_SCALE


def test_same_seed_same_bytes() -> None:
    a, b = FuzzStream(5).chunk(300), FuzzStream(5).chunk(300)
    assert a.data == b.data and len(a.data) > 20_000
    assert FuzzStream(6).chunk(300).data != a.data


def _check_common(r: dict[str, Any]) -> None:
    assert r["crashes"] == 0, r["crash"]
    assert r["guard_failed"] == {}, r["guard_tracebacks"]  # no handler raised unexpectedly
    assert r["probes_unanswered"] == 0  # every chunk's closing request was answered
    assert r["max_heartbeat_gap_s"] <= 1.5  # 1 Hz heartbeat kept coming (board time)
    assert r["uart_overruns"] == 0
    assert r["reference_unchanged"]
    assert r["params_ram_match_oracle"] and r["params_flash_match_oracle"]
    assert r["params_link_match_oracle"]
    # memory: the firmware keeps no per-frame state (after the dialect load, RSS is flat)
    assert r["rss_growth_after_warmup_kib"] < 2048


def test_every_kind_is_its_exact_share_of_the_stream_whatever_the_seed() -> None:
    """Kinds come from a deck, not a weighted draw: seed 11 once sent no write past the
    budget, and the test had to move to another seed."""
    for seed in (11, 12, 99):
        kinds = FuzzStream(seed).chunk(1000).kinds
        assert {k: kinds[k] for k in SHARES} == {k: 10 * n for k, n in SHARES.items()}
        assert kinds["effect"] == 1000 // EFFECT_EVERY


def test_inprocess_fuzz_changes_only_what_valid_requests_change() -> None:
    r = inprocess(25_000, seed=11)
    _check_common(r)
    p, kinds = r["parser"], r["kinds"]
    assert r["params_changed_by_deliberate_sets"] >= 3  # the oracle did follow real changes
    # every kind of hostility reached its handler and was refused there
    assert p["bad_crc"] > 1000 and p["mavlink1"] > 300 and p["unknown_id"] > 300
    assert p["bad_incompat"] > 1000
    assert r["wrong_target_ignored"] > 300
    sv = r["services"]
    # each scenario refused (a few traversals lost to the garbage or mutation just before
    # them; a write past the budget needs a session, which another sender's open one may
    # hold: one session at a time, per sender)
    assert kinds["ftp_traversal"] == 500 and kinds["ftp_budget"] == 250  # 2 and 1 in 100
    assert sv["ftp_traversal_refused"] >= 0.9 * kinds["ftp_traversal"]
    assert sv["ftp_budget_refused"] >= 0.75 * kinds["ftp_budget"]
    assert sv["ftp_resends"] > 100  # repeated requests answered from the cache
    assert sv["param_refused"] > 1000 and sv["reference_refusals"] > 50
    assert sv["reference_activations"] >= 1  # a restage went through: the same table
    assert r["boots"] > 5  # reboots in the stream: everything reloaded from flash
    naks = {k for k in r["ftp_replies"] if k.startswith("NAK:")}
    assert {"NAK:3", "NAK:4", "NAK:7", "NAK:9", "NAK:10"} <= naks
    assert r["command_ack_results"]["3"] > 500 + kinds["command_int"]  # UNSUPPORTED
    assert r["guard_refused"]["SETUP_SIGNING"] >= kinds["setup_signing"] // 2


def test_inprocess_fuzz_with_signing_refuses_and_counts_every_unauthenticated_frame() -> None:
    r = inprocess(20_000, seed=12, signing=True)
    _check_common(r)
    p = r["parser"]
    refused = p["bad_signature"] + p["unsigned_refused"] + p["replayed"]
    assert refused == r["expected_refused_signing"] > 10_000  # each one, exactly
    assert p["replayed"] == r["replays_sent"] > 200
    assert p["bad_signature"] > 500
    assert r["signing_key_unchanged"] and r["status_signing"] == 1
    assert r["status_rx_bad_signature"] == min(refused, 0xFFFF)
    # nothing unauthenticated reached a service: no FTP request but the signed restages'
    # (all answered ACK), no refused parameter
    sv = r["services"]
    assert sv["ftp_naks"] == 0 and sv["param_refused"] == 0
    assert sv["ftp_requests"] == sv["ftp_acks"] > 0 and r["kinds"]["restage"] > 0
    assert r["params_changed_by_deliberate_sets"] >= 3  # signed sets went through


@pytest.mark.parametrize("signing", [False, True])
def test_inprocess_fuzz_of_both_links_with_flash_faults_keeps_reference_and_parameters(
    signing: bool,
) -> None:
    """Faults injected into the flash (ENOSPC, EIO, ENOTDIR) on every operation and path
    while both links are fuzzed: nothing unexpected raised, the reference whole, the
    parameters what the valid requests made them, the key kept."""
    r = inprocess(
        12_000, seed=13 + signing, signing=signing, hil=True, flash_faults="any", chunk=50
    )
    _check_common(r)
    kinds = r["kinds"]
    # every jump ahead that arrived whole refused (garbage before one may swallow it)
    assert r["hil_pairs_refused"] >= 0.9 * kinds["time_jump"] > 250
    # signed, the unsigned FTP never reaches the flash: faults fire on restages and saves
    assert r["flash_faults_armed"] >= 100 and r["flash_faults_fired"] >= (1 if signing else 5)
    fired = " ".join(r["flash_faults_fired_on"])
    assert "/ref/active.b2r" in fired  # the activation's write refused: the table stayed
    if signing:
        assert r["signing_key_unchanged"]


def test_a_parameter_set_the_flash_refuses_changes_nothing_under_fuzz() -> None:
    r = inprocess(12_000, seed=15, flash_faults="params")
    assert r["params_refused_by_flash"] >= 5 and r["oracle_fault_mismatch"] == 0
    # each refused by the parameter service itself, counted there (not by the guard)
    assert r["services"]["param_flash_failures"] == r["params_refused_by_flash"]
    _check_common(r)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signing", "baud", "frames"), [(False, 115200, 700), (True, 921600, 3000)]
)
def test_real_b2fc_over_its_pty_survives_the_fuzz(signing: bool, baud: int, frames: int) -> None:
    r = over_pty(frames, seed=21 + signing, signing=signing, baud=baud)
    assert r["crashes"] == 0 and r["exit_code"] == 0, r["stderr"]
    assert r["hangs"] == 0 and r["frames"] == frames
    assert 0 < r["max_heartbeat_gap_s"] <= 1.6  # host time, while fuzzed
    assert r["rss_kib_end"] - r["rss_kib_after_warmup"] < 4096
    assert r["reference_unchanged"] and r["params_flash_match_oracle"]
    assert r["params_link_match_oracle"]
    st = r["status"]
    assert st["ref_id"] == b2r.identity(reference()) and st["uart_overruns"] == 0
    if signing:
        assert st["signing"] == 1 and st["rx_bad_signature"] == r["expected_refused_signing"]
    else:
        assert st["rx_bad_crc"] > 20


def test_probe_is_a_frame_the_flight_computer_answers_unsupported() -> None:
    data, cmd = FuzzStream(1).probe()
    frame = data.lstrip(b"\0")
    assert frame[0] == 0xFD and frame[7] == 76  # COMMAND_LONG
    assert struct.unpack_from("<H", frame, 10 + 28)[0] == cmd
