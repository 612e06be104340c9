"""Parameter client (https://mavlink.io/en/services/parameter.html), sans-I/O.

* :class:`ParamReadAll`: PARAM_REQUEST_LIST, collect the streamed PARAM_VALUEs by index,
  then re-request each missing index with PARAM_REQUEST_READ, one at a time.
* :class:`ParamRead`: one parameter by name; a PARAM_ERROR ``DOES_NOT_EXIST`` ends it at once.
* :class:`ParamWrite`: PARAM_SET (REAL32), confirmed by the echoed PARAM_VALUE.

The flight computer's parameters are REAL32 in engineering units (AUTOPILOT_VERSION declares
the C-cast encoding), so a value is the number in ``param_value``. It stores each value in
its own fixed-point format and echoes what it stored: an echo within
:data:`CONFIRM_TOLERANCE` of the value sent is a confirmation (MAVProxy's rule; Q16.16 rounds
to within 2^-17 = 7.6e-6); anything further, or a PARAM_ERROR for the name, is a refusal, and
the error names the flight computer's reason (its STATUSTEXT) when it gave one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from groundstation.errors import B2Error, CommandRefused, LinkTimeout
from groundstation.link.codec import FC_COMPID, FC_SYSID
from groundstation.link.events import MessageEvent
from groundstation.link.messages import (
    ParamError,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamValue,
    StatusText,
)
from groundstation.link.service import Outgoing, Service, due
from protocols.wire import GCS_SYSID, MavParamError, MavParamType

#: An echo this close to the value sent confirms a set (the stored value's rounding).
CONFIRM_TOLERANCE = 1e-5
#: Sends of one request at most while the flight computer is heard meanwhile (a lossy but live
#: link: the request or its answer was lost). ``retries`` counts only timeouts in silence.
LIVE_SENDS = 32
T = TypeVar("T")


class ParamRefused(CommandRefused):
    """The flight computer did not take a parameter value."""


class ParamInputError(B2Error, ValueError):
    """A parameter name or value that cannot go on the wire (not ASCII, too long, NaN)."""


def check_name(name: str) -> str:
    """``name`` when it can be a ``param_id``: 1..16 printable ASCII characters."""
    if not name or len(name) > 16 or not (name.isascii() and name.isprintable()):
        raise ParamInputError(f"parameter name {name!r} is not 1..16 printable ASCII characters")
    return name


@dataclass(frozen=True, slots=True)
class Param:
    name: str
    value: float
    type: int
    index: int


def _param(msg: ParamValue) -> Param:
    return Param(msg.param_id, msg.param_value, msg.param_type, msg.param_index)


def _error_name(code: int) -> str:
    try:
        return MavParamError(code).name
    except ValueError:
        return f"error {code}"


class _ParamService(Service[T]):
    """Timeouts as the FTP client counts them: a timeout with nothing heard from the flight
    computer since the send is silence (``retries`` of those end the service); one after
    which it was heard is a loss on a live link, re-sent up to :data:`LIVE_SENDS` times."""

    retries: int

    def __init__(self, target: tuple[int, int]) -> None:
        self.target = target
        self.done = False
        self.deadline = None
        self._error: Exception | None = None
        self._silent = 0  # timeouts in a row with nothing heard since the send
        self._sends = 0  # sends of the current request
        self._heard = False  # anything from the target since the last send

    def _hear(self, event: MessageEvent) -> None:
        if (event.sysid, event.compid) == self.target:
            self._heard = True

    def _sent(self, *, first: bool) -> None:
        if first:
            self._silent = self._sends = 0
        self._sends += 1
        self._heard = False

    def _gave_up(self) -> str | None:
        """At a timeout: why to stop now (None: send again)."""
        if not self._heard:
            self._silent += 1
            if self._silent > self.retries:
                return f"{self.retries} retries in silence"
        if self._sends >= LIVE_SENDS:
            return f"{self._sends} sends"
        return None

    def _from_target(self, event: MessageEvent) -> ParamValue | None:
        if (event.sysid, event.compid) != self.target or not isinstance(event.message, ParamValue):
            return None
        return event.message

    def _error_for(self, event: MessageEvent, name: str) -> ParamError | None:
        """A PARAM_ERROR from the target about ``name``, for us (not another ground station)."""
        msg = event.message
        if (event.sysid, event.compid) != self.target or not isinstance(msg, ParamError):
            return None
        return msg if msg.param_id == name and msg.target_system in (0, GCS_SYSID) else None

    def _fail(self, error: Exception) -> Outgoing:
        self._error = error
        self.done = True
        self.deadline = None
        return []


class ParamReadAll(_ParamService[dict[str, Param]]):
    """Read every parameter; result: ``dict[name, Param]`` in index order."""

    def __init__(
        self,
        *,
        target: tuple[int, int] = (FC_SYSID, FC_COMPID),
        first_timeout_s: float = 1.0,
        gap_timeout_s: float = 0.3,
        read_timeout_s: float = 0.5,
        retries: int = 3,
    ) -> None:
        super().__init__(target)
        self.first_timeout = first_timeout_s
        self.gap_timeout = gap_timeout_s
        self.read_timeout = read_timeout_s
        self.retries = retries
        self.count: int | None = None
        self.params: dict[int, Param] = {}
        self._asking: int | None = None  # index re-requested one by one

    def _list(self) -> ParamRequestList:
        return ParamRequestList(*self.target)

    def _read(self, index: int) -> ParamRequestRead:
        return ParamRequestRead(self.target[0], self.target[1], "", index)

    def start(self, now: float) -> Outgoing:
        self.deadline = now + self.first_timeout
        self._sent(first=True)
        return [self._list()]

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
        self._hear(event)
        msg = self._from_target(event)
        if msg is None or self.done:
            return []
        if self.count is None:
            self.count = msg.param_count
        if 0 <= msg.param_index < msg.param_count:
            self.params[msg.param_index] = _param(msg)
        if self.count == 0 or len(self.params) >= self.count:
            self.done = True
            self.deadline = None
            return []
        if self._asking is not None:
            if self._asking in self.params:
                return self._ask_next(now)
            return []
        self.deadline = now + self.gap_timeout
        return []

    def _missing(self) -> list[int]:
        assert self.count is not None
        return [i for i in range(self.count) if i not in self.params]

    def _ask_next(self, now: float) -> Outgoing:
        missing = self._missing()
        if not missing:
            self.done = True
            self.deadline = None
            return []
        self._asking = missing[0]
        self.deadline = now + self.read_timeout
        self._sent(first=True)
        return [self._read(self._asking)]

    def poll(self, now: float) -> Outgoing:
        if self.done or self.deadline is None or not due(now, self.deadline):
            return []
        if self.count is None:  # nothing at all yet
            why = self._gave_up()
            if why is not None:
                return self._fail(
                    LinkTimeout(
                        f"no parameters from the flight computer: PARAM_REQUEST_LIST, {why}"
                    )
                )
            self.deadline = now + self.first_timeout
            self._sent(first=False)
            return [self._list()]
        if self._asking is None:  # the stream went quiet with gaps
            return self._ask_next(now)
        why = self._gave_up()
        if why is not None:
            return self._fail(
                LinkTimeout(
                    f"parameter index {self._asking} never arrived: PARAM_REQUEST_READ, {why} "
                    f"({len(self.params)}/{self.count} read)"
                )
            )
        self.deadline = now + self.read_timeout
        self._sent(first=False)
        return [self._read(self._asking)]

    def result(self) -> dict[str, Param]:
        if self._error is not None:
            raise self._error
        return {p.name: p for _, p in sorted(self.params.items())}


class _OneParam(_ParamService[Param]):
    """One request answered by one PARAM_VALUE of ``name``, re-sent on silence."""

    def __init__(self, name: str, target: tuple[int, int], timeout_s: float, retries: int) -> None:
        super().__init__(target)
        self.name = check_name(name)
        self.timeout = timeout_s
        self.retries = retries
        self._param: Param | None = None

    def _message(self) -> ParamRequestRead | ParamSet:
        raise NotImplementedError

    def _silence(self, why: str) -> LinkTimeout:
        raise NotImplementedError

    def _request(self, now: float, *, first: bool) -> Outgoing:
        self.deadline = now + self.timeout
        self._sent(first=first)
        return [self._message()]

    def start(self, now: float) -> Outgoing:
        return self._request(now, first=True)

    def poll(self, now: float) -> Outgoing:
        if self.done or self.deadline is None or not due(now, self.deadline):
            return []
        why = self._gave_up()
        if why is not None:
            return self._fail(self._silence(why))
        return self._request(now, first=False)

    def result(self) -> Param:
        if self._error is not None:
            raise self._error
        assert self._param is not None
        return self._param


class ParamRead(_OneParam):
    """Read one parameter by name; result: :class:`Param`."""

    def __init__(
        self,
        name: str,
        *,
        target: tuple[int, int] = (FC_SYSID, FC_COMPID),
        timeout_s: float = 0.5,
        retries: int = 3,
    ) -> None:
        super().__init__(name, target, timeout_s, retries)

    def _message(self) -> ParamRequestRead:
        return ParamRequestRead(self.target[0], self.target[1], self.name, -1)

    def _silence(self, why: str) -> LinkTimeout:
        return LinkTimeout(
            f"no answer for parameter {self.name!r} ({why}): check the name with 'b2gs params list'"
        )

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
        self._hear(event)
        if self.done:
            return []
        error = self._error_for(event, self.name)
        if error is not None and error.error == MavParamError.DOES_NOT_EXIST:
            return self._fail(ParamRefused(f"the flight computer has no parameter {self.name!r}"))
        msg = self._from_target(event)
        if msg is not None and msg.param_id == self.name:
            self._param = _param(msg)
            self.done = True
            self.deadline = None
        return []


class ParamWrite(_OneParam):
    """Set one parameter, confirmed by the echo; result: the echoed :class:`Param` (the value
    the flight computer stored, within :data:`CONFIRM_TOLERANCE` of ``value``)."""

    def __init__(
        self,
        name: str,
        value: float,
        *,
        target: tuple[int, int] = (FC_SYSID, FC_COMPID),
        timeout_s: float = 0.5,
        retries: int = 3,
    ) -> None:
        if not math.isfinite(value):
            raise ParamInputError(f"{name} = {value}: a parameter value must be a finite number")
        super().__init__(name, target, timeout_s, retries)
        self.value = float(np.float32(value))  # what PARAM_SET's float field will hold
        self._texts: dict[int, str] = {}  # the target's STATUSTEXTs about the name, by chunk id

    def _message(self) -> ParamSet:
        return ParamSet(self.target[0], self.target[1], self.name, self.value, MavParamType.REAL32)

    def _silence(self, why: str) -> LinkTimeout:
        return LinkTimeout(
            f"no PARAM_VALUE echo for {self.name} ({why}): check the name with 'b2gs params list'"
        )

    def _note(self, msg: StatusText) -> None:
        """Keep the flight computer's reason (a chunked text is joined by its id)."""
        if msg.id and msg.id in self._texts:
            self._texts[msg.id] += msg.text
        elif self.name in msg.text:
            self._texts[msg.id or -len(self._texts) - 1] = msg.text

    def _reason(self, fallback: str) -> str:
        return "; ".join(t for t in self._texts.values() if self.name in t) or fallback

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
        self._hear(event)
        if self.done:
            return []
        if (event.sysid, event.compid) == self.target and isinstance(event.message, StatusText):
            self._note(event.message)
            return []
        error = self._error_for(event, self.name)
        if error is not None:
            what = _error_name(error.error)
            return self._fail(
                ParamRefused(f"flight computer refused {self.name} = {self.value:g} "
                             f"({what}): {self._reason('no reason given')}")
            )  # fmt: skip
        msg = self._from_target(event)
        if msg is None or msg.param_id != self.name:
            return []
        echoed = _param(msg)
        self.done = True
        self.deadline = None
        if not abs(echoed.value - self.value) <= CONFIRM_TOLERANCE:
            self._error = ParamRefused(
                f"flight computer refused {self.name} = {self.value:g}: it kept "
                f"{echoed.value:g} ({self._reason('no reason given')})"
            )
            return []
        self._param = echoed
        return []
