"""One episode as a plain task, its outcome as a plain dict, the robustness set and the constraints.

    from watschel_sim.episodes import EpisodeTask, run_episode, load_robustness
    rob = load_robustness()                                   # config/robustness.yaml
    task = EpisodeTask("config/gaits/paper.yaml", durations, perturbation=rob.twins()[3], servo_speed_deg_s=200)
    out = run_episode(task)   # {"distance_m", "fell", "reach_min", "clearance_min_m", "single_support_fraction", ...}
    rob.constraints.violation([out, ...])                     # 0 and feasible: every constraint met on every twin

`run_episode` is a top-level function of a small frozen dataclass (picklable), so any executor can map it
(watschel_sim.executor: local processes or Ray tasks; tune.ConstrainedEvaluator, `watschel-sim robustness`).
It records the whole run (reach and step clearance need it), unlike batch.Outcome. A worker process keeps the twins and
gaits it built (`_TWINS`, `_GAITS`); a reused twin is reset before each episode, so results do not depend
on which worker ran which task (tested through the tuner).

The constraints (issue 11 item 5, docs/walk.md "Tuning per servo speed"): every tuned segment lasts at least
`min_segment_frames` servo frames; on every twin of the robustness set the episode does not fall, every
commanded segment reaches `reach_min` of its joint travel (walk.keyframe_reach), the swing foot clears the
floor by `clearance_min_m` in every step (walk.foot_clearance, walk.lean_steps) and the distance is > 0.
"""
from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from watschel_core.config import ConfigError, config_dir, get, load_servos, read_yaml
from watschel_keyframes.gait import load_gait

from .model import load_twin_config
from .walk import (
    EPISODE_S,
    MAX_EPISODE_S,
    Perturbation,
    WalkResult,
    cycle_start_times,
    foot_clearance,
    keyframe_reach,
    perturbed_twin,
    play_gait,
    standing_height,
    sweep_servo,
)

ROBUSTNESS_FILE = "robustness.yaml"
TWIN_MODES = ("one_at_a_time", "corners")
SPEED_PROFILE = "speed_{:g}"   # the timing profile tuned for nominal servo speed S deg/s: speed_50, speed_600


def speed_profile(deg_s: float) -> str:
    return SPEED_PROFILE.format(float(deg_s))


def speed_of_profile(name: str) -> float | None:
    """S of a profile named speed_<S>, else None."""
    if not name.startswith("speed_"):
        return None
    try:
        v = float(name[len("speed_"):])
    except ValueError:
        return None
    return v if math.isfinite(v) and v > 0 else None


# ---------------------------------------------------------------------- the task and its outcome
@dataclass(frozen=True)
class EpisodeTask:
    """One episode: a gait file played with `durations` (the whole profile, ((keyframe, s), ...)) for `seconds`
    on the twin of `foot` with `perturbation`, its servo at nominal speed `servo_speed_deg_s` (None: the
    twin's own servo, load_servo()); `poses` ((keyframe, 4 joint angles), ...) replace the gait's own."""

    gait_file: str
    durations: tuple
    foot: str | None = None
    perturbation: Perturbation = field(default_factory=Perturbation)
    servo_speed_deg_s: float | None = None
    seconds: float = EPISODE_S
    poses: tuple | None = None


_TWINS: dict = {}   # per process: (foot, perturbation, servo speed) -> Twin
_GAITS: dict = {}   # per process: (gait file, mtime) -> (Gait, its joint poses)


def _twin(task: EpisodeTask):
    key = (task.foot, task.perturbation, task.servo_speed_deg_s)
    if key not in _TWINS:
        servo = None if task.servo_speed_deg_s is None else sweep_servo(task.servo_speed_deg_s, "servo_speed_deg_s")
        _TWINS[key] = perturbed_twin(task.foot, task.perturbation, servo=servo)
    return _TWINS[key]


def _gait(path: str, geometry):
    key = (path, os.stat(path).st_mtime_ns)
    if key not in _GAITS:
        g = load_gait(path)
        _GAITS[key] = (g, g.joint_poses(geometry))
    return _GAITS[key]


