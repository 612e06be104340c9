"""Parameter client (https://mavlink.io/en/services/parameter.html), sans-I/O.

* :class:`ParamReadAll`: PARAM_REQUEST_LIST, collect the streamed PARAM_VALUEs by index,
  then re-request each missing index with PARAM_REQUEST_READ, one at a time.
* :class:`ParamRead`: one parameter by name.
* :class:`ParamWrite`: PARAM_SET, confirmed by the echoed PARAM_VALUE; an echo with a
  different value is a refusal (the flight computer kept its old value).

The flight computer's parameters are INT32 sent byte-wise in the float field
(``MAV_PARAM_TYPE_INT32``); REAL32 parameters would be carried as is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

from groundstation.errors import CommandRefused, LinkTimeout
from groundstation.link.codec import FC_COMPID, FC_SYSID
from groundstation.link.events import MessageEvent
from groundstation.link.messages import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamValue,
    int32_to_param_float,
)
from groundstation.link.service import Outgoing, Service, due

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
T = TypeVar("T")


class ParamRefused(CommandRefused):
    """The flight computer did not take a parameter value."""


@dataclass(frozen=True, slots=True)
class Param:
    name: str
    value: int | float
    type: int
    index: int


def _param(msg: ParamValue) -> Param:
    return Param(msg.param_id, msg.value, msg.param_type, msg.param_index)


def encode_value(value: int | float, param_type: int) -> float:
    """The float that goes in PARAM_SET's field for ``value`` of ``param_type``."""
    if param_type == MAV_PARAM_TYPE_INT32:
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f"{value!r} is not an integer; this parameter is INT32")
        v = int(value)
        if not INT32_MIN <= v <= INT32_MAX:
            raise ValueError(f"{v} does not fit an INT32 parameter")
        return int32_to_param_float(v)
    if param_type == MAV_PARAM_TYPE_REAL32:
        return float(value)
    raise ValueError(f"parameter type {param_type} is not supported (INT32 or REAL32 only)")


class _ParamService(Service[T]):
    def __init__(self, target: tuple[int, int]) -> None:
        self.target = target
        self.done = False
        self.deadline = None
        self._error: Exception | None = None

    def _from_target(self, event: MessageEvent) -> ParamValue | None:
        if (event.sysid, event.compid) != self.target or not isinstance(event.message, ParamValue):
            return None
        return event.message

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
        self._tries = 0
        self._asking: int | None = None  # index re-requested one by one

    def _list(self) -> ParamRequestList:
        return ParamRequestList(*self.target)

    def _read(self, index: int) -> ParamRequestRead:
        return ParamRequestRead(self.target[0], self.target[1], "", index)

    def start(self, now: float) -> Outgoing:
        self.deadline = now + self.first_timeout
        return [self._list()]

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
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
        self._tries = 0
        self.deadline = now + self.read_timeout
        return [self._read(self._asking)]

    def poll(self, now: float) -> Outgoing:
        if self.done or self.deadline is None or not due(now, self.deadline):
            return []
        if self.count is None:  # nothing at all yet
            self._tries += 1
            if self._tries > self.retries:
                return self._fail(
                    LinkTimeout(
                        f"no parameters from the flight computer after {self.retries} "
                        f"PARAM_REQUEST_LIST retries"
                    )
                )
            self.deadline = now + self.first_timeout
            return [self._list()]
        if self._asking is None:  # the stream went quiet with gaps
            return self._ask_next(now)
        self._tries += 1
        if self._tries > self.retries:
            return self._fail(
                LinkTimeout(
                    f"parameter index {self._asking} never arrived after {self.retries} "
                    f"PARAM_REQUEST_READ retries ({len(self.params)}/{self.count} read)"
                )
            )
        self.deadline = now + self.read_timeout
        return [self._read(self._asking)]

    def result(self) -> dict[str, Param]:
        if self._error is not None:
            raise self._error
        return {p.name: p for _, p in sorted(self.params.items())}


class _OneParam(_ParamService[Param]):
    """One request answered by one PARAM_VALUE of ``name``, re-sent on silence."""

    def __init__(self, name: str, target: tuple[int, int], timeout_s: float, retries: int) -> None:
        super().__init__(target)
        self.name = name
        self.timeout = timeout_s
        self.retries = retries
        self._tries = 0
        self._param: Param | None = None

    def _message(self) -> ParamRequestRead | ParamSet:
        raise NotImplementedError

    def _silence(self) -> LinkTimeout:
        raise NotImplementedError

    def _request(self, now: float) -> Outgoing:
        self.deadline = now + self.timeout
        return [self._message()]

    def start(self, now: float) -> Outgoing:
        return self._request(now)

    def poll(self, now: float) -> Outgoing:
        if self.done or self.deadline is None or not due(now, self.deadline):
            return []
        self._tries += 1
        if self._tries > self.retries:
            return self._fail(self._silence())
        return self._request(now)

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

    def _silence(self) -> LinkTimeout:
        return LinkTimeout(
            f"no answer for parameter {self.name!r} after {self.retries} retries: "
            f"check the name with 'b2gs params list'"
        )

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
        msg = self._from_target(event)
        if msg is not None and msg.param_id == self.name and not self.done:
            self._param = _param(msg)
            self.done = True
            self.deadline = None
        return []


class ParamWrite(_OneParam):
    """Set one parameter, confirmed by the echo; result: the echoed :class:`Param`."""

    def __init__(
        self,
        name: str,
        value: int | float,
        *,
        param_type: int = MAV_PARAM_TYPE_INT32,
        target: tuple[int, int] = (FC_SYSID, FC_COMPID),
        timeout_s: float = 0.5,
        retries: int = 3,
    ) -> None:
        if len(name.encode()) > 16:
            raise ValueError(f"parameter name {name!r} is longer than 16 characters")
        super().__init__(name, target, timeout_s, retries)
        self.value = value
        self.param_type = param_type
        self.wire_value = encode_value(value, param_type)
        self.raw_bits = int(value) & 0xFFFFFFFF if param_type == MAV_PARAM_TYPE_INT32 else None

    def _message(self) -> ParamSet:
        return ParamSet(
            self.target[0],
            self.target[1],
            self.name,
            self.wire_value,
            self.param_type,
            raw_value=self.raw_bits,
        )

    def _silence(self) -> LinkTimeout:
        return LinkTimeout(
            f"no PARAM_VALUE echo for {self.name} after {self.retries} retries: "
            f"check the name with 'b2gs params list'"
        )

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
        msg = self._from_target(event)
        if msg is None or msg.param_id != self.name or self.done:
            return []
        echoed = _param(msg)
        self.done = True
        self.deadline = None
        if msg.param_type != self.param_type or echoed.value != self.value:
            self._error = ParamRefused(
                f"flight computer refused {self.name} = {self.value}: it kept {echoed.value} "
                f"(out of range or not settable now)"
            )
            return []
        self._param = echoed
        return []
