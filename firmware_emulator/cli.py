"""``b2fc``: run the emulated B2 flight computer on two serial links.

``b2fc --pty --hil-pty --lockstep --flash DIR`` makes two pseudo-terminals and prints, one
per line and flushed::

    telemetry: /dev/pts/N
    hil: /dev/pts/M

then serves them until SIGINT or SIGTERM (exit 0; flash is always consistent because every
flash write is atomic). ``--port PATH`` / ``--hil-port PATH`` use existing devices instead.
``--stdin-watchdog`` also ends it (exit 0) when its stdin reaches end of file: a parent that
started it with a pipe on stdin is gone, however it ended (SIGKILL included), since the kernel
closes the parent's end of the pipe with the parent.
Bad arguments: one line on stderr, exit 2. Runtime failures (a port that cannot be opened, a
flash directory that cannot be made, the signing timestamp not saved at exit): one line,
exit 1. A first-run step that takes seconds (building the ARM core for ``--core arm``,
generating the dialect's bindings) says so on stderr when it starts. Nothing received and
nothing the flash does while serving ends the process: the dispatch guard answers it, and
logs here, on stderr, one line per refusal (``b2fc: FILE_TRANSFER_PROTOCOL from 255/190
refused: flash: No space left on device (/ref/staged.b2r)``) and the traceback of anything
unexpected (a bug).
"""

from __future__ import annotations

import argparse
import logging
import os
import select
import signal
import sys
import termios
import tty
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import NoReturn

from firmware_emulator.board.flash import FlashStore
from firmware_emulator.board.hostport import FdPort, HostPort, NullPort
from firmware_emulator.board.pty import PtyPair, open_pty_pair
from firmware_emulator.firmware import Firmware, FirmwareConfig
from protocols.errors import DialectError, ProtocolError
from protocols.hil import HIL_BAUD, TELEMETRY_BAUD

_BAUD_CONSTANTS = {
    b: getattr(termios, f"B{b}")
    for b in (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1000000, 2000000)
    if hasattr(termios, f"B{b}")
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def default_flash_dir() -> Path:
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "b2fc" / "flash"


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="b2fc", description="Emulated STM32F429 flight computer of B2 (Bat Bot).")
    tel = p.add_mutually_exclusive_group()
    tel.add_argument("--pty", action="store_true", help="make a pty for the telemetry link")
    tel.add_argument("--port", metavar="PATH", help="telemetry link on an existing device")
    hil = p.add_mutually_exclusive_group()
    hil.add_argument("--hil-pty", action="store_true", help="make a pty for the HIL link")
    hil.add_argument("--hil-port", metavar="PATH", help="HIL link on an existing device")
    p.add_argument("--baud", type=int, default=TELEMETRY_BAUD, help="telemetry UART baud")
    p.add_argument("--hil-baud", type=int, default=HIL_BAUD, help="HIL UART baud")
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="board clock follows HIL time_usec only (still until the first HIL pair)",
    )
    p.add_argument("--flash", type=Path, default=None, help="emulated flash directory")
    p.add_argument("--sysid", type=int, default=1, help="MAVLink system id (1..254)")
    p.add_argument(
        "--core", choices=("python", "arm", "arm-checked"), default="python",
        help="control core: Python, or the C core run as Cortex-M4 code (Unicorn); "
        "arm-checked also runs the Python core and stops on the first difference",
    )  # fmt: skip
    p.add_argument(
        "--stdin-watchdog",
        action="store_true",
        help="exit when stdin reaches end of file (the parent holding the pipe is gone)",
    )
    p.add_argument(
        "--profile", type=Path, default=None, metavar="FILE",
        help="profile the main loop with cProfile and write the stats to FILE at exit",
    )  # fmt: skip
    return p


