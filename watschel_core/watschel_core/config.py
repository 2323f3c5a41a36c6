"""Loader for the robot geometry (config/watschel.yaml) and servo calibration (config/servos.yaml).

Every Watschel package reads lengths, joint limits and pulse calibration through this module,
so no number is typed twice. Errors name the file, the key and what is wrong.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .names import JOINT_NAMES
from .numbers import number
from .share import find_share

GEOMETRY_FILE = "watschel.yaml"
SERVOS_FILE = "servos.yaml"


class ConfigError(ValueError):
    """A configuration file is missing, malformed or holds an invalid value."""


def config_dir() -> Path:
    """Directory holding watschel.yaml and servos.yaml (installed by watschel_core).

    Order: $WATSCHEL_CONFIG_DIR, the repository's config/ (editable installs), the installed
    share directory (colcon: share/watschel_core/config, pip: <prefix>/share/watschel_core/config).
    """
    return find_share("config", "watschel_core", GEOMETRY_FILE, env="WATSCHEL_CONFIG_DIR", error=ConfigError)


def read_yaml(path: str | os.PathLike) -> dict:
    """Read a YAML mapping, with errors that name the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read: {e.strerror or e}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: invalid YAML: {e}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    return data


def get(data: dict, key: str, path, kind=float, positive=False):
    """Look up a dotted key, check its type; errors say file, key and reason."""
    node = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(f"{path}: missing key '{key}'")
        node = node[part]
    if kind in (float, int):
        node = number(node, f"{path}: '{key}'", low=0 if positive else None, low_open=True,
                      integer=kind is int, error=ConfigError)
    elif not isinstance(node, kind):
        raise ConfigError(f"{path}: '{key}' must be a {kind.__name__}, got {node!r}")
    return node


@dataclass(frozen=True)
class Geometry:
    """Link lengths (m), joint limits (rad, JOINT_NAMES order), masses (kg), servo model, sequence bounds."""

    l11: float
    l12: float
    l21: float
    l22: float
    l3: float
    lower: np.ndarray
    upper: np.ndarray
    masses: dict = field(default_factory=dict)
    max_torque: float = 0.2
    max_speed: float = math.radians(50)
    max_keyframes: int = 128
    max_dt: float = math.inf  # s, longest time from one keyframe to the next (sequence.max_dt)
    joint_names: tuple = JOINT_NAMES
    source: str = ""


def load_geometry(path: str | os.PathLike | None = None) -> Geometry:
    path = Path(path) if path is not None else config_dir() / GEOMETRY_FILE
    data = read_yaml(path)
    links = {k: get(data, f"links.{k}", path, positive=True) for k in ("l11", "l12", "l21", "l22", "l3")}
    lower, upper = [], []
    joints = get(data, "joints", path, kind=dict)
    unknown = set(joints) - set(JOINT_NAMES)
    if unknown:
        raise ConfigError(f"{path}: 'joints' has unknown joint(s) {sorted(unknown)}; expected {list(JOINT_NAMES)}")
    for name in JOINT_NAMES:
        lo = get(data, f"joints.{name}.lower", path)
        hi = get(data, f"joints.{name}.upper", path)
        if not lo < hi:
            raise ConfigError(f"{path}: 'joints.{name}': lower ({lo}) must be < upper ({hi})")
        if not (-math.pi / 2 < lo and hi < math.pi / 2):
            raise ConfigError(f"{path}: 'joints.{name}': limits must lie inside (-pi/2, pi/2)")
        lower.append(lo)
        upper.append(hi)
    masses = {k: get(data, f"masses.{k}", path, positive=True) for k in get(data, "masses", path, kind=dict)}
    return Geometry(
        **links,
        lower=np.array(lower),
        upper=np.array(upper),
        masses=masses,
        max_torque=get(data, "servo_model.max_torque", path, positive=True),
        max_speed=get(data, "servo_model.max_speed", path, positive=True),
        max_keyframes=get(data, "sequence.max_keyframes", path, kind=int, positive=True),
        max_dt=get(data, "sequence.max_dt", path, positive=True),
        source=str(path),
    )


