"""Signing keys: passphrase derivation, the 0600 key file, SETUP_SIGNING, and key changes
(issue 14 item 7) against a real ``b2fc`` over ptys."""

from __future__ import annotations

import hashlib
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.errors import OutputError
from groundstation.link.codec import SIGNING_EPOCH_S
from groundstation.link.signing import (
    KeyFile,
    SigningKeyError,
    key_from_env,
    key_from_passphrase,
    read_key_file,
    setup_signing_message,
    write_key_file,
)
from tests.link.relay import B2fc, Relay


def test_key_is_sha256_of_the_passphrase_as_qgroundcontrol_derives_it() -> None:
    assert key_from_passphrase("bat") == hashlib.sha256(b"bat").digest()
    with pytest.raises(SigningKeyError, match="empty"):
        key_from_passphrase("")


def test_key_from_env_names_the_variable_not_the_value(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("B2_PASS", "s3cret")
    assert key_from_env("B2_PASS") == hashlib.sha256(b"s3cret").digest()
    monkeypatch.delenv("B2_PASS")
    with pytest.raises(SigningKeyError, match="B2_PASS"):
        key_from_env("B2_PASS")


def test_key_file_is_0600_from_creation_and_replaced_atomically(tmp_path: Path) -> None:
    old_umask = os.umask(0)  # even a permissive umask gives 0600
    try:
        path = write_key_file(tmp_path / "k" / "b2.key", bytes(range(32)))
    finally:
        os.umask(old_umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert path.read_text() == bytes(range(32)).hex() + "\n"
    assert read_key_file(path) == bytes(range(32))
    write_key_file(path, b"\x01" * 32)
    assert read_key_file(path) == b"\x01" * 32
    assert sorted(p.name for p in path.parent.iterdir()) == ["b2.key"]  # no temp left


def test_key_file_refusals(tmp_path: Path) -> None:
    path = write_key_file(tmp_path / "b2.key", b"\x02" * 32)
    path.chmod(0o644)
    with pytest.raises(SigningKeyError, match=r"readable by others .* chmod 600"):
        read_key_file(path)
    path.chmod(0o600)
    path.write_text("zz\n")
    with pytest.raises(SigningKeyError, match="64 hex digits"):
        read_key_file(path)
    with pytest.raises(SigningKeyError, match="does not exist"):
        read_key_file(tmp_path / "missing.key")
    with pytest.raises(SigningKeyError, match="32 bytes"):
        write_key_file(tmp_path / "short.key", b"x")


def test_setup_signing_message_targets_the_fc_with_a_fresh_timestamp() -> None:
    t_us = 1_700_000_000_000_000
    msg = setup_signing_message(b"\x03" * 32, t_us)
    assert (msg.target_system, msg.target_component) == (1, 1)
    assert msg.initial_timestamp == t_us // 10 - SIGNING_EPOCH_S * 100_000
    assert "x03" not in repr(msg)


# ---- key changes through the pending file ------------------------------------------------


def test_key_file_change_goes_through_the_pending_file(tmp_path: Path) -> None:
    keys = KeyFile(tmp_path / "b2.key")
    assert keys.pending() is None and not keys.exists()
    write_key_file(keys.path, b"\x01" * 32)
    keys.stage(b"\x02" * 32)
    assert keys.read() == b"\x01" * 32 and keys.pending() == b"\x02" * 32  # old key still there
    assert stat.S_IMODE(keys.pending_path.stat().st_mode) == 0o600
    assert keys.commit() == b"\x02" * 32
    assert keys.read() == b"\x02" * 32 and keys.pending() is None
    keys.stage(b"\x03" * 32)
    keys.discard()
    assert keys.read() == b"\x02" * 32 and sorted(p.name for p in tmp_path.iterdir()) == ["b2.key"]


def test_key_file_errors_name_the_file_and_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SigningKeyError, match="is not a regular file"):
        read_key_file(tmp_path)
    with pytest.raises(OutputError, match="cannot write signing key file"):
        write_key_file(Path("/proc/b2.key"), b"\x01" * 32)
    code = main(["signing", "rotate", "--key-file", str(tmp_path / "none.key"), "--port", "x"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "none.key does not exist" in err


# ---- against a real b2fc -----------------------------------------------------------------


@pytest.fixture
def fc(tmp_path: Path) -> Iterator[tuple[list[str], B2fc]]:
    with Relay() as relay, B2fc(relay.fc.slave_path, tmp_path / "flash") as proc:
        yield ["--port", relay.ground.slave_path, "--timeout", "15"], proc


def b2gs(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def flash_key(proc: B2fc) -> bytes:
    """The key the flight computer keeps in its flash (/signing.bin: 32-byte key first)."""
    return (proc.flash / "signing.bin").read_bytes()[:32]


def answers(capsys: pytest.CaptureFixture[str], port: list[str], key_file: Path) -> bool:
    """Does the flight computer answer a command signed with the key in ``key_file``?"""
    code, _, err = b2gs(capsys, "disarm", *port, "--timeout", "3", "--key-file", str(key_file))
    assert code == 0 or "no MAVLink heartbeat" in err, err
    return code == 0


@pytest.mark.slow
def test_rotate_changes_the_key_of_a_flight_computer_that_has_one(
    fc: tuple[list[str], B2fc], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    port, proc = fc
    key_file = tmp_path / "b2.key"
    assert b2gs(capsys, "signing", "setup", "--key-file", str(key_file), *port)[0] == 0
    first = read_key_file(key_file)
    assert flash_key(proc) == first
    old_copy = write_key_file(tmp_path / "old.key", first)
    code, out, err = b2gs(capsys, "signing", "rotate", "--key-file", str(key_file), *port)
    assert code == 0, err
    assert "signing key changed" in out and first.hex() not in out + err
    second = read_key_file(key_file)
    assert second != first and flash_key(proc) == second
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b2.key", "flash", "old.key"]
    assert answers(capsys, port, key_file) and not answers(capsys, port, old_copy)
    # to a passphrase's key, with the key file's key signing the change
    os.environ["B2_TEST_NEW_PASSPHRASE"] = "rotated bat"
    try:
        code, _, err = b2gs(capsys, "signing", "rotate", "--key-file", str(key_file),
                            "--passphrase-env", "B2_TEST_NEW_PASSPHRASE", *port)  # fmt: skip
    finally:
        del os.environ["B2_TEST_NEW_PASSPHRASE"]
    assert code == 0, err
    assert read_key_file(key_file) == key_from_passphrase("rotated bat") == flash_key(proc)


@pytest.mark.slow
def test_a_second_setup_that_fails_leaves_the_operator_a_working_key(
    fc: tuple[list[str], B2fc], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    port, proc = fc
    key_file = tmp_path / "b2.key"
    monkeypatch.setenv("B2_A", "first passphrase")
    monkeypatch.setenv("B2_B", "second passphrase")
    setup = ["signing", "setup", "--key-file", str(key_file), *port]
    assert b2gs(capsys, *setup, "--passphrase-env", "B2_A")[0] == 0
    a = key_from_passphrase("first passphrase")
    assert read_key_file(key_file) == a == flash_key(proc)
    code, _, err = b2gs(capsys, *setup, "--passphrase-env", "B2_B")
    assert code == 1 and err.count("\n") == 1 and "holds another key" in err
    # forced: the unsigned SETUP_SIGNING is refused by a flight computer that signs
    code, _, err = b2gs(capsys, *setup, "--passphrase-env", "B2_B", "--force")
    assert code == 1 and err.count("\n") == 1, err
    assert "it refused the new key and keeps the key in" in err and "signing rotate" in err
    assert read_key_file(key_file) == a == flash_key(proc)
    assert not KeyFile(key_file).pending_path.exists()
    assert answers(capsys, port, key_file)  # not locked out


@pytest.mark.slow
def test_a_key_change_interrupted_after_the_flight_computer_took_it_is_finished(
    fc: tuple[list[str], B2fc], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    port, proc = fc
    key_file = tmp_path / "b2.key"
    assert b2gs(capsys, "signing", "setup", "--key-file", str(key_file), *port)[0] == 0
    old = read_key_file(key_file)

    def crash(self: KeyFile) -> bytes:
        raise KeyboardInterrupt  # the operator's Ctrl-C (or a crash) at the worst moment

    with monkeypatch.context() as m:
        m.setattr(KeyFile, "commit", crash)
        code, _, err = b2gs(capsys, "signing", "rotate", "--key-file", str(key_file), *port)
    assert code == 130 and "interrupted" in err
    new = KeyFile(key_file).pending()
    assert new is not None and new != old and flash_key(proc) == new  # the FC took it
    assert read_key_file(key_file) == old
    code, _, err = b2gs(capsys, "disarm", *port, "--timeout", "3", "--key-file", str(key_file))
    assert code == 1 and "a key change was interrupted" in err and "rotate" in err
    code, out, err = b2gs(capsys, "signing", "rotate", "--key-file", str(key_file), *port)
    assert code == 0, err
    assert "finished an interrupted key change" in out
    assert read_key_file(key_file) == new == flash_key(proc)  # no second change
    assert not KeyFile(key_file).pending_path.exists()
    assert answers(capsys, port, key_file)


@pytest.mark.slow
def test_a_key_change_interrupted_before_it_was_sent_is_undone(
    fc: tuple[list[str], B2fc], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    port, proc = fc
    key_file = tmp_path / "b2.key"
    assert b2gs(capsys, "signing", "setup", "--key-file", str(key_file), *port)[0] == 0
    old = read_key_file(key_file)
    KeyFile(key_file).stage(b"\x07" * 32)  # written, then the process died
    code, out, err = b2gs(capsys, "signing", "rotate", "--key-file", str(key_file), *port)
    assert code == 0, err
    assert "never took" in out and "signing key changed" in out
    now = read_key_file(key_file)
    assert now not in (old, b"\x07" * 32) and flash_key(proc) == now
    assert not KeyFile(key_file).pending_path.exists()
