"""The B2 ground station: planning, link, HIL plant, telemetry and the terminal UI."""
