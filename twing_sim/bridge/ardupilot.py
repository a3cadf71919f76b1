"""ArduPilot SITL JSON backend (``sim_vehicle.py --model JSON``): UDP, one reply per frame.

ArduPilot sends binary servo packets to UDP port 9002 of the physics backend, little-endian
``<HHI16H`` (magic 18458, frame_rate Hz, frame_count, pwm[16] in us) or, with
SERVO_32_ENABLE = 1, ``<HHI32H`` (magic 29569, 32 channels). The backend answers each to the
sender's address with one JSON line (preceded and terminated by "\\n") holding the mandatory
``timestamp`` (s, simulated), ``imu.gyro`` (rad/s body), ``imu.accel_body`` (m/s^2 body, the
specific force), ``position`` (m NED from home), ``velocity`` (m/s NED) and ``quaternion``
(body -> NED, w x y z), plus ``airspeed`` (m/s, from the pitot's dynamic pressure) and
``rc`` when configured. Everything stays in the airplane FRD frame: ArduPilot's tailsitter
code (Q_TAILSIT_ENABLE) takes the fixed-wing body axes.

PWM to commands: u = (pwm - 1000) / 1000 for propellers, (pwm - 1500) / 500 for control
surfaces, then the vehicle's ``[bridge.ardupilot]`` table (:mod:`twing_sim.vehicle.bridge_spec`);
pwm 0 (an unassigned output) counts as idle / neutral.

Frame counting: ``frame_count`` increments per packet. A smaller count than the last one
means the autopilot restarted: the flight is archived and the plant reset
(:meth:`~twing_sim.bridge.lockstep.Lockstep.restart`). The same count again (ArduPilot
re-sends after a silence) is answered with the last JSON without stepping; a jump counts the
lost frames. The plant steps its own dt per packet (ArduPilot's frame_rate is reported, not
followed: "the physics backend is free to ignore this value"). Datagrams of another size or
magic are counted as garbage.
"""

from __future__ import annotations

import json
import math
import select
import socket
import struct

import numpy as np

from twing_sim.bridge.lockstep import Frame, Lockstep
from twing_sim.bridge.mixing import OutputMixer

__all__ = ["DEFAULT_PORT", "MAGIC_16", "MAGIC_32", "ArduPilotBridge", "decode_servo_packet",
           "encode_state"]

DEFAULT_PORT = 9002
MAGIC_16, MAGIC_32 = 18458, 29569
_PACKETS = {MAGIC_16: struct.Struct("<HHI16H"), MAGIC_32: struct.Struct("<HHI32H")}


def decode_servo_packet(data: bytes) -> tuple[int, int, np.ndarray] | None:
    """(frame_rate, frame_count, pwm) of a servo packet, or None if it is not one."""
    if len(data) < 2:
        return None
    magic = struct.unpack_from("<H", data)[0]
    fmt = _PACKETS.get(magic)
    if fmt is None or len(data) != fmt.size:
        return None
    fields = fmt.unpack(data)
    return fields[1], fields[2], np.array(fields[3:], dtype=float)


def encode_state(frame: Frame, rc: dict[str, int] | None = None) -> bytes:
    """The JSON line (module docstring) of a frame."""
    s, r = frame.state, frame.sensors
    dp = float(r.diff_pressure_Pa)
    rho = 1.225 * (float(r.pressure_Pa) / 101325.0) * (288.15 / float(r.temperature_K))
    doc = {"timestamp": frame.time_usec / 1e6,
           "imu": {"gyro": r.gyro_body_radps.tolist(), "accel_body": r.accel_body_mps2.tolist()},
           "position": s.position_ned_m.tolist(), "velocity": s.velocity_ned_mps.tolist(),
           "quaternion": s.quat_body_to_ned_wxyz.tolist(),
           "airspeed": math.copysign(math.sqrt(2.0 * abs(dp) / rho), dp)}
    if rc:
        doc["rc"] = rc
    return ("\n" + json.dumps(doc, separators=(",", ":"), allow_nan=False) + "\n").encode()


class ArduPilotBridge:
    """The ArduPilot JSON adapter around a :class:`Lockstep` (module docstring)."""

    def __init__(self, core: Lockstep, mixer: OutputMixer | None = None, *,
                 host: str = "127.0.0.1", port: int = DEFAULT_PORT,
                 rc: dict[str, int] | None = None) -> None:
        self.core, self.sim, self.rc = core, core.sim, rc
        self.mixer = mixer or OutputMixer.for_vehicle(self.sim.vehicle, "ardupilot")
        self._is_prop = np.zeros(self.mixer.n_channels, dtype=bool)
        for m in self.mixer.table.outputs:
            if m.actuator in self.sim.vehicle.propeller_names:
                self._is_prop[list(m.channels)] = True
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self.port = self._sock.getsockname()[1]
        self.peer_addr = None
        self.frame_count: int | None = None
        self.frame_rate_hz: int | None = None
        self.lost_frames = 0
        self._reply = b""
        self.core.event("info", f"ArduPilot JSON backend on udp {host}:{self.port}")

    def serve(self, stop=None, until=None) -> None:
        """Run until ``stop`` (a ``threading.Event``) is set or ``until(core)`` is true."""
        while not (stop is not None and stop.is_set()) and not (until and until(self.core)):
            self.serve_once()

    def serve_once(self) -> None:
        readable, _, _ = select.select([self._sock], [], [], self.core.wait_s())
        if readable:
            try:
                data, addr = self._sock.recvfrom(65536)
            except OSError:
                data, addr = b"", None
            if addr is not None:
                self._on_datagram(data, addr)
        for _ in self.core.poll():  # a silent autopilot: timeouts are recorded, nothing sent
            pass

    def close(self) -> None:
        self._sock.close()

    def commands_from_pwm(self, pwm: np.ndarray):
        """Normalise (module docstring) and mix."""
        u = np.where(self._is_prop[: len(pwm)], (pwm - 1000.0) / 1000.0, (pwm - 1500.0) / 500.0)
        return self.mixer.commands(np.where(pwm > 0, u, 0.0))

    def _on_datagram(self, data: bytes, addr) -> None:
        c = self.core.counters
        c.bytes_in += len(data)
        packet = decode_servo_packet(data)
        if packet is None:
            c.garbage_bytes += len(data)
            return
        c.messages_in += 1
        rate, count, pwm = packet
        if addr != self.peer_addr:
            self.peer_addr = addr
            self.frame_count = None
            self.core.connected(f"udp {addr[0]}:{addr[1]}")
        if rate != self.frame_rate_hz:
            self.frame_rate_hz = rate
            self.core.event("info", f"ArduPilot frame_rate {rate} Hz; stepping dt = "
                            f"{self.sim.dt} s per frame")
        last = self.frame_count
        if last is not None and count < last:
            self.core.restart(f"frame_count {count} after {last}")
        elif last is not None and count == last:
            c.resent_frames += 1
            self._sock.sendto(self._reply, addr)
            return
        elif last is not None and count > last + 1:
            self.lost_frames += count - last - 1
        self.frame_count = count
        frame = self.core.command(self.commands_from_pwm(pwm))
        self._reply = encode_state(frame, self.rc)
        self._sock.sendto(self._reply, addr)
