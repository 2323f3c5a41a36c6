"""The IMU: an MPU-6050 on the hip bar, its MuJoCo sensors and its noise model (docs/adapt.md).

    twin = Twin()                       # adds the site and the two sensors to the spec (add_imu_sensors)
    accel, gyro = twin.imu.sample(twin.data)   # m/s^2 specific force and rad/s in the sensor's axes

The sensor sits at the hip bar's centre (the origin of `base_link`, between the two hip joints), its
axes those of the hip bar: x forward, y left, z up (REP 103); at rest it reads +1 g on z and no
rotation. Each sample is MuJoCo's `gyro` and `accelerometer` sensor at that site plus a constant bias
and white noise (InvenSense PS-MPU-6000A-00 rev 3.4, tables 6.1 and 6.2):

- gyro: rate noise density 0.005 deg/s/sqrt(Hz); zero-rate output tolerance +-20 deg/s, the bias
  drawn from a normal distribution with that as 3 sigma;
- accelerometer: noise density 400 ug/sqrt(Hz); zero-g output +-50 mg (x, y), +-80 mg (z), as 3 sigma;
- the noise per sample: density x sqrt(bandwidth) at the firmware's low-pass setting (DLPF_CFG 3:
  44 Hz accel, 42 Hz gyro; the filter's own lag is not modelled).

One seeded generator (`seed`) draws the biases once and the noise per sample, so a run repeats bit
for bit. The same model feeds the emulated chip's MPU-6050 registers (`Imu.feed`, a Lockstep hook) and
twin_node's `sensor_msgs/Imu` (`Imu.covariances`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

G = 9.80665                  # m/s^2 per g (the datasheet's g)
MOUNT_BODY = "base_link"     # the hip bar; its origin is the bar's centre
SITE = "imu_site"
GYRO_SENSOR = "imu_gyro"
ACCEL_SENSOR = "imu_accel"
TEMPERATURE_C = 25.0         # the die temperature reported (TEMP_OUT)


@dataclass(frozen=True)
class ImuNoise:
    """The MPU-6050's noise and bias figures (datasheet tables 6.1, 6.2), SI units."""
    gyro_density: float = math.radians(0.005)       # rad/s/sqrt(Hz)
    accel_density: float = 400e-6 * G               # m/s^2/sqrt(Hz)
    gyro_bandwidth: float = 42.0                    # Hz, DLPF_CFG 3
    accel_bandwidth: float = 44.0
    gyro_bias_3sigma: float = math.radians(20.0)    # rad/s, zero-rate output tolerance
    accel_bias_3sigma: tuple = (0.05 * G, 0.05 * G, 0.08 * G)   # m/s^2, zero-g output

    @property
    def gyro_sigma(self) -> float:
        return self.gyro_density * math.sqrt(self.gyro_bandwidth)

    @property
    def accel_sigma(self) -> float:
        return self.accel_density * math.sqrt(self.accel_bandwidth)


def add_imu_sensors(spec: mujoco.MjSpec) -> bool:
    """Add the IMU's site (at the hip bar's centre) and its gyro and accelerometer sensors to `spec`, once;
    False where the spec has no hip bar body (a rig)."""
    body = next((b for b in spec.bodies if b.name == MOUNT_BODY), None)
    if body is None:
        return False
    if SITE not in {s.name for s in spec.sites}:
        body.add_site(name=SITE, pos=[0.0, 0.0, 0.0], size=[0.004, 0.004, 0.004])
    have = {s.name for s in spec.sensors}
    for name, kind in ((GYRO_SENSOR, mujoco.mjtSensor.mjSENS_GYRO), (ACCEL_SENSOR, mujoco.mjtSensor.mjSENS_ACCELEROMETER)):
        if name not in have:
            spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=SITE)
    return True


class Imu:
    """The sensor model on a compiled model holding add_imu_sensors' sensors: sample(data) -> (accel, gyro)."""

    def __init__(self, model: mujoco.MjModel, seed: int = 0, noise: ImuNoise | None = None,
                 bias: bool = True, noisy: bool = True):
        self.noise = noise or ImuNoise()
        self.seed = int(seed)
        self.with_bias, self.noisy = bool(bias), bool(noisy)
        g, a = model.sensor(GYRO_SENSOR).id, model.sensor(ACCEL_SENSOR).id
        self._g = slice(model.sensor_adr[g], model.sensor_adr[g] + 3)
        self._a = slice(model.sensor_adr[a], model.sensor_adr[a] + 3)
        self.reseed(self.seed)

    def reseed(self, seed: int) -> None:
        """Draw the biases again from `seed` and restart the noise sequence."""
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        n = self.noise
        self.gyro_bias = self.rng.normal(0.0, n.gyro_bias_3sigma / 3, 3) if self.with_bias else np.zeros(3)
        self.accel_bias = (self.rng.normal(0.0, 1.0, 3) * np.asarray(n.accel_bias_3sigma) / 3
                           if self.with_bias else np.zeros(3))

    def truth(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's sensors without bias or noise: (specific force m/s^2, angular velocity rad/s)."""
        return data.sensordata[self._a].copy(), data.sensordata[self._g].copy()

    def sample(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """One reading: (accel m/s^2, gyro rad/s), bias and noise added, in the sensor's axes."""
        a, g = self.truth(data)
        a += self.accel_bias
        g += self.gyro_bias
        if self.noisy:
            a += self.rng.normal(0.0, self.noise.accel_sigma, 3)
            g += self.rng.normal(0.0, self.noise.gyro_sigma, 3)
        return a, g

    def rest_sample(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """A reading of the sensor held still in its pose now: gravity's specific force in its axes, no
        rotation, bias and noise added (the chip's power-on, before the physics runs)."""
        R = data.site(SITE).xmat.reshape(3, 3)
        a = R.T @ np.array([0.0, 0.0, G]) + self.accel_bias
        g = self.gyro_bias.copy()
        if self.noisy:
            a += self.rng.normal(0.0, self.noise.accel_sigma, 3)
            g += self.rng.normal(0.0, self.noise.gyro_sigma, 3)
        return a, g

    def feed(self, chip, data: mujoco.MjData) -> None:
        """One sample into the emulated MPU-6050's data registers (watschel_sim.firmware.Chip)."""
        a, g = self.sample(data)
        chip.imu_sample(a, g, TEMPERATURE_C)

    def covariances(self) -> tuple[list, list]:
        """(angular_velocity_covariance, linear_acceleration_covariance), row-major 3x3, of the noise."""
        gv, av = self.noise.gyro_sigma ** 2, self.noise.accel_sigma ** 2
        return ([gv, 0.0, 0.0, 0.0, gv, 0.0, 0.0, 0.0, gv], [av, 0.0, 0.0, 0.0, av, 0.0, 0.0, 0.0, av])