def run_episode(task: EpisodeTask) -> dict:
    """Play one episode (module doc); the outcome as a dict of plain numbers (None where nothing was measured)."""
    twin = _twin(task)
    gait, own = _gait(str(task.gait_file), twin.geometry)
    g = gait.with_profile("_candidate", dict(task.durations))
    poses = own if task.poses is None else dict(own, **{k: np.asarray(v, float) for k, v in task.poses})
    run, names, key_times = play_gait(twin, g, "_candidate", duration=task.seconds, poses=poses)
    result = WalkResult(run=run, gait=g, profile="_candidate", foot=twin.foot, names=names, key_times=key_times,
                        cycle_starts=cycle_start_times(g, "_candidate", names),
                        standing_com_z=standing_height(run, float(key_times[0])), perturbation=task.perturbation,
                        key_angles=np.array([poses[n] for n in names]))
    return outcome(result)


def outcome(result: WalkResult) -> dict:
    """One played episode as the plain numbers the constraints judge (run_episode's dict, module doc)."""
    run = result.run
    reach, lift = keyframe_reach(result), foot_clearance(result)
    worst_seg = min(reach["segments"], key=lambda x: x["reach"], default=None)
    worst_step = min(lift["steps"], key=lambda x: x["max_m"], default=None)
    both = run.contacts.all(axis=1)
    return {"perturbation": result.perturbation.label, "distance_m": float(run.gcom[-1, 0] - run.gcom[0, 0]),
            "fell": bool(run.fell or run.blew_up), "fall_time_s": run.fall_time, "duration_s": run.duration,
            "reach_min": reach["min"], "reach_worst_keyframe": worst_seg["keyframe"] if worst_seg else None,
            "segments": len(reach["segments"]),
            "clearance_min_m": lift["min_m"], "steps": len(lift["steps"]),
            "clearance_worst_step": (f"{worst_step['lean']} lean {worst_step['step']} ({worst_step['foot']} foot)"
                                     if worst_step else None),
            "single_support_fraction": float(np.mean(run.contacts.any(axis=1) & ~both))}


# ---------------------------------------------------------------------- the constraints
@dataclass(frozen=True)
class Constraints:
    """config/robustness.yaml `constraints`; violation() is the rule by which the tuner ranks candidates."""

    min_segment_frames: int
    reach_min: float
    clearance_min_m: float
    frame_period: float          # s, config/servos.yaml

    @property
    def min_segment_s(self) -> float:
        return self.min_segment_frames * self.frame_period

    def short_segments(self, durations: dict, keys) -> list[str]:
        """The tuned keyframes whose segment is shorter than min_segment_frames frames (1 µs tolerance)."""
        return [k for k in keys if durations[k] < self.min_segment_s - 1e-6]

    def check_segments(self, durations: dict, keys, name: str = "profile") -> None:
        short = self.short_segments(durations, keys)
        if short:
            raise ValueError(f"{name}: segment(s) {', '.join(f'{k} ({durations[k]:g} s)' for k in short)} shorter than "
                             f"{self.min_segment_frames} servo frames ({self.min_segment_s:g} s, "
                             f"config/{ROBUSTNESS_FILE} constraints.min_segment_frames)")

    def parts(self, out: dict) -> dict:
        """The violation of one twin's outcome, per constraint (0: met), each normalised by its bar:
        fell 1; reach (reach_min - reach) / reach_min; clearance (clearance_min - clearance) / clearance_min;
        distance -d / goal distance (d <= 0 is infeasible even at 0). None measured counts as 1."""
        def short(v, bar):
            return 1.0 if v is None else max(0.0, (bar - v) / bar)

        return {"fell": 1.0 if out["fell"] else 0.0, "reach": short(out["reach_min"], self.reach_min),
                "clearance": short(out["clearance_min_m"], self.clearance_min_m),
                "distance": max(0.0, -out["distance_m"]) / DISTANCE_SCALE_M}

    def checks(self, out: dict) -> dict:
        """Per constraint, whether one twin's outcome meets it (None measured fails): reach, clearance, forward
        without a fall."""
        return {"reach": out["reach_min"] is not None and out["reach_min"] >= self.reach_min,
                "clearance": out["clearance_min_m"] is not None and out["clearance_min_m"] >= self.clearance_min_m,
                "forward": not out["fell"] and out["distance_m"] > 0}

    def met(self, out: dict) -> bool:
        """Every constraint met by one twin's outcome."""
        return all(self.checks(out).values())

    def violation(self, outcomes) -> float:
        """The sum over twins of every constraint's normalised violation (parts)."""
        return float(sum(sum(self.parts(o).values()) for o in outcomes))

    def feasible(self, outcomes) -> bool:
        return all(self.met(o) for o in outcomes)

    def as_dict(self) -> dict:
        return {"min_segment_frames": self.min_segment_frames, "min_segment_s": self.min_segment_s,
                "reach_min": self.reach_min, "clearance_min_m": self.clearance_min_m,
                "distance": "> 0 m on every twin, no fall"}


