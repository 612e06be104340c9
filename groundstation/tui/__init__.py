"""The Textual ground-station app (``b2gs tui``); see :mod:`groundstation.tui.app`."""
