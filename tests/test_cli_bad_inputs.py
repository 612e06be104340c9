"""Every ``b2gs`` command ends a bad input with one line naming the cause and a non-zero exit.

The commands are read from the parser itself (:func:`commands`): a new command without a
case in :data:`CASES` fails :func:`test_every_command_has_a_bad_input_case`. The cases need
no flight computer: each is refused before a port is opened or a plan is solved (the
commands that talk to one get a port that does not exist, the link's own bad input).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from groundstation.cli import flight, main
from groundstation.cli.main import build_parser
from groundstation.errors import InputError
from tests.telemetry.synth import make_log

NO_PORT = ["--port", "/dev/b2-no-such-port"]


def commands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> Iterator[str]:
    """Every leaf command of ``parser`` as ``"plan launch"``, ``"upload"``, ..."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield " ".join(prefix)
        return
    for name, child in subs[0].choices.items():
        yield from commands(child, (*prefix, name))


#: A bad input per command: (command, argv after it built in a scratch directory, message).
Case = tuple[str, Callable[[Path], list[str]], str]


def _file(tmp: Path, name: str, data: bytes) -> str:
    (tmp / name).write_bytes(data)
    return str(tmp / name)


def _fifo(tmp: Path) -> str:
    os.mkfifo(tmp / "pipe.b2r")
    return str(tmp / "pipe.b2r")


def _log(tmp: Path) -> str:
    make_log(tmp / "f.tlog", 3)
    return str(tmp / "f.tlog")


def _dir(tmp: Path) -> str:
    (tmp / "d").mkdir()
    return str(tmp / "d")


def _foreign_dir(tmp: Path) -> str:
    (tmp / "d").mkdir()
    (tmp / "d" / "notes.txt").write_text("mine")
    return str(tmp / "d")


CASES: list[Case] = [
    ("dialect", lambda t: ["install", "--dest", _file(t, "f", b"x")], "is a file; name a dir"),
    ("plan launch", lambda t: ["--out", str(t / "plan.txt")], "must end in .b2r"),
    ("plan turn", lambda t: ["--out", str(t / "plan.txt")], "must end in .b2r"),
    ("fit-thrust", lambda t: [_file(t, "cell.csv", bytes(range(256)))], "is not UTF-8"),
    ("fit-thrust", lambda t: [_file(t, "cell.csv", b"time_s\0fx")], "holds NUL bytes"),
    ("upload", lambda t: [_fifo(t), *NO_PORT], "is a FIFO, not a regular file"),
    ("upload", lambda t: ["/dev/zero", *NO_PORT], "is a character device"),
    ("upload", lambda t: [str(t), *NO_PORT], "is a directory, not a regular file"),
    ("upload", lambda t: [_file(t, "x.b2r", b"B2RF"), *NO_PORT], "is not a valid .b2r"),
    ("ref ls", lambda t: NO_PORT, "b2-no-such-port does not exist"),
    ("ref rm", lambda t: ["stray.bin", *NO_PORT], "b2-no-such-port does not exist"),
    ("ref get", lambda t: ["a.b2r", "--out", _file(t, "x.b2r", b"mine"), *NO_PORT], "--force"),
    ("ref get", lambda t: ["a.b2r", "--out", str(t / "no" / "a"), *NO_PORT], "does not exist"),
    ("params", lambda t: ["list", *NO_PORT], "b2-no-such-port does not exist"),
    ("arm", lambda t: NO_PORT, "b2-no-such-port does not exist"),
    ("disarm", lambda t: NO_PORT, "b2-no-such-port does not exist"),
    ("disarm", lambda t: [*NO_PORT, "--key-file", str(t)], "is not a regular file"),
    ("fly", lambda t: ["--log", _log(t), *NO_PORT], "exists; choose another name"),
    ("fly", lambda t: ["--log-dir", _log(t), *NO_PORT], "cannot make log directory"),
    ("signing", lambda t: ["setup", "--key-file", str(t), *NO_PORT], "not a regular file"),
    ("signing", lambda t: ["rotate", "--key-file", str(t / "k"), *NO_PORT], "does not exist"),
    ("export", lambda t: [_log(t), "--format", "csv", "--out", _dir(t)], "exists; pass --force"),
    ("export", lambda t: [_log(t), "--format", "parquet", "--out", "."], "holds the input"),
    ("export", lambda t: [_log(t), "--format", "csv", "--out", ".", "--force"], "holds the input"),
    ("export", lambda t: [_file(t, "e.tlog", b""), "--format", "mat", "--out", "x.mat"], "empty"),
    ("export", lambda t: [str(t), "--format", "mat", "--out", "x.mat"], "is a directory"),
    ("export", lambda t: [_file(t, "f", b"B2LG1"), "--format", "mat", "--out", "x.mat"], "header"),
    ("logs list", lambda t: NO_PORT, "b2-no-such-port does not exist"),
    ("logs download", lambda t: ["3", "--out", _file(t, "f", b"x"), *NO_PORT], "is a file"),
    ("logs download", lambda t: ["--out", str(t / "no" / "d"), *NO_PORT], "does not exist"),
    ("fit-model", lambda t: [_file(t, "x.b2r", b"B2RF"), "--out", "o.toml"], "not a B2 flight"),
    ("fit-model", lambda t: [_file(t, "f", b"B2LG"), "--out", "o.txt"], "must end in .toml"),
    ("fit-model", lambda t: [_log(t), "--out", _file(t, "x.b2r", b"")], "pass --force"),
    ("sweep", lambda t: ["--out", str(t / "c"), "--speed", "1:0:1"], "is inverted"),
    ("plot", lambda t: [_log(t), "--out", "fig.jpeg"], "name it with one of .png"),
    ("plot", lambda t: [_log(t), "--out", str(t)], "is a directory; name a file"),
    ("hil", lambda t: ["--ref", str(t / "missing.b2r")], "missing.b2r does not exist"),
    ("hil", lambda t: ["--ref", str(t / "x.b2r"), "--log", _log(t)], "exists as a file"),
    ("demo", lambda t: ["--out", _foreign_dir(t)], "holds notes.txt, which this command did"),
    ("tui", lambda t: ["--plans", str(t / "no-plans")], "no-plans does not exist"),
    ("tui", lambda t: ["--logs", _log(t)], "is a file, not a directory"),
]


