"""Signing keys: passphrase derivation, the 0600 key file, SETUP_SIGNING."""

from __future__ import annotations

import hashlib
import os
import stat
from pathlib import Path

import pytest

from groundstation.link.codec import SIGNING_EPOCH_S
from groundstation.link.signing import (
    SigningKeyError,
    key_from_env,
    key_from_passphrase,
    read_key_file,
    setup_signing_message,
    write_key_file,
)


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
