"""MAVLink SITL bridges: one lockstep core (:mod:`twing_sim.bridge.lockstep`) advancing the
Simulator, and the protocol adapters :mod:`twing_sim.bridge.px4` (PX4 simulator protocol,
MAVLink 2 over TCP/UDP) and :mod:`twing_sim.bridge.ardupilot` (ArduPilot's JSON backend over
UDP), and :mod:`twing_sim.bridge.px4_process` (starting and stopping a real PX4 SITL with the
vehicle's airframe). Importing this package loads nothing heavy; import the submodules."""
