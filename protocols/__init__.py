"""Wire contracts shared by the ground station and the flight computer.

This package imports neither side. It holds:

* ``b2.xml``      -- the MAVLink 2 dialect (includes pymavlink's ``common.xml``);
* :mod:`protocols.dialect` -- generating and loading the dialect's Python bindings
  (never committed; built on first use into a cache keyed by the XML's hash);
* :mod:`protocols.b2r`     -- the ``.b2r`` reference-table file format;
* :mod:`protocols.scales`  -- fixed-point (Q format) definitions both sides agree on.
"""
