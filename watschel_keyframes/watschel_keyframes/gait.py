"""Gait files (config/gaits/*.yaml): keyframes in IK variables, timing profiles, cycle structure.

A gait plays its `start` keyframes once, its `cycle` `cycles` times, its `end` once. A timing
profile gives, per keyframe, the segment duration (s) to move into it from the previous one; the
time at which keyframe k is reached is the cumulative sum of the durations up to k (`Gait.times`).
Every timing computation (times, cycle and start durations, cycles for a duration) lives here.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from watschel_core.config import ConfigError, Geometry, ServoCalibration, config_dir, load_geometry, read_yaml
from watschel_core.names import POSE_NAMES
from watschel_core.numbers import number
from watschel_core.sequence import KeyframeSequence, SequenceError, check_count
from watschel_ik.kinematics import UnreachableError, inverse

# The gait every CLI, node, launch file and the demo play when none is named: the waddle (config/gaits/waddle.yaml,
# docs/walk.md "The waddle gait"), whose speed_<S> profiles meet the twin's constraints at 400 and 600 deg/s. The
# paper's keyframes (paper.yaml) lift no foot at any servo speed under them; name them with --gait paper.
DEFAULT_GAIT = "waddle"
MAX_ORDER = 1_000_000  # keyframes one playback order may list: refuses absurd cycle counts before a list is built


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

    # ------------------------------------------------------------------ structure
    def count(self, cycles: int | None = None, end: bool = True) -> int:
        """Keyframes played with `cycles` cycles (default: the file's), without building the list."""
        n = self._cycles(cycles)
        return len(self.start) + len(self.cycle) * n + (len(self.end) if end else 0)

    def order(self, cycles: int | None = None, end: bool = True) -> list[str]:
        """Keyframe names in playback order: start, cycle x cycles, end (unless end=False).

        GaitError, before anything is built, if that is more than MAX_ORDER keyframes.
        """
        n = self._cycles(cycles)
        count = self.count(n, end)
        if count > MAX_ORDER:
            raise GaitError(f"{self.source or self.name}: {n} cycles play {count} keyframes, more than the "
                            f"{MAX_ORDER} a playback order may list")
        return list(self.start) + list(self.cycle) * n + (list(self.end) if end else [])

    def _cycles(self, cycles) -> int:
        n = self.cycles if cycles is None else cycles
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise GaitError(f"cycles must be an integer >= 0, got {n!r}")
        return int(n)

    # ------------------------------------------------------------------ timing
    def durations(self, profile: str) -> dict:
        """{keyframe name: segment duration s} of a timing profile; GaitError naming the profiles there are."""
        if profile not in self.profiles:
            raise GaitError(f"{self.source or self.name}: no timing profile '{profile}'; have {sorted(self.profiles)}")
        return self.profiles[profile]

    def times(self, profile: str, cycles: int | None = None, names=None) -> np.ndarray:
        """Keyframe times (s) of `names` (default: the playback order with `cycles`) played from t = 0:
        the cumulative sum of their segment durations."""
        d = self.durations(profile)
        names = self.order(cycles) if names is None else names
        return np.cumsum([d[n] for n in names])

    def cycle_duration(self, profile: str) -> float:
        """Seconds one cycle takes."""
        d = self.durations(profile)
        return float(sum(d[n] for n in self.cycle))

    def start_duration(self, profile: str) -> float:
        """Seconds the start keyframes take."""
        d = self.durations(profile)
        return float(sum(d[n] for n in self.start))

    def end_duration(self, profile: str) -> float:
        """Seconds the end keyframes take."""
        d = self.durations(profile)
        return float(sum(d[n] for n in self.end))

    def duration(self, profile: str, cycles: int | None = None, end: bool = True) -> float:
        """Seconds the playback order with `cycles` takes, computed without building it."""
        n = self._cycles(cycles)
        try:
            repeated = n * self.cycle_duration(profile)
        except OverflowError:  # more cycles than a float holds
            repeated = math.inf
        return self.start_duration(profile) + repeated + (self.end_duration(profile) if end else 0.0)

    def cycles_for(self, duration: float, profile: str) -> int:
        """Cycles needed so that the start and the cycles cover `duration` s (0 if the start alone does)."""
        duration = number(duration, "duration", low=0, error=GaitError)
        c = self.cycle_duration(profile)
        if not c > 0:
            raise GaitError(f"{self.source or self.name}: profile '{profile}' has an empty cycle")
        return max(0, int(math.ceil((duration - self.start_duration(profile)) / c - 1e-9)))

    def with_profile(self, name: str, durations: dict) -> "Gait":
        """A copy of this gait with timing profile `name` set to `durations` (checked like a gait file's)."""
        profiles = dict(self.profiles)
        profiles[str(name)] = _durations(durations, self.source or self.name, f"profiles.{name}.durations",
                                         self.keyframes, self._used())
        return replace(self, profiles=profiles)

    def _used(self) -> set:
        return set(self.start + self.cycle + self.end)

    # ------------------------------------------------------------------ sequences
    def task_sequence(self, profile: str, cycles: int | None = None,
                      geometry: Geometry | None = None) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """(times (N,) s, poses (N, 4) in IK variables, keyframe names) for a timing profile.

        One sequence: at most `geometry.max_keyframes` keyframes (the firmware's capacity), checked first.
        """
        self.durations(profile)
        n = self._cycles(cycles)
        try:
            check_count(self.count(n), (geometry or load_geometry()).max_keyframes,
                        f"{self.source or self.name}: gait '{self.name}' with {n} cycle(s)")
        except SequenceError as e:
            raise GaitError(str(e)) from None
        names = self.order(n)
        poses = np.array([self.keyframes[n] for n in names]).reshape(len(names), 4)
        return self.times(profile, names=names), poses, names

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
        times, _, names = self.task_sequence(profile, cycles, g)
        q = self.joint_poses(g, method, servos)
        seq = KeyframeSequence(times, np.array([q[n] for n in names]), names=names)
        return seq.validate(g)


def gait_path(name_or_path: str | os.PathLike) -> Path:
    """A gait file path; a bare name like 'waddle' means config/gaits/waddle.yaml."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    return config_dir() / "gaits" / f"{p}.yaml"


# ---------------------------------------------------------------------- loading
def _names(data, key, path, keyframes):
    value = data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise GaitError(f"{path}: 'sequence.{key}' must be a list of keyframe names")
    for v in value:
        if v not in keyframes:
            raise GaitError(f"{path}: 'sequence.{key}' names unknown keyframe '{v}'")
    return tuple(value)


def _keyframes(kfs, path) -> dict:
    if not isinstance(kfs, dict) or not kfs:
        raise GaitError(f"{path}: 'keyframes' must be a non-empty mapping of name -> IK variables")
    keyframes = {}
    for name, values in kfs.items():
        if not isinstance(values, dict):
            raise GaitError(f"{path}: 'keyframes.{name}' must map {list(POSE_NAMES)} to numbers")
        extra = set(values) - set(POSE_NAMES)
        if extra:
            raise GaitError(f"{path}: 'keyframes.{name}' has unknown key(s) {sorted(extra)}; expected {list(POSE_NAMES)}")
        keyframes[str(name)] = np.array([number(values.get(var), f"{path}: 'keyframes.{name}.{var}'", error=GaitError)
                                         for var in POSE_NAMES])
    return keyframes


def _durations(durs, path, key: str, keyframes, used) -> dict:
    """{keyframe: seconds} of `key` checked: known keyframes, a finite duration > 0 s for every played one."""
    if not isinstance(durs, dict):
        raise GaitError(f"{path}: '{key}' must map keyframe names to seconds")
    for k in durs:
        if k not in keyframes:
            raise GaitError(f"{path}: '{key}' names unknown keyframe '{k}'")
    for k in sorted(used):
        number(durs.get(k), f"{path}: '{key}.{k}'", low=0, low_open=True, error=GaitError)
    return {str(k): number(v, f"{path}: '{key}.{k}'", error=GaitError) for k, v in durs.items()}


def _profiles(profs, path, keyframes, used) -> dict:
    if not isinstance(profs, dict) or not profs:
        raise GaitError(f"{path}: 'profiles' must map profile names to segment durations")
    return {str(p): _durations(prof.get("durations") if isinstance(prof, dict) else None,
                               path, f"profiles.{p}.durations", keyframes, used)
            for p, prof in profs.items()}


def load_gait(path: str | os.PathLike) -> Gait:
    """Load and validate a gait file; GaitError names the file, key and reason."""
    path = gait_path(path)
    try:
        data = read_yaml(path)
    except ConfigError as e:
        raise GaitError(str(e)) from None
    keyframes = _keyframes(data.get("keyframes"), path)
    seq = data.get("sequence")
    if not isinstance(seq, dict):
        raise GaitError(f"{path}: 'sequence' must be a mapping with start, cycle, end, cycles")
    start, cycle, end = (_names(seq, k, path, keyframes) for k in ("start", "cycle", "end"))
    if not start + cycle + end:
        raise GaitError(f"{path}: 'sequence' plays no keyframe")
    cycles = number(seq.get("cycles", 1), f"{path}: 'sequence.cycles'", low=0, integer=True, error=GaitError)
    profiles = _profiles(data.get("profiles"), path, keyframes, set(start + cycle + end))
    return Gait(name=str(data.get("name", path.stem)), keyframes=keyframes, start=start, cycle=cycle, end=end,
                cycles=cycles, profiles=profiles, source=str(path), raw=data)