DISTANCE_SCALE_M = 0.035   # m, the goal distance: the scale of a backward walk's violation


@dataclass(frozen=True)
class Robustness:
    """config/robustness.yaml: the constraints, the goal and the twins (Perturbation per twin)."""

    constraints: Constraints
    goal_distance_m: float
    episode_s: float
    check_s: float
    mode: str
    levels: dict                 # friction, mass, servo_speed: [low, high] factors; latency_frames: [frames]
    nominal_latency: int         # twin.yaml servo.latency_frames
    source: str = ""

    def twins(self, mode: str | None = None) -> list[Perturbation]:
        """The robustness set: nominal first, then (one_at_a_time) each factor level alone and each latency other
        than the nominal's, or (corners) every combination of the extreme levels."""
        mode = mode or self.mode
        lv = self.levels
        out = [Perturbation()]
        if mode == "one_at_a_time":
            for k in ("friction", "mass", "servo_speed"):
                out += [Perturbation(**{k: f}) for f in lv[k]]
            out += [Perturbation(latency_frames=n) for n in lv["latency_frames"] if n != self.nominal_latency]
            return out
        if mode != "corners":
            raise ValueError(f"robustness twins must be one of {list(TWIN_MODES)}, got {mode!r}")
        lat = sorted({min(lv["latency_frames"]), max(lv["latency_frames"])})
        for f, m, s, n in itertools.product((min(lv["friction"]), max(lv["friction"])), (min(lv["mass"]), max(lv["mass"])),
                                            (min(lv["servo_speed"]), max(lv["servo_speed"])), lat):
            out.append(Perturbation(friction=f, mass=m, servo_speed=s,
                                    latency_frames=None if n == self.nominal_latency else n))
        return out


def load_robustness(path: str | os.PathLike | None = None) -> Robustness:
    """config/robustness.yaml, checked; errors name the file and the key."""
    path = Path(path) if path is not None else config_dir() / ROBUSTNESS_FILE
    d = read_yaml(path)
    frames = get(d, "constraints.min_segment_frames", path, kind=int, positive=True)
    reach = get(d, "constraints.reach_min", path, positive=True)
    clear = get(d, "constraints.clearance_min_m", path, positive=True)
    goal = get(d, "goal.distance_m", path, positive=True)
    ep = get(d, "goal.episode_s", path, positive=True)
    check = get(d, "goal.check_s", path, positive=True)
    for k, v in (("goal.episode_s", ep), ("goal.check_s", check)):
        if v > MAX_EPISODE_S:
            raise ConfigError(f"{path}: '{k}' = {v:g} s is longer than an episode may last ({MAX_EPISODE_S:g} s)")
    mode = get(d, "twins", path, kind=str)
    if mode not in TWIN_MODES:
        raise ConfigError(f"{path}: 'twins' is '{mode}', not one of {list(TWIN_MODES)}")
    cfg = load_twin_config()
    levels = {}
    for k in ("friction", "mass", "servo_speed"):
        v = get(d, f"levels.{k}", path, kind=list)
        if len(v) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0
                                  for x in v):
            raise ConfigError(f"{path}: 'levels.{k}' must be two factors > 0, got {v!r}")
        levels[k] = [float(x) for x in v]
    lat = get(d, "levels.latency_frames", path, kind=list)
    lo, hi = cfg.servo_ranges["latency_frames"]
    if not lat or not all(isinstance(x, int) and not isinstance(x, bool) and lo <= x <= hi for x in lat):
        raise ConfigError(f"{path}: 'levels.latency_frames' must be integers in twin.yaml's plausible range "
                          f"[{lo:g}, {hi:g}] frames, got {lat!r}")
    levels["latency_frames"] = [int(x) for x in lat]
    c = Constraints(frames, reach, clear, load_servos().frame_period)
    if not reach <= 1:
        raise ConfigError(f"{path}: 'constraints.reach_min' must be in (0, 1], got {reach:g}")
    return Robustness(c, goal, ep, check, mode, levels, cfg.latency_frames, source=str(path))


