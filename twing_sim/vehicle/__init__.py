"""Vehicle layer: a vehicle TOML file -> a frozen :class:`~twing_sim.vehicle.model.Vehicle`.

Modules: ``model`` (the vehicle: aero geometry, mass, engines, actuators; ``load_vehicle``),
``validation`` (typed, path-tracking TOML reading: errors name file, key, value and range),
``sensor_spec`` and ``bridge_spec`` (the ``[sensors]`` and ``[bridge]`` tables), ``data/``
(the shipped vehicles and propellers).
"""

from twing_sim.vehicle.model import Vehicle, load_vehicle, shipped_vehicles
from twing_sim.vehicle.validation import ConfigError

__all__ = ["ConfigError", "Vehicle", "load_vehicle", "shipped_vehicles"]