def _open_device(path: str, baud: int) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    if os.isatty(fd):
        tty.setraw(fd)
        speed = _BAUD_CONSTANTS.get(baud)
        if speed is not None:
            attrs = termios.tcgetattr(fd)
            attrs[4] = attrs[5] = speed
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
    return fd


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (args.pty or args.port):
        parser.error("give the telemetry link: --pty or --port PATH")
    for name in ("baud", "hil_baud"):
        if getattr(args, name) <= 0:
            parser.error(f"--{name.replace('_', '-')} must be positive")
    if not 1 <= args.sysid <= 254:
        parser.error(f"--sysid must be 1..254, got {args.sysid}")
    if args.lockstep and not (args.hil_pty or args.hil_port):
        parser.error("--lockstep needs the HIL link (--hil-pty or --hil-port): its clock")
    progress = logging.StreamHandler(sys.stderr)  # first-run steps, the guard's refusals
    progress.setFormatter(logging.Formatter("b2fc: %(message)s"))
    loggers = [logging.getLogger(name) for name in ("firmware_emulator", "protocols")]
    for lg in loggers:
        lg.addHandler(progress)
        lg.setLevel(logging.INFO)
    try:
        return _run(args)
    except (OSError, ProtocolError, DialectError) as exc:
        print(f"b2fc: error: {exc}", file=sys.stderr)
        return 1
    finally:
        for lg in loggers:
            lg.removeHandler(progress)


def _run(args: argparse.Namespace) -> int:
    flash = FlashStore(args.flash or default_flash_dir())
    arm = None
    if args.core != "python":  # build (or take from the cache) and load before the ptys appear
        from firmware_emulator.arm.core import ArmCore  # noqa: PLC0415

        arm = ArmCore(check=args.core == "arm-checked")
    ptys: list[PtyPair] = []
    devices: list[int] = []
    ready: list[str] = []  # printed once the firmware is up: a peer may send at once

    def link(use_pty: bool, path: str | None, baud: int, label: str) -> FdPort | None:
        if use_pty:
            ptys.append(open_pty_pair())
            ready.append(f"{label}: {ptys[-1].slave_path}")
            return FdPort(ptys[-1].master_fd)
        if path:
            devices.append(_open_device(path, baud))
            return FdPort(devices[-1])
        return None

    try:
        telem = link(args.pty, args.port, args.baud, "telemetry")
        hil_port = link(args.hil_pty, args.hil_port, args.hil_baud, "hil")
        assert telem is not None  # main() checked
        hil: HostPort = hil_port if hil_port is not None else NullPort()
        # lockstep: only the plant moves time, so only the HIL link wakes the loop (the
        # telemetry bytes that came meanwhile are read with the next HIL bytes)
        links = (hil_port,) if args.lockstep else (telem, hil_port)
        fds = [p.fd for p in links if p is not None]
        cfg = FirmwareConfig(
            sysid=args.sysid, telem_baud=args.baud, hil_baud=args.hil_baud, lockstep=args.lockstep
        )
        fw = Firmware(cfg, flash, telem, hil, core=arm.step if arm else None)
        for line in ready:
            print(line)
        sys.stdout.flush()
        watchdog = sys.stdin.fileno() if args.stdin_watchdog else None
        if args.profile is not None:
            _serve_profiled(fw, fds, watchdog, args.profile)
        else:
            _serve(fw, fds, watchdog)
        fw.shutdown()
        if arm is not None:
            print(arm.summary(), flush=True)
    finally:
        for p in ptys:
            p.close()
        for fd in devices:
            os.close(fd)
    return 0


def _serve(fw: Firmware, fds: list[int], watchdog: int | None) -> None:
    """Select on the links (and a self-pipe woken by SIGINT/SIGTERM) and step the firmware;
    return when ``watchdog`` (stdin) reaches end of file."""
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    stop = [False]

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop[0] = True
        os.write(wake_w, b"\0")

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        watch = [*fds, wake_r] + ([] if watchdog is None else [watchdog])
        while not stop[0]:
            ready, _, _ = select.select(watch, [], [], fw.wait_hint_s())
            if watchdog in ready and not os.read(watchdog, 4096):
                return  # the parent's end of the pipe closed: it is gone
            fw.step()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        os.close(wake_r)
        os.close(wake_w)


def _serve_profiled(fw: Firmware, fds: list[int], watchdog: int | None, path: Path) -> None:
    """:func:`_serve` under cProfile; the stats go to ``path`` (``python -m pstats PATH``)."""
    import cProfile  # noqa: PLC0415 (only for --profile)

    prof = cProfile.Profile()
    prof.enable()
    try:
        _serve(fw, fds, watchdog)
    finally:
        prof.disable()
        prof.dump_stats(path)


if __name__ == "__main__":
    sys.exit(main())
