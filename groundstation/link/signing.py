"""MAVLink 2 signing keys: from a passphrase, kept in a 0600 key file, sent by SETUP_SIGNING.

* The key is SHA-256 of the passphrase's UTF-8 bytes, as QGroundControl derives it, so
  the same passphrase typed into QGroundControl gives the same key.
* The key file holds the key as 64 hex digits and a newline. It is created with mode 0600
  from the first byte (:func:`groundstation.fileio.write_atomic`: a temporary name, then a
  rename), and refused when group or others can read it.
* A key change goes through a *pending* key file beside it (:class:`KeyFile`): the new key
  is written to ``F.pending`` before the flight computer is told, and replaces ``F`` only
  after a signed round trip with it (SETUP_SIGNING has no ACK). Until then ``F`` holds the
  key the flight computer had, so neither a refusal nor a crash mid-change locks the
  operator out: whichever of the two keys the flight computer answers to is the one kept.
* SETUP_SIGNING carries the key in clear: send it only over a link you trust (the USB
  cable on the bench), never over a radio.

Nothing here logs or prints a key or a passphrase; exceptions name the file only.
"""

from __future__ import annotations

import hashlib
import os
import stat
from pathlib import Path

from groundstation.errors import B2Error, OutputError
from groundstation.fileio import shown, write_atomic
from groundstation.link.codec import FC_COMPID, FC_SYSID, signing_timestamp_now
from groundstation.link.messages import SetupSigning

KEY_LEN = 32


class SigningKeyError(B2Error, ValueError):
    """A key file or passphrase cannot be used."""


def key_from_passphrase(passphrase: str) -> bytes:
    if not passphrase:
        raise SigningKeyError("the signing passphrase is empty")
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def key_from_env(var: str) -> bytes:
    """The key from a passphrase in environment variable ``var`` (never from argv)."""
    value = os.environ.get(var)
    if value is None:
        raise SigningKeyError(
            f"environment variable {var} is not set (it should hold the passphrase)"
        )
    return key_from_passphrase(value)


def write_key_file(path: str | Path, key: bytes) -> Path:
    """Write ``key`` to ``path`` atomically, mode 0600 from creation; returns the path."""
    if len(key) != KEY_LEN:
        raise SigningKeyError(f"a signing key is {KEY_LEN} bytes")
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_atomic(path, key.hex() + "\n", mode=0o600)
    except OSError as exc:
        raise OutputError(f"cannot write signing key file {shown(path)}: {exc.strerror}") from None


def read_key_file(path: str | Path) -> bytes:
    path = Path(path)
    name = f"signing key file {shown(path)}"
    try:
        st = path.stat()
    except FileNotFoundError:
        raise SigningKeyError(
            f"{name} does not exist: create it with 'b2gs signing setup'"
        ) from None
    except OSError as exc:
        raise SigningKeyError(f"cannot read {name}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise SigningKeyError(f"{name} is not a regular file")
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningKeyError(
            f"{name} is readable by others (mode {stat.S_IMODE(st.st_mode):o}): "
            f"run chmod 600 {shown(path)}"
        )
    try:
        text = path.read_bytes()[: 2 * KEY_LEN + 2].decode("ascii", errors="replace").strip()
    except OSError as exc:
        raise SigningKeyError(f"cannot read {name}: {exc.strerror}") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise SigningKeyError(f"{name} does not hold 64 hex digits") from None
    if len(key) != KEY_LEN:
        raise SigningKeyError(f"{name} does not hold 64 hex digits")
    return key


class KeyFile:
    """A key file ``path`` and its pending sibling ``path.pending`` (the module docstring).

    ``stage(new)`` writes the pending file; ``commit()`` renames it over the key file;
    ``discard()`` removes it. A crash leaves at most the two files, each whole."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.pending_path = self.path.with_name(self.path.name + ".pending")

    def exists(self) -> bool:
        return self.path.exists()

    def read(self) -> bytes:
        return read_key_file(self.path)

    def pending(self) -> bytes | None:
        """The key of an unfinished change, or None."""
        if not (self.pending_path.exists() or self.pending_path.is_symlink()):
            return None
        return read_key_file(self.pending_path)

    def stage(self, key: bytes) -> None:
        write_key_file(self.pending_path, key)

    def commit(self) -> bytes:
        """The pending key becomes the key file's (rewritten whole, then the pending file
        removed: a crash in between leaves both holding the new key); returns it."""
        key = read_key_file(self.pending_path)
        write_key_file(self.path, key)
        self.discard()
        return key

    def discard(self) -> None:
        self.pending_path.unlink(missing_ok=True)


def setup_signing_message(
    key: bytes,
    time_us: int,
    *,
    target: tuple[int, int] = (FC_SYSID, FC_COMPID),
) -> SetupSigning:
    """SETUP_SIGNING for the flight computer with an initial timestamp of ``time_us``."""
    if len(key) != KEY_LEN:
        raise SigningKeyError(f"a signing key is {KEY_LEN} bytes")
    return SetupSigning(target[0], target[1], key, signing_timestamp_now(time_us))
