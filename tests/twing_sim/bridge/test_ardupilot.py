"""ArduPilot JSON backend against a UDP peer that sends servo packets as ArduPilot SITL does
(libraries/SITL/examples/JSON/readme.md): 16- and 32-channel packets, one JSON line back with
the mandatory fields in the airplane frame, PWM mapping, duplicate frames, garbage, and a
frame_count reset restarting the flight."""

from __future__ import annotations

import contextlib
import json
import socket
import struct
import threading

import numpy as np
import pytest

from twing_sim.bridge.ardupilot import MAGIC_16, MAGIC_32, ArduPilotBridge
from twing_sim.bridge.lockstep import Lockstep
from twing_sim.sim.simulator import Simulator

G0 = 9.80665


@contextlib.contextmanager
def running(database):
    sim = Simulator.from_vehicle("twing", database=database, seed=2, sensors=True)
    core = Lockstep(sim, timeout_s=5.0, freewheel=False)
    bridge = ArduPilotBridge(core, port=0)
    stop = threading.Event()
    thread = threading.Thread(target=bridge.serve, args=(stop,), daemon=True)
    thread.start()
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.settimeout(60.0)
    try:
        yield core, bridge, peer
    finally:
        stop.set()
        thread.join(10.0)
        bridge.close()
        peer.close()


def _packet(count, pwm, rate=400):
    magic = MAGIC_16 if len(pwm) == 16 else MAGIC_32
    return struct.pack(f"<HHI{len(pwm)}H", magic, rate, count, *pwm)


def _exchange(peer, port, count, pwm):
    peer.sendto(_packet(count, pwm), ("127.0.0.1", port))
    data = peer.recvfrom(65536)[0].decode()
    assert data.startswith("\n") and data.endswith("\n")  # framed by newlines
    return json.loads(data)


def test_servo_packets_get_json_with_the_mandatory_fields(database):
    with running(database) as (core, bridge, peer):
        pwm = [1500] * 16
        pwm[2] = pwm[3] = 1000  # throttles idle
        docs = [_exchange(peer, bridge.port, k + 1, pwm) for k in range(50)]
        for d in docs:
            assert set(d) >= {"timestamp", "imu", "position", "velocity", "quaternion"}
            assert set(d["imu"]) == {"gyro", "accel_body"}
            assert len(d["imu"]["gyro"]) == 3 and len(d["quaternion"]) == 4
        np.testing.assert_allclose(np.diff([d["timestamp"] for d in docs]), 0.004, atol=1e-12)
        # airplane frame: at rest on the tail +g along body x (turn-on bias 0.2 m/s^2, 1 sigma)
        np.testing.assert_allclose(docs[-1]["imu"]["accel_body"], [G0, 0, 0], atol=0.8)
        np.testing.assert_allclose(docs[-1]["quaternion"], [np.sqrt(0.5), 0, np.sqrt(0.5), 0],
                                   atol=1e-3)
        pwm32 = pwm + [0] * 16
        pwm32[2] = 2000  # SERVO3 = ThrottleLeft at full: the port propeller
        pwm32[0] = 1700  # SERVO1 = ElevonLeft +0.4: -10 deg (trailing edge up)
        d = _exchange(peer, bridge.port, 51, pwm32)
        assert d["timestamp"] == pytest.approx(51 * 0.004)
        log = core.sim.log()
        np.testing.assert_allclose(log["cmd_throttle"][-1], [1.0, 0.0])
        np.testing.assert_allclose(log["cmd_surfaces_rad"][-1, 0], np.radians(-10.0))


def test_duplicates_garbage_and_restart(database):
    with running(database) as (core, bridge, peer):
        pwm = [1500] * 16
        first = [_exchange(peer, bridge.port, k + 1, pwm) for k in range(20)]
        again = _exchange(peer, bridge.port, 20, pwm)  # re-sent frame: the same reply
        assert again == first[-1] and core.steps == 20
        peer.sendto(b"\x01\x02garbage", ("127.0.0.1", bridge.port))  # ignored, counted
        d = _exchange(peer, bridge.port, 21, pwm)
        assert d["timestamp"] == pytest.approx(21 * 0.004)
        assert core.counters.garbage_bytes == 9
        restart = _exchange(peer, bridge.port, 1, pwm)  # frame_count reset: SITL restarted
        assert restart["timestamp"] == pytest.approx(0.004)  # a new flight from the tail
        np.testing.assert_allclose(restart["position"], first[0]["position"], atol=1e-9)
        assert [e.kind for e in core.events].count("restart") == 1
        log, starts = core.log()
        assert starts == [0, 21] and len(log["t_s"]) == 22  # the first flight is kept
