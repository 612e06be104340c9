"""The ground station's exception tree. Turned into user-facing text only at the edges
(the CLI's exit message, the TUI's notifications)."""

from __future__ import annotations


class B2Error(Exception):
    """Base of every ground-station error; ``str(exc)`` is the user-facing message."""


class LinkError(B2Error, IOError):
    """The serial link failed (port missing, closed, no answer)."""


class LinkTimeout(LinkError, TimeoutError):
    """The flight computer did not answer in time after the service's retries."""


class CommandRefused(B2Error, RuntimeError):
    """The flight computer answered a command or upload with a refusal."""


class PlanInfeasible(B2Error, ValueError):
    """The optimizer found no plan; the message names the violated constraints."""


class ParameterError(B2Error, ValueError):
    """Model or planner parameters are nonsensical (negative mass, zero chord, ...)."""


class HilError(B2Error, RuntimeError):
    """A hardware-in-the-loop flight could not run (flight computer stalled, crashed)."""


class OutputError(B2Error, FileExistsError):
    """An output cannot be written where asked (it exists, it is the input, no directory)."""


class InputError(B2Error, ValueError):
    """A file or value the user gave cannot be used (unreadable, wrong format, too large)."""


class FitError(B2Error, RuntimeError):
    """A model fit that cannot give an answer (did not converge, nothing to identify)."""
