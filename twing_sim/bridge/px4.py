"""PX4 simulator protocol (``simulator_mavlink``): MAVLink 2 over TCP (UDP as an option).

PX4 is the TCP *client* of port 4560 + instance; :class:`Px4Bridge` listens (``port=0``: an
ephemeral port, see ``.port``). With ``udp=True`` PX4 is the UDP side that binds 4560 +
instance and waits for the simulator to talk first: the bridge sends a HEARTBEAT every second
to (host, port) until PX4 answers. On connect PX4 sends a HEARTBEAT and a COMMAND_LONG
MAV_CMD_SET_MESSAGE_INTERVAL (511) for HIL_STATE_QUATERNION (115) every 5000 us, then waits
for the first HIL_SENSOR; the bridge free-wheels (:mod:`twing_sim.bridge.lockstep`) until the
first HIL_ACTUATOR_CONTROLS, then answers each with exactly one step.

Sent per frame (all body vectors and the attitude in PX4's tail-sitter hover frame, see
:func:`to_hover_frame`):

* ``HIL_SENSOR`` (id 0, every step): accel m/s^2, gyro rad/s, mag gauss (1e4 x tesla),
  abs_pressure and diff_pressure hPa, pressure_alt m (ISA), temperature degC;
  ``fields_updated`` only for the sensors fresh in the step: accel 0b111, gyro 0b111000, mag
  0b111000000, baro 0b1101000000000 (abs pressure, pressure alt, temperature), diff pressure
  0b10000000000 (PX4 ``SensorSource``);
* ``HIL_GPS`` when the GPS is fresh (the vehicle file's rate, 5 Hz): lat/lon 1e7 deg, alt mm
  AMSL, eph/epv cm (the configured 1-sigma errors), vel/vn/ve/vd cm/s, cog cdeg (65535 below
  0.5 m/s), fix 3-D, 10 satellites;
* ``HIL_STATE_QUATERNION`` (ground truth) at the interval PX4 asked for (none until asked):
  true attitude, rates, position, velocity cm/s, airspeed cm/s (from the pitot's dynamic
  pressure), the true specific force in mG;
* ``RC_CHANNELS`` (optional ``rc_pwm_us``: fixed stick values, 50 Hz unless asked).

Received: ``HIL_ACTUATOR_CONTROLS`` (``controls[16]``; ``mode`` bit 128 = armed, else idle and
neutral; ``flags`` bit 0 = lockstep) mapped to throttles and deflections by the vehicle's
``[bridge.px4]`` table (:mod:`twing_sim.vehicle.bridge_spec`); COMMAND_LONG 511 (answered with a
COMMAND_ACK); HEARTBEAT. Other valid messages are counted as ignored; garbage, corrupt or
truncated frames and unknown ids are counted by the framer and skipped.
"""

from __future__ import annotations

import math
import select
import socket
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from twing_sim.bridge.framing import MavlinkFramer
from twing_sim.bridge.lockstep import Frame, Lockstep
from twing_sim.bridge.mixing import OutputMixer

__all__ = ["AIRPLANE_TO_HOVER", "BASE_PORT", "FIELDS", "Px4Bridge", "hover_attitude",
           "to_hover_frame"]

BASE_PORT = 4560
#: HIL_SENSOR.fields_updated bits per sensor (PX4 SimulatorMavlink ``SensorSource``).
FIELDS = {"accel": 0b111, "gyro": 0b111000, "mag": 0b111000000, "baro": 0b1101000000000,
          "diff_pressure": 0b10000000000}
#: Airplane FRD (x nose, y starboard, z belly) -> PX4 hover FRD (x belly, y starboard, z
#: tail): the fixed +90 deg rotation about body y; at rest on the tail (0, 0, -g).
AIRPLANE_TO_HOVER = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
_G0 = 9.80665
_FRESH_GPS = 5


