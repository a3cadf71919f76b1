"""Plant layer: the physics the simulator integrates, each a frozen params record + a kernel.

Modules: ``rigid_body`` (6-DOF equations of motion, RK4), ``quaternion``, ``engine`` (throttle
lag, power matching, rotor momentum), ``actuators`` (servos), ``atmosphere`` (ISA),
``wind`` (steady, gust, turbulence), ``ground`` (contact), ``sensors`` (IMU, baro, GPS, mag,
airspeed), ``random_streams`` (seeded per-vehicle random streams).
"""
