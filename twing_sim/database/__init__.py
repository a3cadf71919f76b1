"""Database layer: the aero database's cache (build it when missing) and its compiled lookup.

Modules: ``cache`` (find or build the NetCDF database of a vehicle and envelope), ``lookup``
(:class:`~twing_sim.database.lookup.AeroTables`: the compiled multilinear table lookup),
``simd`` (8-wide helpers of the lookup), ``envelopes/`` (the shipped envelope files).
"""
