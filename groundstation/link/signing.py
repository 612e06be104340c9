"""MAVLink 2 signing keys: from a passphrase, kept in a 0600 key file, sent by SETUP_SIGNING.

* The key is SHA-256 of the passphrase's UTF-8 bytes, as QGroundControl derives it, so
  the same passphrase typed into QGroundControl gives the same key.
* The key file holds the key as 64 hex digits and a newline. It is created with mode 0600
  from the first byte (``os.open(..., 0o600)`` on a temporary name, then renamed into
  place), and refused when group or others can read it.
* SETUP_SIGNING carries the key in clear: send it only over a link you trust (the USB
  cable on the bench), never over a radio.

Nothing here logs or prints a key or a passphrase; exceptions name the file only.
"""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
from pathlib import Path

from groundstation.errors import B2Error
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)  # mode 0600
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, key.hex().encode("ascii") + b"\n")
        os.fsync(fd)
    except OSError:
        os.close(fd)
        os.unlink(tmp)
        raise
    os.close(fd)
    os.replace(tmp, path)
    return path


def read_key_file(path: str | Path) -> bytes:
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise SigningKeyError(
            f"signing key file {path} does not exist: create it with 'b2gs signing setup'"
        ) from None
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningKeyError(
            f"signing key file {path} is readable by others (mode {stat.S_IMODE(st.st_mode):o}): "
            f"run chmod 600 {path}"
        )
    text = path.read_text(encoding="ascii", errors="replace").strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise SigningKeyError(f"signing key file {path} does not hold 64 hex digits") from None
    if len(key) != KEY_LEN:
        raise SigningKeyError(f"signing key file {path} does not hold 64 hex digits")
    return key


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