def to_hover_frame(v) -> np.ndarray:
    """A body vector (..., 3) from the airplane FRD frame into PX4's hover frame:
    (x, y, z) -> (z, y, -x)."""
    return np.asarray(v, dtype=float) @ AIRPLANE_TO_HOVER.T


def hover_attitude(q_wxyz) -> np.ndarray:
    """Hover-frame attitude (hover body -> NED, scalar first) of an airplane-frame attitude:
    q (x) q_y(-90 deg), so that R(q_hover) = R(q) M^T; standing on the tail it is identity.
    The sign is chosen with w >= 0."""
    w, x, y, z = (float(c) for c in q_wxyz)
    h = math.sqrt(0.5)  # q (x) (h, 0, -h, 0), expanded
    q = np.array([h * (w + y), h * (x + z), h * (y - w), h * (z - x)])
    return q if q[0] >= 0.0 else -q


class Px4Bridge:
    """The PX4 adapter around a :class:`Lockstep` (module docstring)."""

    def __init__(self, core: Lockstep, mixer: OutputMixer | None = None, *,
                 host: str = "127.0.0.1", port: int | None = None, instance: int = 0,
                 udp: bool = False, rc_pwm_us: tuple[int, ...] | None = None) -> None:
        self.core, self.sim = core, core.sim
        self.mixer = mixer or OutputMixer.for_vehicle(self.sim.vehicle, "px4")
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=51)  # 51: sim component
        self.mav.robust_parsing = True
        self.framer = MavlinkFramer(self.mav, core.counters)
        self.udp, self.rc_pwm_us = bool(udp), rc_pwm_us
        self.intervals_usec = {mavlink2.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: -1,
                               mavlink2.MAVLINK_MSG_ID_RC_CHANNELS: 20000 if rc_pwm_us else -1}
        self._next_usec = dict.fromkeys(self.intervals_usec, 0)
        self.armed = False
        self._warned_no_lockstep = False
        self._conn: socket.socket | None = None
        self._peer_addr = None
        self._last_hello = -1e9
        p = self.sim.sensor_params
        self._home, self._scale = p.home, p.gps_scale
        gps = self.sim.vehicle.sensors.gps
        self._eph_cm = int(min(max(gps.horizontal_std_m * 100.0, 1.0), 65534))
        self._epv_cm = int(min(max(gps.vertical_std_m * 100.0, 1.0), 65534))
        port = BASE_PORT + int(instance) if port is None else int(port)
        if self.udp:
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._sock.bind((host, 0))
            self._peer_addr, self.port = (host, port), port
        else:
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._sock.bind((host, port))
            self._sock.listen(2)
            self.port = self._sock.getsockname()[1]
        self.core.event("info", f"PX4 bridge on {'udp' if udp else 'tcp'} {host}:{self.port}")

    # ----------------------------------------------------------------- loop
    def serve(self, stop=None, until=None) -> None:
        """Run until ``stop`` (a ``threading.Event``) is set or ``until(core)`` is true."""
        while not (stop is not None and stop.is_set()) and not (until and until(self.core)):
            self.serve_once()

    def serve_once(self) -> None:
        """One select() round (blocks at most ``core.wait_s()``), then due frames."""
        if self.udp and self.core.mode == "waiting" \
                and time.monotonic() - self._last_hello > 1.0:
            self._last_hello = time.monotonic()
            self._send(self.mav.heartbeat_encode(mavlink2.MAV_TYPE_GENERIC,
                                                 mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                       .pack(self.mav))
        socks = [self._sock] + ([self._conn] if self._conn is not None else [])
        readable, _, _ = select.select(socks, [], [], self.core.wait_s())
        if self._sock in readable:
            self._on_listen_socket()
        if self._conn is not None and self._conn in readable:
            try:
                data = self._conn.recv(65536)
            except OSError as e:
                data, why = b"", str(e)
            else:
                why = "connection closed by the peer"
            if data:
                self._on_bytes(data)
            else:
                self._drop(why)
        for frame in self.core.poll():
            self._send_frame(frame)

    def _on_listen_socket(self) -> None:
        if self.udp:
            try:
                data, addr = self._sock.recvfrom(65536)
            except OSError:  # ICMP port unreachable: PX4 not up yet
                return
            if self.core.mode == "waiting":
                self._peer_addr = addr
                self.core.connected(f"udp {addr[0]}:{addr[1]}")
            if addr == self._peer_addr:
                self._on_bytes(data)
            return
        conn, addr = self._sock.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if self._conn is not None:
            self._drop("superseded by a new connection")
        self._conn = conn
        self.framer.reset()
        self._next_usec = dict.fromkeys(self.intervals_usec, 0)
        self.core.connected(f"tcp {addr[0]}:{addr[1]}")  # poll() sends PX4 its HIL_SENSOR

    def _drop(self, why: str) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        self.core.disconnected(why)

    def close(self) -> None:
        """Close the sockets (the flight log stays with the core)."""
        if self._conn is not None:
            self._drop("bridge closed")
        self._sock.close()

    # ----------------------------------------------------------------- receive
    def _on_bytes(self, data: bytes) -> None:
        for msg in self.framer.feed(data):
            mid = msg.get_msgId()
            if mid == mavlink2.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS:
                self.armed = bool(msg.mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
                if not msg.flags & 1 and not self._warned_no_lockstep:
                    self._warned_no_lockstep = True
                    self.core.event("info", "the peer is not in lockstep (flags bit 0 clear)")
                cmd = self.mixer.commands(np.asarray(msg.controls), self.armed)
                self._send_frame(self.core.command(cmd))
                continue
            self.core.heard()
            if mid == mavlink2.MAVLINK_MSG_ID_COMMAND_LONG:
                self._on_command_long(msg)
            elif mid != mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
                self.core.counters.ignored_messages += 1

    def _on_command_long(self, msg) -> None:
        result = mavlink2.MAV_RESULT_UNSUPPORTED
        if msg.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid = int(msg.param1)
            if mid in self.intervals_usec:
                self.intervals_usec[mid] = int(msg.param2)
                self._next_usec[mid] = 0
                result = mavlink2.MAV_RESULT_ACCEPTED
                self.core.event("info", f"message {mid} interval {int(msg.param2)} us")
        self._send(self.mav.command_ack_encode(msg.command, result).pack(self.mav))

    # ----------------------------------------------------------------- send
    def _send(self, data: bytes) -> None:
        try:
            if self.udp:
                self._sock.sendto(data, self._peer_addr)
            elif self._conn is not None:
                self._conn.sendall(data)
        except OSError as e:
            if not self.udp:
                self._drop(f"send failed: {e}")

    def _due(self, mid: int, t_usec: int, default_usec: int) -> bool:
        """Whether message ``mid`` is due at ``t_usec`` (keeps the asked cadence on average)."""
        iv = self.intervals_usec[mid]
        if iv < 0 or t_usec < self._next_usec[mid]:
            return False
        step = iv if iv > 0 else default_usec
        self._next_usec[mid] = max(self._next_usec[mid] + step, t_usec - step + 1)
        return True

    def _send_frame(self, frame: Frame) -> None:
        self._send(self.encode_frame(frame))

    def encode_frame(self, frame: Frame) -> bytes:
        """The MAVLink bytes of one frame (module docstring). Plain float arithmetic: this runs
        once per lockstep step."""
        mav, r, t = self.mav, frame.sensors, frame.time_usec
        ax, ay, az = r.accel_body_mps2.tolist()
        gx, gy, gz = r.gyro_body_radps.tolist()
        mx, my, mz = (r.mag_body_T * 1e4).tolist()  # tesla -> gauss
        f = r.fresh.tolist()
        bits = (FIELDS["accel"] * f[0] | FIELDS["gyro"] * f[1] | FIELDS["mag"] * f[2]
                | FIELDS["baro"] * f[3] | FIELDS["diff_pressure"] * f[4])
        p_hpa = float(r.pressure_Pa) / 100.0
        alt = 44330.77 * (1.0 - (p_hpa / 1013.25) ** 0.190263)  # ISA troposphere inverse
        out = [mav.hil_sensor_encode(  # hover frame: (x, y, z) -> (z, y, -x)
            t, az, ay, -ax, gz, gy, -gx, mz, my, -mx, p_hpa, float(r.diff_pressure_Pa) / 100.0,
            alt, float(r.temperature_K) - 273.15, int(bits), 0).pack(mav)]
        if f[_FRESH_GPS]:
            vn, ve, vd = r.gps_velocity_ned_mps.tolist()
            speed = math.hypot(vn, ve)
            cog = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100)) % 36000 \
                if speed >= 0.5 else 65535
            out.append(mav.hil_gps_encode(
                t, 3, int(round(math.degrees(r.gps_lat_rad) * 1e7)),
                int(round(math.degrees(r.gps_lon_rad) * 1e7)), int(round(r.gps_alt_m * 1e3)),
                self._eph_cm, self._epv_cm, _u16(speed * 100), _i16(vn * 100), _i16(ve * 100),
                _i16(vd * 100), cog, 10, 0, 0).pack(mav))
        if self._due(mavlink2.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, t, self.core.dt_usec):
            out.append(self._state_message(frame))
        if self.rc_pwm_us and self._due(mavlink2.MAVLINK_MSG_ID_RC_CHANNELS, t, 20000):
            ch = (list(self.rc_pwm_us) + [65535] * 18)[:18]
            out.append(mav.rc_channels_encode(t // 1000 & 0xFFFFFFFF, len(self.rc_pwm_us), *ch,
                                              255).pack(mav))
        return b"".join(out)

    def _state_message(self, frame: Frame) -> bytes:
        s, r = frame.state, frame.sensors
        w, x, y, z = s.quat_body_to_ned_wxyz.tolist()
        an, ae, ad = frame.accel_ned_mps2.tolist()
        ad -= _G0
        # specific force in the airplane body frame: R^T (a - g)
        fx = (1 - 2 * (y * y + z * z)) * an + 2 * (x * y + w * z) * ae + 2 * (x * z - w * y) * ad
        fy = 2 * (x * y - w * z) * an + (1 - 2 * (x * x + z * z)) * ae + 2 * (y * z + w * x) * ad
        fz = 2 * (x * z + w * y) * an + 2 * (y * z - w * x) * ae + (1 - 2 * (x * x + y * y)) * ad
        p, q, rr = s.omega_body_radps.tolist()
        n, e, d = s.position_ned_m.tolist()
        lat = math.degrees(self._home[0] + n * self._scale[0])
        lon = math.degrees(self._home[1] + e * self._scale[1])
        dp = abs(float(r.diff_pressure_Pa))
        rho = 1.225 * (float(r.pressure_Pa) / 101325.0) * (288.15 / float(r.temperature_K))
        k = 1000.0 / _G0  # m/s^2 -> mG
        vn, ve, vd = s.velocity_ned_mps.tolist()
        return self.mav.hil_state_quaternion_encode(
            frame.time_usec, hover_attitude(s.quat_body_to_ned_wxyz).tolist(), rr, q, -p,
            int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((self._home[2] - d) * 1e3)),
            _i16(vn * 100), _i16(ve * 100), _i16(vd * 100), _u16(math.sqrt(2 * dp / 1.225) * 100),
            _u16(math.sqrt(2 * dp / rho) * 100), _i16(fz * k), _i16(fy * k),
            _i16(-fx * k)).pack(self.mav)


def _i16(x: float) -> int:
    return int(min(max(round(x), -32768), 32767))


def _u16(x: float) -> int:
    return int(min(max(round(x), 0), 65535))
