"""Gait files (config/gaits/*.yaml): keyframes in IK variables, timing profiles, cycle structure."""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from watschel_core.config import ConfigError, Geometry, ServoCalibration, config_dir, load_geometry, read_yaml
from watschel_core.names import POSE_NAMES
from watschel_core.sequence import KeyframeSequence
from watschel_ik.kinematics import UnreachableError, inverse


class GaitError(ConfigError):
    """A gait file that does not load, or a keyframe the robot cannot reach."""


@dataclass(frozen=True)
class Gait:
    name: str
    keyframes: dict            # name -> np.ndarray (4,) [hip_z, alpha, stepp_diff_1, stepp_diff_2]
    start: tuple
    cycle: tuple
    end: tuple
    cycles: int
    profiles: dict             # profile -> {keyframe name: duration s}
    source: str = ""
    raw: dict = field(default_factory=dict, repr=False)

    def order(self, cycles: int | None = None) -> list[str]:
        """Keyframe names in playback order: start, cycle x cycles, end."""
        n = self.cycles if cycles is None else cycles
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise GaitError(f"cycles must be an integer >= 0, got {n!r}")
        return list(self.start) + list(self.cycle) * int(n) + list(self.end)

    def task_sequence(self, profile: str, cycles: int | None = None) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """(times (N,) s, poses (N, 4) in IK variables, keyframe names) for a timing profile."""
        if profile not in self.profiles:
            raise GaitError(f"{self.source}: no timing profile '{profile}'; have {sorted(self.profiles)}")
        names = self.order(cycles)
        durations = self.profiles[profile]
        times = np.cumsum([durations[n] for n in names])
        poses = np.array([self.keyframes[n] for n in names]).reshape(len(names), 4)
        return times, poses, names

    def joint_poses(self, geometry: Geometry | None = None, method: str = "grid",
                    servos: ServoCalibration | None = None) -> dict:
        """Joint angles (4,) per keyframe name; GaitError naming the keyframe if one is out of reach."""
        g = geometry or load_geometry()
        names = list(self.keyframes)
        poses = np.array([self.keyframes[n] for n in names])
        try:
            q = inverse(poses, g, method=method, servos=servos)
        except UnreachableError as e:
            k = e.index[0] if e.index else 0
            raise GaitError(f"{self.source}: keyframe '{names[k]}' is unreachable: {e}") from None
        return dict(zip(names, q))

    def joint_sequence(self, profile: str, cycles: int | None = None, geometry: Geometry | None = None,
                       method: str = "grid", servos: ServoCalibration | None = None) -> KeyframeSequence:
        """The joint-space KeyframeSequence of this gait for a timing profile (validated)."""
        g = geometry or load_geometry()
        times, _, names = self.task_sequence(profile, cycles)
        q = self.joint_poses(g, method, servos)
        seq = KeyframeSequence(times, np.array([q[n] for n in names]), names=names)
        return seq.validate(g)


def gait_path(name_or_path: str | os.PathLike) -> Path:
    """A gait file path; a bare name like 'paper' means config/gaits/paper.yaml."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    return config_dir() / "gaits" / f"{p}.yaml"


def _names(data, key, path, keyframes):
    value = data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise GaitError(f"{path}: 'sequence.{key}' must be a list of keyframe names")
    for v in value:
        if v not in keyframes:
            raise GaitError(f"{path}: 'sequence.{key}' names unknown keyframe '{v}'")
    return tuple(value)


def load_gait(path: str | os.PathLike) -> Gait:
    """Load and validate a gait file; GaitError names the file, key and reason."""
    path = gait_path(path)
    try:
        data = read_yaml(path)
    except ConfigError as e:
        raise GaitError(str(e)) from None
    kfs = data.get("keyframes")
    if not isinstance(kfs, dict) or not kfs:
        raise GaitError(f"{path}: 'keyframes' must be a non-empty mapping of name -> IK variables")
    keyframes = {}
    for name, values in kfs.items():
        if not isinstance(values, dict):
            raise GaitError(f"{path}: 'keyframes.{name}' must map {list(POSE_NAMES)} to numbers")
        extra = set(values) - set(POSE_NAMES)
        if extra:
            raise GaitError(f"{path}: 'keyframes.{name}' has unknown key(s) {sorted(extra)}; expected {list(POSE_NAMES)}")
        row = []
        for var in POSE_NAMES:
            v = values.get(var)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise GaitError(f"{path}: 'keyframes.{name}.{var}' must be a finite number, got {v!r}")
            row.append(float(v))
        keyframes[str(name)] = np.array(row)
    seq = data.get("sequence")
    if not isinstance(seq, dict):
        raise GaitError(f"{path}: 'sequence' must be a mapping with start, cycle, end, cycles")
    start, cycle, end = (_names(seq, k, path, keyframes) for k in ("start", "cycle", "end"))
    if not start + cycle + end:
        raise GaitError(f"{path}: 'sequence' plays no keyframe")
    cycles = seq.get("cycles", 1)
    if isinstance(cycles, bool) or not isinstance(cycles, int) or cycles < 0:
        raise GaitError(f"{path}: 'sequence.cycles' must be an integer >= 0, got {cycles!r}")
    profs = data.get("profiles")
    if not isinstance(profs, dict) or not profs:
        raise GaitError(f"{path}: 'profiles' must map profile names to segment durations")
    used = set(start + cycle + end)
    profiles = {}
    for pname, prof in profs.items():
        durs = prof.get("durations") if isinstance(prof, dict) else None
        if not isinstance(durs, dict):
            raise GaitError(f"{path}: 'profiles.{pname}.durations' must map keyframe names to seconds")
        for k in durs:
            if k not in keyframes:
                raise GaitError(f"{path}: 'profiles.{pname}.durations' names unknown keyframe '{k}'")
        for k in sorted(used):
            v = durs.get(k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise GaitError(f"{path}: 'profiles.{pname}.durations.{k}' must be a duration > 0 s, got {v!r}")
        profiles[str(pname)] = {k: float(v) for k, v in durs.items()}
    return Gait(name=str(data.get("name", path.stem)), keyframes=keyframes, start=start, cycle=cycle, end=end,
                cycles=cycles, profiles=profiles, source=str(path), raw=data)
