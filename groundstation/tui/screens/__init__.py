"""Screens and tab panes of the B2 ground-station TUI."""
