"""Writing the ground station's outputs: atomically, with the user's umask, never over what
the user did not ask to replace.

Every file the ground station writes goes through :func:`write_atomic` (or, for a file
written by a library that wants a path, :func:`atomic_path`; for a directory of files,
:func:`atomic_directory`): the bytes go to a temporary beside the target, are flushed to
disk, and are renamed over the target only when whole, so a crash or an error leaves the old
file or nothing, never half of one. Temporaries are created with mode 0666 (0777 for
directories) so the kernel applies the user's umask, as ``open()`` would.

The output policy (:func:`check_output`): an existing output is refused unless the user
passed ``--force``; a command's input is never an output, force or not.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path

from groundstation.errors import OutputError


def _temp_name(target: Path) -> Path:
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def _fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: str | Path, data: bytes | str, *, mode: int = 0o666) -> Path:
    """Write ``data`` to ``path`` atomically (see the module docstring); returns the path.

    ``mode`` is filtered by the umask (0o600 for a secret, whatever the umask)."""
    target = Path(path)
    raw = data.encode() if isinstance(data, str) else data
    tmp = _temp_name(target)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(target.parent)
    return target


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that wants a file name (matplotlib,
    pyarrow, scipy); renamed over ``path`` when the block ends without an error."""
    target = Path(path)
    tmp = _temp_name(target)
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))  # umask applies
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(target.parent)


@contextlib.contextmanager
def atomic_directory(path: str | Path, *, replace: bool = False) -> Iterator[Path]:
    """A temporary directory beside ``path``, moved to ``path`` when the block succeeds.

    With ``replace``, an existing ``path`` (a directory this program made earlier, say) is
    swapped out and removed only after the new one is in place."""
    target = Path(path)
    tmp = _temp_name(target)
    os.mkdir(tmp, 0o777)  # umask applies
    try:
        yield tmp
        if replace and target.exists():
            old = _temp_name(target)
            os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old) if old.is_dir() else old.unlink()
        else:
            os.rename(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _fsync_dir(target.parent)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.samefile(b)
    except OSError:  # either does not exist (or cannot be reached): not the same file
        return False


def check_output(
    path: str | Path,
    *,
    force: bool,
    inputs: Iterable[str | Path] = (),
    what: str = "output",
) -> Path:
    """Refuse to write ``path`` over one of ``inputs`` (always), over an existing file or
    directory (unless ``force``), or into a directory that does not exist. Returns the path.
    """
    target = Path(path)
    for src in inputs:
        if _same_file(target, Path(src)):
            raise OutputError(f"{what} {target} is the input {src}; choose another name")
    if target.exists() or target.is_symlink():
        if not force:
            kind = "directory" if target.is_dir() else "file"
            raise OutputError(f"{what} {target} exists ({kind}); pass --force to replace it")
        if target.is_dir() and not target.is_symlink():
            raise OutputError(f"{what} {target} is a directory; name a file")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{what} {target}: directory {parent} does not exist")
    return target