def verdict(summary: dict, robustness: "Robustness | None" = None) -> str:
    """One line for a walk's summary (walk.walk_metrics): whether this one run meets config/robustness.yaml's
    constraints on its own twin (Constraints.checks: reach, swing-foot clearance in every step, forward without a
    fall), naming each that fails with its value. One twin only: `watschel-sim robustness` plays the set."""
    c = (robustness or load_robustness()).constraints
    reach = (summary.get("keyframe_reach") or {}).get("min")
    lift = (summary.get("foot_clearance_m") or {}).get("min_m")
    ok = c.checks({"reach_min": reach, "clearance_min_m": lift, "fell": summary["fell"],
                   "distance_m": summary["distance_m"]})
    said = {"reach": (f"reach >= {c.reach_min * 100:.0f} %", "-" if reach is None else f"{reach * 100:.0f} %"),
            "clearance": (f"swing-foot clearance >= {c.clearance_min_m * 1000:g} mm in every step",
                          "-" if lift is None else f"{lift * 1000:.2f} mm"),
            "forward": ("forward without a fall",
                        f"{summary['distance_m'] * 1000:.1f} mm, fell: {'yes' if summary['fell'] else 'no'}")}
    failed = [f"{said[k][0]}: no ({said[k][1]})" for k, met in ok.items() if not met]
    if not failed:
        return (f"meets the constraints of config/{ROBUSTNESS_FILE} on this twin (every twin of the set: "
                "`watschel-sim robustness`)")
    return (f"does NOT meet the constraints of config/{ROBUSTNESS_FILE}: " + "; ".join(failed)
            + ": the twin moves, but not as the robot is shown to (docs/walk.md)")


# ---------------------------------------------------------------------- which profile a servo speed plays
def tuned_speeds(gait) -> list[tuple[float, str]]:
    """(S, profile) of the gait's speed_<S> profiles, by S."""
    return sorted((v, p) for p in gait.profiles if (v := speed_of_profile(p)) is not None)


def sweep_profiles(gait) -> list[str]:
    """`sweep-speed`'s default profiles: the gait's speed_<S> ones by S, then real; else those of sim, real it has."""
    tuned = [p for _, p in tuned_speeds(gait)]
    return [p for p in (tuned + ["real"] if tuned else ["sim", "real"]) if p in gait.profiles]


def pick_profile(gait, profile: str | None, servo_speed_deg_s: float | None, default: str = "sim",
                 twin_speed_deg_s: float | None = None) -> tuple[str, str]:
    """(profile, why) for `walk`: the given --profile; else with a servo speed S the gait's speed_<S>, or the
    tuned speed_<S'> nearest to S (by |log S'/S|, the slower on a tie), said so. Without --servo-speed S is
    twin_speed_deg_s, the twin's own servo (nominal or identified), when given and the gait has speed_<S'>
    profiles; else `default`. ValueError naming --profile when --servo-speed is given and the gait has no
    speed_<S'> profile at all."""
    if profile is not None:
        gait.durations(profile)
        return profile, "given by --profile"
    tuned = tuned_speeds(gait)
    whose = "the servo speed"
    if servo_speed_deg_s is None:
        if twin_speed_deg_s is None or not tuned:
            gait.durations(default)
            return default, "the default profile (no --profile, no --servo-speed)"
        servo_speed_deg_s, whose = twin_speed_deg_s, "the twin's servo speed"
    own = speed_profile(servo_speed_deg_s)
    if own in gait.profiles:
        return own, f"tuned for {whose} {servo_speed_deg_s:g} deg/s"
    if not tuned:
        raise ValueError(f"{gait.source or gait.name}: no profile tuned for a servo speed (speed_<S>, written by "
                         f"`watschel-sim tune --servo-speed S`) to play at {servo_speed_deg_s:g} deg/s; have "
                         f"{sorted(gait.profiles)}: name one with --profile")
    v, p = min(tuned, key=lambda vp: (abs(math.log(vp[0] / servo_speed_deg_s)), vp[0]))
    return p, (f"no {own} in the gait for {whose} {servo_speed_deg_s:g} deg/s: the nearest tuned servo speed, "
               f"{v:g} deg/s (tuned: "
               f"{', '.join(f'{x:g}' for x, _ in tuned)} deg/s)")
