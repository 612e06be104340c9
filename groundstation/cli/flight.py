"""``b2gs arm | disarm | fly``: arming, and one recorded flight to DONE or ABORT."""

from __future__ import annotations

import argparse
import contextlib
import math
from collections.abc import Callable

from groundstation.cli.connect import add_port_arguments, connect
from groundstation.errors import B2Error
from groundstation.link.b2_messages import B2Control, B2FcStatus
from groundstation.link.client import FlightComputer
from groundstation.link.clock import SYSTEM_CLOCK
from groundstation.link.events import Event, MessageEvent
from groundstation.telemetry.tlog import DEFAULT_LOG_DIR, TlogWriter, open_flight_log
from protocols.wire import Fault, FcState

FLYING, DONE, ABORT = FcState.FLYING, FcState.DONE, FcState.ABORT


def _arm(args: argparse.Namespace) -> int:
    with connect(args) as conn:
        fc = FlightComputer(conn)
        if args.command == "arm":
            fc.arm()
            print("armed: waiting for the hand launch")
        else:
            fc.disarm()
            print("disarmed")
    return 0


def _status_in(states: tuple[int, ...]) -> Callable[[MessageEvent], bool]:
    def pred(ev: MessageEvent) -> bool:
        return isinstance(ev.message, B2FcStatus) and ev.message.state in states

    return pred


def _fly(args: argparse.Namespace) -> int:
    if args.log:
        recorder = TlogWriter(args.log)
    else:
        recorder = open_flight_log(args.log_dir, time_us=SYSTEM_CLOCK.time_us())
    samples: list[B2Control] = []

    def collect(ev: Event) -> None:
        msg = ev.message if isinstance(ev, MessageEvent) else None
        if isinstance(msg, B2Control) and msg.state >= FLYING:
            samples.append(msg)

    try:
        with connect(args, recorder) as conn:
            sub = conn.subscribe(collect, (B2Control,))
            fc = FlightComputer(conn)
            try:
                fc.arm()
                print(f"armed; recording to {recorder.path}; waiting for the launch", flush=True)
                fc.wait_for(B2FcStatus, args.wait, _status_in((FLYING, DONE, ABORT)))
                print("launch detected: flying", flush=True)
                ev = fc.wait_for(B2FcStatus, args.max_flight, _status_in((DONE, ABORT)))
            except BaseException:
                with contextlib.suppress(B2Error, OSError):
                    fc.disarm()  # leave the vehicle safe; the original error is raised
                raise
            finally:
                sub.close()
    finally:
        recorder.close()
    status = ev.message
    assert isinstance(status, B2FcStatus)
    _summary(samples, status, recorder)
    if status.state == ABORT:
        raise B2Error(
            f"flight aborted (faults: {Fault.describe(status.faults)}); log in {recorder.path}"
        )
    return 0


def _summary(samples: list[B2Control], status: B2FcStatus, rec: TlogWriter) -> None:
    si = [s.si for s in samples]
    print(f"flight {FcState.name_of(status.state)}: faults {Fault.describe(status.faults)}")
    if si:
        dur = si[-1].t_ref_s - si[0].t_ref_s
        rms_p = math.sqrt(sum(s.pitch_err**2 for s in si) / len(si))
        rms_z = math.sqrt(sum(s.alt_err**2 for s in si) / len(si))
        print(
            f"  {len(si)} control ticks over {dur:.2f} s; RMS pitch error "
            f"{math.degrees(rms_p):.2f} deg, RMS altitude error {rms_z:.3f} m; "
            f"max altitude {max(s.alt_meas for s in si):.2f} m"
        )
    print(f"  log {rec.path}: {rec.records} records, {rec.bytes_written} bytes")


def register(sub: argparse._SubParsersAction) -> None:
    for name, text in (("arm", "arm (waits for the hand launch)"), ("disarm", "disarm")):
        p = sub.add_parser(name, help=text)
        add_port_arguments(p)
        p.set_defaults(func=_arm)

    p = sub.add_parser("fly", help="arm, record the flight until DONE or ABORT, summarise")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--log", metavar="FILE.tlog", help="record here (must not exist)")
    g.add_argument("--log-dir", default=str(DEFAULT_LOG_DIR), help="else a new file in here")
    p.add_argument("--wait", type=float, default=600.0, help="seconds to wait for the launch")
    p.add_argument("--max-flight", type=float, default=120.0, help="seconds of flight at most")
    add_port_arguments(p)
    p.set_defaults(func=_fly)
