"""The ``twing-sim`` command line: ``main`` (parser and dispatch), ``common`` (what the commands
share), one module per command group (``aero``, ``build``, ``solve``, ``trim``, ``run``,
``sitl``, ``replay``), each imported only when its command runs."""

from twing_sim.cli.main import build_parser, join_negative_values, main

__all__ = ["build_parser", "join_negative_values", "main"]