def test_every_command_has_a_bad_input_case() -> None:
    covered = {command for command, _, _ in CASES}
    missing = sorted(set(commands(build_parser())) - covered)
    assert not missing, f"add a bad-input case to CASES for: {missing}"
    assert covered <= set(commands(build_parser())), "a case names a command that is gone"


@pytest.mark.parametrize(("command", "argv", "message"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_a_non_zero_exit(
    command: str,
    argv: Callable[[Path], list[str]],
    message: str,
    *,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main([*command.split(), *argv(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 1, (code, err)
    group = command.split(maxsplit=1)[0]
    assert err.count("\n") == 1 and err.startswith(f"b2gs {group}: error: "), err
    assert message in err, err
    assert out == ""
    made = sorted(p.name for p in tmp_path.iterdir())
    assert set(made) - set(before) <= {
        "f",
        "f.tlog",
        "cell.csv",
        "pipe.b2r",
        "x.b2r",
        "e.tlog",
        "d",
    }, made  # fmt: skip  (only the case's own inputs)


@pytest.mark.parametrize("command", sorted(set(commands(build_parser()))))
def test_usage_errors_are_one_line_and_exit_2(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main([*command.split(), "--no-such-option"])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err.count("\n") == 1 and err.startswith("b2gs") and ": error: " in err, err
    assert err.endswith(" --help')\n")  # the sub-command's parser, or b2gs's for extra args


def _failing(exc: BaseException) -> Callable[[argparse.Namespace], int]:
    def func(_args: argparse.Namespace) -> int:
        raise exc

    return func


def test_the_handler_turns_only_the_projects_errors_into_the_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def disarm_raising(exc: BaseException) -> None:
        monkeypatch.setattr(flight, "_arm", _failing(exc))  # what `b2gs disarm` runs

    disarm_raising(InputError("first line\n  second line\n"))
    assert main(["disarm", *NO_PORT]) == 1
    assert capsys.readouterr().err == "b2gs disarm: error: first line; second line\n"
    # anything else is a bug: it keeps its traceback (no catch-all, OSError included)
    bugs = [
        OSError(5, "Input/output error"),
        KeyError("x"),
        UnicodeEncodeError("utf-8", "x", 0, 1, ""),
    ]
    for bug in bugs:
        disarm_raising(bug)
        with pytest.raises(type(bug)):
            main(["disarm", *NO_PORT])
