"""Generic optimal control: problems, Hermite-Simpson transcriptions, results, re-simulation.

Nothing here knows about B2; see the README, "Planning for your own system".
"""
