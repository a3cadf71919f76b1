"""Sensor configuration of a vehicle: the ``[sensors]`` table of a vehicle file.

One frozen dataclass per sensor (noise, bias, rate and latency; SI units, keys carry them) and
:class:`SensorConfig` holding one of each. Every field has a documented default (a small-UAV
autopilot), so a vehicle file gives only the keys it overrides and an absent ``[sensors]`` table
is all defaults; the content hash sees the values, not whether the file spelled them.

Vehicle layer, with ``twing_sim.vehicle.model`` (which re-exports these names): imports
only the stdlib-only validation helpers of ``twing_sim.vehicle.validation`` from the project.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from twing_sim.vehicle.validation import Table, read_dataclass

__all__ = [
    "AccelerometerConfig", "AirspeedConfig", "BarometerConfig", "GpsConfig", "GyroConfig",
    "MagnetometerConfig", "SensorConfig", "read_sensors",
]


@dataclass(frozen=True)
class AccelerometerConfig:
    """3-axis accelerometer. Defaults: ADIS16448-class MEMS values, as PX4's SITL Gazebo
    IMU plugin uses them (noise 2 x 2e-3, bias walk 2 x 3e-3, tau 300 s, turn-on 20 mg)."""

    noise_density_mps2_per_rtHz: float = 4.0e-3
    bias_sigma_mps2: float = 0.196
    bias_random_walk_mps3_per_rtHz: float = 6.0e-3
    bias_correlation_time_s: float = 300.0
    rate_hz: float = 250.0
    latency_s: float = 0.0


@dataclass(frozen=True)
class GyroConfig:
    """3-axis rate gyro. Defaults as PX4's SITL Gazebo IMU plugin (ADIS16448): noise
    2 x 35 deg/h/rtHz, bias walk 2 x 4 deg/h^2/rtHz (in rad), tau 1000 s, turn-on 0.5 deg/s."""

    noise_density_radps_per_rtHz: float = 3.3937e-4
    bias_sigma_radps: float = 8.7266e-3
    bias_random_walk_radps2_per_rtHz: float = 3.8785e-5
    bias_correlation_time_s: float = 1000.0
    rate_hz: float = 250.0
    latency_s: float = 0.0


@dataclass(frozen=True)
class MagnetometerConfig:
    """3-axis magnetometer (tesla; 1 gauss = 1e-4 T). Defaults as PX4's SITL Gazebo
    magnetometer plugin: 0.4 mG/rtHz, walk 6.4 uG, tau 600 s, 100 Hz; residual hard-iron
    bias after calibration 10 mG (1e-6 T, 1 sigma)."""

    noise_density_T_per_rtHz: float = 4.0e-8
    bias_sigma_T: float = 1.0e-6
    bias_random_walk_T_per_rts: float = 6.4e-10
    bias_correlation_time_s: float = 600.0
    rate_hz: float = 100.0
    latency_s: float = 0.0


@dataclass(frozen=True)
class BarometerConfig:
    """Static-pressure sensor (MS5611 class: 1.2 Pa RMS at the highest oversampling; 1.5 Pa
    with installation noise ~ 0.13 m; slow offset 10 Pa ~ 0.8 m, tau 300 s), 50 Hz."""

    noise_std_Pa: float = 1.5
    bias_sigma_Pa: float = 10.0
    bias_correlation_time_s: float = 300.0
    rate_hz: float = 50.0
    latency_s: float = 0.0


@dataclass(frozen=True)
class AirspeedConfig:
    """Differential-pressure (pitot) sensor (MS4525DO class): 1 Pa noise, 2 Pa residual
    offset after the zero calibration, 50 Hz, 10 ms tube/filter lag."""

    noise_std_Pa: float = 1.0
    bias_sigma_Pa: float = 2.0
    rate_hz: float = 50.0
    latency_s: float = 0.01


@dataclass(frozen=True)
class GpsConfig:
    """GNSS receiver (u-blox M8 class, open sky): position error 0.8 m horizontal, 1.5 m
    vertical (1 sigma), a first-order Gauss-Markov process of correlation time 60 s (the
    slowly wandering error of a real receiver, as PX4's SITL Gazebo GPS plugin models it with
    its 60 s correlation time) plus 0.02 m white noise per fix; velocity 0.1 m/s white noise;
    5 Hz (the HIL_GPS rate of the SITL bridge), 0.1 s latency."""

    horizontal_std_m: float = 0.8
    vertical_std_m: float = 1.5
    position_correlation_time_s: float = 60.0
    position_white_std_m: float = 0.02
    velocity_std_mps: float = 0.1
    rate_hz: float = 5.0
    latency_s: float = 0.1


@dataclass(frozen=True)
class SensorConfig:
    """Noise, bias, rate and latency of every sensor (defaults: a small-UAV autopilot)."""

    accelerometer: AccelerometerConfig = field(default_factory=AccelerometerConfig)
    gyro: GyroConfig = field(default_factory=GyroConfig)
    magnetometer: MagnetometerConfig = field(default_factory=MagnetometerConfig)
    barometer: BarometerConfig = field(default_factory=BarometerConfig)
    airspeed: AirspeedConfig = field(default_factory=AirspeedConfig)
    gps: GpsConfig = field(default_factory=GpsConfig)


_SENSOR_TYPES = {"accelerometer": AccelerometerConfig, "gyro": GyroConfig,
                 "magnetometer": MagnetometerConfig, "barometer": BarometerConfig,
                 "airspeed": AirspeedConfig, "gps": GpsConfig}


def read_sensors(t: Table | None) -> SensorConfig:
    """The ``[sensors]`` table (``None``: absent, all defaults). Sub-tables are the fields of
    :class:`SensorConfig`; unknown sub-tables or keys fail naming the key path. Rates and
    correlation times must be > 0, every other value >= 0."""
    if t is None:
        return SensorConfig()
    t.allow((), tuple(_SENSOR_TYPES))
    return SensorConfig(**{name: read_dataclass(t.table(name, None), cls, _positive_sensor_key)
                           for name, cls in _SENSOR_TYPES.items()})


def _positive_sensor_key(key: str) -> bool:
    return key.endswith("_hz") or key.endswith("correlation_time_s")