@dataclass(frozen=True)
class ServoCalibration:
    """Linear joint angle <-> integer pulse width (µs) map per joint, JOINT_NAMES order."""

    angle_a: np.ndarray
    pulse_a: np.ndarray
    angle_b: np.ndarray
    pulse_b: np.ndarray
    pulse_min: np.ndarray
    pulse_max: np.ndarray
    frame_period: float
    joint_names: tuple = JOINT_NAMES
    source: str = ""

    @property
    def us_per_rad(self) -> np.ndarray:
        return (self.pulse_b - self.pulse_a) / (self.angle_b - self.angle_a)

    def to_pulse_float(self, angles) -> np.ndarray:
        """Pulse widths (µs, not rounded) for joint angles (..., 4)."""
        angles = np.asarray(angles, dtype=float)
        return self.pulse_a + (angles - self.angle_a) * self.us_per_rad

    def to_pulse(self, angles) -> np.ndarray:
        """Integer pulse widths (µs) for joint angles (..., 4); ValueError past the hard limits."""
        p = np.rint(self.to_pulse_float(angles)).astype(np.int64)
        bad = (p < self.pulse_min) | (p > self.pulse_max)
        if np.any(bad):
            idx = np.argwhere(bad)[0]
            j = int(idx[-1])
            raise ValueError(
                f"pulse {int(p[tuple(idx)])} us for {self.joint_names[j]} at index {tuple(int(i) for i in idx[:-1])} "
                f"is outside its hard limits [{int(self.pulse_min[j])}, {int(self.pulse_max[j])}] us")
        return p

    def to_angle(self, pulses) -> np.ndarray:
        """Joint angles (rad) for pulse widths (..., 4)."""
        pulses = np.asarray(pulses, dtype=float)
        return self.angle_a + (pulses - self.pulse_a) / self.us_per_rad

    def grid(self, joint: int) -> np.ndarray:
        """Every integer pulse of a joint's hard range, as joint angles (rad), ascending in angle."""
        p = np.arange(self.pulse_min[joint], self.pulse_max[joint] + 1, dtype=float)
        a = self.angle_a[joint] + (p - self.pulse_a[joint]) / self.us_per_rad[joint]
        return np.sort(a)


def load_servos(path: str | os.PathLike | None = None) -> ServoCalibration:
    path = Path(path) if path is not None else config_dir() / SERVOS_FILE
    data = read_yaml(path)
    servos = get(data, "servos", path, kind=dict)
    unknown = set(servos) - set(JOINT_NAMES)
    if unknown:
        raise ConfigError(f"{path}: 'servos' has unknown joint(s) {sorted(unknown)}; expected {list(JOINT_NAMES)}")
    cols = {k: [] for k in ("angle_a", "pulse_a", "angle_b", "pulse_b", "pulse_min", "pulse_max")}
    for name in JOINT_NAMES:
        for k in cols:
            kind = int if k.startswith("pulse") else float
            cols[k].append(get(data, f"servos.{name}.{k}", path, kind=kind, positive=kind is int))
        if cols["angle_a"][-1] == cols["angle_b"][-1]:
            raise ConfigError(f"{path}: 'servos.{name}': angle_a and angle_b must differ")
        if cols["pulse_a"][-1] == cols["pulse_b"][-1]:
            raise ConfigError(f"{path}: 'servos.{name}': pulse_a and pulse_b must differ")
        if not cols["pulse_min"][-1] < cols["pulse_max"][-1]:
            raise ConfigError(f"{path}: 'servos.{name}': pulse_min must be < pulse_max")
    arrays = {k: np.array(v, dtype=float) for k, v in cols.items()}
    return ServoCalibration(**arrays, frame_period=get(data, "frame_period", path, positive=True), source=str(path))
