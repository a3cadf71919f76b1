"""Simulation layer: one compiled step over a batch of vehicles, and what is built on it.

Modules: ``simulator`` (:class:`~twing_sim.sim.simulator.Simulator`), ``kernel`` (its compiled
step), ``state`` (``Commands`` in, ``State`` out), ``log`` (preallocated log blocks),
``flight_log`` (Parquet flight logs), ``trim`` (trim and linearisation).
"""
