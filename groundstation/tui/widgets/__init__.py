"""Widgets of the B2 ground-station TUI."""
