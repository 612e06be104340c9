"""Reliability and security campaigns of the B2 flight computer and ground link (issue 9).

``python -m bench.reliability CAMPAIGN [options]`` runs one campaign and prints one JSON
object; ``docs/reliability.md`` has the table of what was run and the figures. The fast
slices of the same campaigns are in ``tests/reliability``.
"""
