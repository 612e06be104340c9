"""The one adapter between the TUI and the layers below it (link, telemetry, planning, HIL).

Every call the TUI makes into ``groundstation.link``, ``groundstation.telemetry``,
``groundstation.planning`` and ``groundstation.hil`` is in this package, so when their APIs
move, only this package changes. :class:`LinkBackend` implements
:class:`groundstation.tui.interface.Backend`.
"""

from groundstation.tui.backend.link import LinkBackend

__all__ = ["LinkBackend"]
