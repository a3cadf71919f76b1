"""A pymavlink peer that behaves as PX4's simulator_mavlink does (test helper, not a test):
TCP client of the bridge's port, HEARTBEAT + COMMAND_LONG SET_MESSAGE_INTERVAL(115, 5000 us)
on connect, then HIL_ACTUATOR_CONTROLS (mode 129 = custom | armed, flags 1 = lockstep) in reply
to HIL_SENSOR. Every call has a short timeout so a test can never hang."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as mavlink2


class Px4Peer:
    def __init__(self, port: int, host: str = "127.0.0.1", timeout_s: float = 60.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=5.0)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.timeout_s = timeout_s  # the first HIL_SENSOR may wait for numba's cache load
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True
        self.pending: list = []
        self.raw = bytearray()  # every byte received (determinism checks)

    def hello(self) -> None:
        """What PX4 sends on connect (SimulatorMavlink::send_heartbeat: type 0, autopilot
        12 = PX4, base_mode 0 while disarmed; then request_hil_state_quaternion)."""
        self.send(self.mav.heartbeat_encode(mavlink2.MAV_TYPE_GENERIC,
                                            mavlink2.MAV_AUTOPILOT_PX4, 0, 0, 0))
        self.send(self.mav.command_long_encode(
            0, 0, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
            mavlink2.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 5000, 0, 0, 0, 0, 0))

    def send(self, msg) -> None:
        self.sock.sendall(msg.pack(self.mav))

    def actuators(self, controls, time_usec: int = 0, armed: bool = True) -> None:
        mode = 1 | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        self.send(self.mav.hil_actuator_controls_encode(time_usec, list(controls), mode, 1))

    def recv(self, kind: str, timeout_s: float | None = None):
        """The next message of type ``kind`` (others are kept in ``self.pending``), or None
        after ``timeout_s``."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while True:
            for i, m in enumerate(self.pending):
                if m.get_type() == kind:
                    return self.pending.pop(i)
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.sock.settimeout(left)
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                return None
            if not data:
                return None
            self.raw += data
            self.pending += self.mav.parse_buffer(data) or []

    def drain(self, kind: str) -> list:
        out = [m for m in self.pending if m.get_type() == kind]
        self.pending = [m for m in self.pending if m.get_type() != kind]
        return out

    def close(self) -> None:
        self.sock.close()
