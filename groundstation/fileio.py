"""Writing the ground station's outputs: atomically, with the user's umask, never over what
the user did not ask to replace.

Every file the ground station writes goes through :func:`write_atomic` (or, for a file
written by a library that wants a path, :func:`atomic_path`; for a directory of files,
:func:`atomic_directory`): the bytes go to a temporary beside the target, are flushed to
disk, and are renamed over the target only when whole, so a crash or an error leaves the old
file or nothing, never half of one. Temporaries are created with mode 0666 (0777 for
directories) so the kernel applies the user's umask, as ``open()`` would.

The output policy (:func:`check_output` for a file, :func:`check_output_directory` for a
directory of files): an existing output is refused unless the user passed ``--force``; a
command's input is never an output, force or not; a directory is replaced, even with
``--force``, only when everything in it is what the command itself writes there.

The user's files are read with :func:`read_input`: only regular files (a FIFO would hang,
``/dev/zero`` never ends), within a size limit checked before a byte is read, every failure an
:class:`~groundstation.errors.InputError` naming the file. :func:`shown` is a path as text
that any terminal prints (a name that is not UTF-8 has surrogates a strict stdout refuses).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import stat
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from groundstation.errors import InputError, OutputError


def shown(path: str | Path) -> str:
    """``path`` as printable text: the bytes of a name that are not UTF-8 as ``\\xNN``."""
    return os.fsencode(path).decode("utf-8", "backslashreplace")


_KINDS = {
    stat.S_IFDIR: "a directory",
    stat.S_IFIFO: "a FIFO",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFSOCK: "a socket",
}


def read_input(
    path: str | Path,
    *,
    what: str = "file",
    max_bytes: int | None = None,
    limit: str = "the limit",
) -> bytes:
    """The bytes of the user's file ``path``.

    Refused with :class:`InputError` naming ``what`` and the file when it does not exist, is
    not a regular file (checked on the open descriptor, which a FIFO does not block), holds
    more than ``max_bytes`` (checked before reading, and again while reading a file that
    grows), or cannot be read."""
    p = Path(path)
    name = f"{what} {shown(p)}"
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise InputError(f"{name} does not exist") from None
    except OSError as exc:
        raise InputError(f"cannot read {name}: {exc.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = _KINDS.get(stat.S_IFMT(st.st_mode), "not a file")
            raise InputError(f"{name} is {kind}, not a regular file")
        too_big = f"larger than {limit} ({max_bytes} bytes)"
        if max_bytes is not None and st.st_size > max_bytes:
            raise InputError(f"{name} is {st.st_size} bytes, {too_big}")
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(-1 if max_bytes is None else max_bytes + 1)
    except OSError as exc:
        raise InputError(f"cannot read {name}: {exc.strerror}") from None
    finally:
        os.close(fd)
    if max_bytes is not None and len(data) > max_bytes:
        raise InputError(f"{name} grew while being read, {too_big}")
    return data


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
    with atomic_path(path, mode=mode) as tmp:
        tmp.write_bytes(data.encode() if isinstance(data, str) else data)
    return Path(path)


@contextlib.contextmanager
def atomic_path(path: str | Path, *, mode: int = 0o666) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that wants a file name (matplotlib,
    pyarrow, scipy); flushed to disk and renamed over ``path`` when the block ends without
    an error, removed when it raises. ``mode`` is filtered by the umask."""
    target = Path(path)
    tmp = _temp_name(target)
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode))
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
    """Refuse to write the file ``path`` over one of ``inputs`` (always), over a directory
    (always), over an existing file (unless ``force``), or into a directory that does not
    exist. Returns the path.
    """
    target = Path(path)
    name = f"{what} {shown(target)}"
    for src in inputs:
        if _same_file(target, Path(src)):
            raise OutputError(f"{name} is the input {shown(src)}; choose another name")
    if target.is_dir():
        raise OutputError(f"{name} is a directory; name a file")
    if (target.exists() or target.is_symlink()) and not force:
        raise OutputError(f"{name} exists as a file; pass --force to replace it")
    _check_parent(target, name)
    return target


def check_output_directory(
    path: str | Path,
    *,
    force: bool,
    ours: Callable[[Path], bool],
    inputs: Iterable[str | Path] = (),
    what: str = "output directory",
) -> Path:
    """Refuse to write the directory ``path`` over or around one of ``inputs`` (always), over
    a file (always), over an existing directory (unless ``force``), over one holding anything
    for which ``ours(entry)`` is false (always: the command did not write it), over the
    current directory or one containing it, or into a directory that does not exist.

    Returns the absolute path (so ``.`` or ``a/..`` have a name to put a temporary beside).
    """
    target = Path(os.path.abspath(path))
    name = f"{what} {shown(path)}"
    for src in inputs:
        s = Path(os.path.abspath(src))
        if _same_file(target, s) or target in s.parents:
            raise OutputError(f"{name} holds the input {shown(src)}; choose another name")
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise OutputError(f"{name} exists and is not a directory; name a new directory")
    if target.exists():
        if not force:
            raise OutputError(f"{name} exists; pass --force to replace it")
        cwd = Path.cwd()
        if target == cwd or target in cwd.parents:
            raise OutputError(f"{name} is or holds the current directory; name a new directory")
        foreign = sorted(e.name for e in target.iterdir() if not ours(e))
        if foreign:
            listed = ", ".join(shown(n) for n in foreign[:3]) + (", ..." if foreign[3:] else "")
            raise OutputError(
                f"{name} holds {listed}, which this command did not write; name another directory"
            )
    _check_parent(target, name)
    return target


def _check_parent(target: Path, name: str) -> None:
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{name}: directory {shown(parent)} does not exist")
