"""Loader for the LIP parameter files (config/lip_paper.yaml, config/lip_kajita.yaml).

The files are ROS 2 parameter files (``/**: ros__parameters: ...``) so that lip_node reads
them with ``--params-file``; the CLI and the library read the same file through this module.
Errors name the file, the key and what is wrong. No rclpy here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields, replace
from pathlib import Path

from watschel_core.config import ConfigError, config_dir, read_yaml
from watschel_core.numbers import flag, number

from . import lip


class LipConfigError(ConfigError):
    """A LIP parameter file or parameter value is missing, malformed or invalid."""


@dataclass(frozen=True)
class LipConfig:
    """Every parameter of a LIP plan and of its mapping to Watschel (SI or plan units)."""

    t_sup: float
    z_c: float
    step_x: tuple
    step_y: tuple
    g: float = lip.G
    a: float = 10.0
    b: float = 1.0
    com: tuple = (0.0, 0.0)
    com_velocity: tuple = (0.0, 0.0)
    foot: tuple = (0.0, 0.0)
    frame_id: str = "lip"
    stop_at_end: bool = True        # False: the walk continues with the last step repeated (eq. L4)
    hip_z: float = 0.08             # m, mapping.hip_z
    keyframes_per_phase: int = 2    # mapping.keyframes_per_phase
    time_scale: float = 0.0         # mapping.time_scale, 0 = sqrt(hip_z / z_c)
    x_scale: float = 0.0            # mapping.x_scale, m per plan unit along x, 0 = hip_z / z_c
    reported_step_x: tuple = ()     # reported.step_x_modified: a publication's s_x*, for comparison
    reported_step_y: tuple = ()     # reported.step_y_modified
    source: str = ""

    def plan(self) -> lip.LipPlan:
        try:
            return lip.plan(self.step_x, self.step_y, self.t_sup, self.z_c, a=self.a, b=self.b,
                            com=self.com, com_velocity=self.com_velocity, foot=self.foot,
                            g=self.g, stop_at_end=self.stop_at_end)
        except ValueError as e:
            raise LipConfigError(f"{self.source or 'parameters'}: {e}") from None

    def task_keyframes(self, geometry=None, servos=None, method="grid"):
        """The plan mapped to Watschel task-space keyframes (watschel_lip.mapping)."""
        from .mapping import to_task_keyframes

        return to_task_keyframes(self.plan(), geometry, hip_z=self.hip_z,
                                 keyframes_per_phase=self.keyframes_per_phase,
                                 time_scale=self.time_scale, x_scale=self.x_scale,
                                 method=method, servos=servos)

    def with_values(self, **values) -> "LipConfig":
        """A copy with some parameters replaced (flat names as in PARAMETERS), validated."""
        cfg = replace(self, **{_FIELD[k]: v for k, v in values.items()})
        return validate(cfg)


# Parameter name (as in the YAML / ROS parameter) -> kind, LipConfig field.
PARAMETERS = {
    "t_sup": ("float", "t_sup"),
    "z_c": ("float", "z_c"),
    "g": ("float", "g"),
    "a": ("float", "a"),
    "b": ("float", "b"),
    "step_x": ("float_list", "step_x"),
    "step_y": ("float_list", "step_y"),
    "com": ("pair", "com"),
    "com_velocity": ("pair", "com_velocity"),
    "foot": ("pair", "foot"),
    "frame_id": ("str", "frame_id"),
    "stop_at_end": ("bool", "stop_at_end"),
    "mapping.hip_z": ("float", "hip_z"),
    "mapping.keyframes_per_phase": ("int", "keyframes_per_phase"),
    "mapping.time_scale": ("float", "time_scale"),
    "mapping.x_scale": ("float", "x_scale"),
    "reported.step_x_modified": ("optional_list", "reported_step_x"),
    "reported.step_y_modified": ("optional_list", "reported_step_y"),
}
REQUIRED = ("t_sup", "z_c", "step_x", "step_y")
_FIELD = {k: v[1] for k, v in PARAMETERS.items()}
_FIELD.update({f.name: f.name for f in fields(LipConfig)})


def _flatten(node, prefix=""):
    out = {}
    for key, value in node.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _convert(path, name, kind, value):
    where = f"{path}: '{name}'"
    if kind in ("float", "int"):
        return number(value, where, integer=kind == "int", error=LipConfigError)
    if kind == "bool":
        return flag(value, where, error=LipConfigError)
    if kind == "str":
        if not isinstance(value, str) or not value:
            raise LipConfigError(f"{where} must be a non-empty string, got {value!r}")
        return value
    if kind == "optional_list" and value is None:
        return ()
    if not isinstance(value, (list, tuple)):
        raise LipConfigError(f"{where} must be a list of numbers, got {value!r}")
    items = []
    for i, v in enumerate(value):
        items.append(number(v, f"{where}[{i}]", error=LipConfigError))
    if kind == "pair" and len(items) != 2:
        raise LipConfigError(f"{where} must be a pair [x, y], got {len(items)} values")
    if kind == "float_list" and not items:
        raise LipConfigError(f"{where} must hold at least one step")
    return tuple(items)


def from_parameters(params: dict, source: str = "parameters") -> LipConfig:
    """LipConfig from a flat dict {parameter name: value} (names as in PARAMETERS)."""
    unknown = sorted(set(params) - set(PARAMETERS))
    if unknown:
        raise LipConfigError(f"{source}: unknown parameter(s) {unknown}; known: {sorted(PARAMETERS)}")
    missing = [k for k in REQUIRED if k not in params]
    if missing:
        raise LipConfigError(f"{source}: missing parameter(s) {missing}")
    values = {PARAMETERS[k][1]: _convert(source, k, PARAMETERS[k][0], v) for k, v in params.items()}
    return validate(LipConfig(source=source, **values))


def validate(cfg: LipConfig) -> LipConfig:
    """Check the values together (lengths of the step lists, signs); returns cfg."""
    src = cfg.source or "parameters"
    if len(cfg.step_x) != len(cfg.step_y):
        raise LipConfigError(f"{src}: 'step_x' has {len(cfg.step_x)} steps but 'step_y' has "
                             f"{len(cfg.step_y)}: the step lists must have the same length")
    for key, reported in (("reported.step_x_modified", cfg.reported_step_x),
                          ("reported.step_y_modified", cfg.reported_step_y)):
        if reported and len(reported) != len(cfg.step_x):
            raise LipConfigError(f"{src}: '{key}' has {len(reported)} values for "
                                 f"{len(cfg.step_x)} steps")
    number(cfg.hip_z, f"{src}: 'mapping.hip_z'", low=0, low_open=True, unit="m", error=LipConfigError)
    number(cfg.keyframes_per_phase, f"{src}: 'mapping.keyframes_per_phase'", low=1, integer=True,
           error=LipConfigError)
    number(cfg.time_scale, f"{src}: 'mapping.time_scale'", low=0, error=LipConfigError)
    number(cfg.x_scale, f"{src}: 'mapping.x_scale'", low=0, error=LipConfigError)
    cfg.plan()  # every LIP parameter check (t_sup, z_c, a, b, g and their ranges) lives in lip.plan
    return cfg


def default_config(name: str = "lip_paper.yaml") -> Path:
    """config/<name> beside watschel.yaml (watschel_core.config.config_dir: every config file is
    installed there)."""
    return config_dir() / name


def load_config(path: str | os.PathLike | None = None) -> LipConfig:
    """Read a LIP parameter file (None: config/lip_paper.yaml); its parameters sit under
    ``/**: ros__parameters:`` (or any single node name), or at the top level."""
    path = default_config() if path is None else Path(path)
    try:
        data = read_yaml(path)
    except ConfigError as e:
        raise LipConfigError(str(e)) from None
    if len(data) == 1:
        (node_name, node), = data.items()
        if isinstance(node, dict) and "ros__parameters" in node:
            data = node["ros__parameters"]
            if not isinstance(data, dict):
                raise LipConfigError(f"{path}: '{node_name}.ros__parameters' must be a mapping")
    return from_parameters(_flatten(data), source=str(path))
