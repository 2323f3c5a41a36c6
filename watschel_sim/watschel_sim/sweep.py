"""`watschel-sim sweep`: one walking episode per point of a grid of foot designs x servo speeds x timing
scales x foot frictions, and the results table (docs/sweeps.md).

    from watschel_sim.sweep import make_grid, sweep_tasks, sweep_point
    grid = make_grid({"foot": ["tpu_mat", "pla_table"], "servo_speed_deg_s": [50, 100]})
    tasks = sweep_tasks(load_gait("paper"), "sim", grid, duration=5.0)
    rows = [sweep_point(t) for t in tasks]          # or executor.make_executor(...).map(sweep_point, tasks)

Axes (AXES): `foot` (a design of config/feet.yaml), `servo_speed_deg_s` (the servo's speed limit, in
config/twin.yaml's plausible range, as `walk --servo-speed`), `timing_scale` (every segment duration of
the profile times this factor, rounded to the 1 ms timestep as the tuner's candidates), `friction` (a
factor on the soles' sliding friction, walk.Perturbation). An axis not given has one value: the default
foot, the nominal servo speed, 1, 1. The grid is the product of the axes in AXES order (the last one
fastest); it is checked before anything runs (unknown axes, empty or repeated values, out-of-range values,
more than MAX_POINTS points).

Each task is one point, sent as plain data: the Gait (keyframes and the scaled profile, so a remote
worker needs no gait file), the profile name, the point's axis values and the episode length. A worker
builds the point's twin itself (about 50 ms), so a row depends on its task alone: the table is the same
for any number of local workers or Ray nodes. The episodes have no random draw (fixed 1 ms timestep),
so there is no seed.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

from watschel_core.config import read_yaml
from watschel_core.files import write_table
from watschel_core.numbers import number
from watschel_keyframes.gait import Gait

AXES = ("foot", "servo_speed_deg_s", "timing_scale", "friction")
AXIS_KEYS = {"feet": "foot", "servo_speeds": "servo_speed_deg_s", "timing_scale": "timing_scale",
             "friction": "friction"}    # grid-file key (and the CLI option's name) -> axis
AXIS_OPTIONS = {a: f"--{k.replace('_', '-')}" for k, a in AXIS_KEYS.items()}
AXIS_LABELS = {"foot": "foot design", "servo_speed_deg_s": "servo speed (deg/s)", "timing_scale": "timing scale",
               "friction": "foot friction factor"}
SHORT = {"foot": "foot", "servo_speed": "servo_speed_deg_s", "timing_scale": "timing_scale", "friction": "friction"}
MAX_POINTS = 20000                 # grid points at most: 20000 5 s episodes are about 1 h on 2 cores
TIMING_SCALE = (0.1, 10.0)         # accepted factors on the segment durations
FRICTION = (0.05, 10.0)            # accepted factors on the soles' sliding friction
COLUMNS = ("foot", "servo_speed_deg_s", "timing_scale", "friction", "distance_m", "fell", "fall_time_s",
           "keyframe_reach_min", "foot_clearance_min_m", "single_support_fraction", "gait", "profile", "duration_s")
METRICS = ("distance_m", "keyframe_reach_min", "foot_clearance_min_m", "single_support_fraction")


@dataclass(frozen=True)
class Grid:
    """Checked axis values, in AXES order."""

    axes: dict  # axis -> tuple of values

    @property
    def size(self) -> int:
        return math.prod(len(v) for v in self.axes.values())

    def points(self) -> list[dict]:
        """Every point, {axis: value}, the product in AXES order (the last axis fastest)."""
        return [dict(zip(AXES, p)) for p in itertools.product(*(self.axes[a] for a in AXES))]

    def varying(self) -> list[str]:
        return [a for a in AXES if len(self.axes[a]) > 1]


def axis_name(text: str, name: str = "--heatmap") -> str:
    """An axis by its name or short name (foot, servo_speed, timing_scale, friction); ValueError naming `name`."""
    t = str(text).strip()
    if t in AXES:
        return t
    if t in SHORT:
        return SHORT[t]
    raise ValueError(f"{name}: unknown axis {t!r}; have {sorted(SHORT)}")


def load_grid(path) -> dict:
    """The axes of a grid YAML ({feet: [...], servo_speeds: [...], timing_scale: [...], friction: [...]}, each
    optional) as {axis: list}; ValueError (ConfigError) naming the file and key. Checked by make_grid."""
    data = read_yaml(path)
    unknown = sorted(set(data) - set(AXIS_KEYS))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown}; a grid file has {sorted(AXIS_KEYS)}")
    out = {}
    for key, values in data.items():
        if not isinstance(values, list):
            raise ValueError(f"{path}: '{key}' must be a list of values, got {values!r}")
        out[AXIS_KEYS[key]] = values
    return out


def make_grid(axes: dict, names: dict | None = None) -> Grid:
    """A Grid of `axes` ({axis: values}; a missing axis: its one default value), every value checked; `names`:
    axis -> its name in errors (default: the CLI options). Reads config/feet.yaml and config/twin.yaml."""
    from .description import load_feet
    from .model import load_servo
    from .walk import sweep_servo

    names = dict(AXIS_OPTIONS, **(names or {}))
    unknown = sorted(set(axes) - set(AXES))
    if unknown:
        raise ValueError(f"unknown axis {unknown}; have {list(AXES)}")
    feet = load_feet()
    nominal_deg_s = round(math.degrees(load_servo().speed), 9)
    defaults = {"foot": [feet.default], "servo_speed_deg_s": [nominal_deg_s], "timing_scale": [1.0], "friction": [1.0]}
    out = {}
    for a in AXES:
        values = axes.get(a)
        values = defaults[a] if values is None else list(values)
        n = names[a]
        if not values:
            raise ValueError(f"{n}: an axis needs at least one value")
        if a == "foot":
            values = [_foot(v, feet, n) for v in values]
        elif a == "servo_speed_deg_s":   # each in twin.yaml's plausible range (servo.ranges.speed)
            values = [number(v, n, low=0, low_open=True, unit="deg/s") for v in values]
            for v in values:
                sweep_servo(v, n)
        else:
            lo, hi = TIMING_SCALE if a == "timing_scale" else FRICTION
            values = [number(v, n, low=lo, high=hi) for v in values]
        if len(set(values)) != len(values):
            twice = sorted({v for v in values if values.count(v) > 1}, key=str)
            shown = ", ".join(v if isinstance(v, str) else f"{v:g}" for v in twice)
            raise ValueError(f"{n}: {shown} listed twice (each grid point runs once)")
        out[a] = tuple(values)
    grid = Grid(out)
    if grid.size > MAX_POINTS:
        sizes = " x ".join(str(len(out[a])) for a in AXES)
        raise ValueError(f"the grid has {sizes} = {grid.size} points, more than {MAX_POINTS}; narrow an axis")
    return grid


def _foot(v, feet, name: str) -> str:
    if not isinstance(v, str) or v not in feet.designs:
        raise ValueError(f"{name}: unknown foot design {v!r}; have {sorted(feet.designs)}")
    return v


def scaled_profile(gait: Gait, profile: str, scale: float, name: str = "--timing-scale") -> dict:
    """The profile's durations x scale, rounded to the 1 ms timestep; ValueError naming `name` if one becomes 0."""
    out = {}
    for k, d in gait.durations(profile).items():
        v = round(d * scale, 3)
        if v <= 0:
            raise ValueError(f"{name}: {scale:g} makes segment '{k}' ({d:g} s) shorter than the 1 ms timestep")
        out[k] = v
    return out


def profile_name(profile: str, scale: float) -> str:
    return profile if scale == 1.0 else f"{profile}_x{scale:g}"


def sweep_tasks(gait: Gait, profile: str, grid: Grid, duration: float, scale_name: str = "--timing-scale") -> list:
    """One task per grid point, in Grid.points order: (gait with the scaled profile, its profile name, point dict,
    duration s, the base profile). Every scaled profile is built (and checked) here, before anything runs;
    errors name `scale_name`."""
    from .walk import MAX_EPISODE_S, plan_episode

    number(duration, "--duration", low=0, low_open=True, high=MAX_EPISODE_S, unit="s")
    gaits = {}
    for s in grid.axes["timing_scale"]:
        name = profile_name(profile, s)
        g = gait if s == 1.0 else gait.with_profile(name, scaled_profile(gait, profile, s, scale_name))
        plan_episode(g, name, None, duration)
        gaits[s] = (g, name)
    return [(*gaits[p["timing_scale"]], p, float(duration), profile) for p in grid.points()]


def sweep_point(task) -> dict:
    """One row of the sweep table (COLUMNS): the episode of one grid point; an executor task."""
    from .walk import Perturbation, sweep_servo, walk

    gait, name, p, duration, profile = task
    m = walk(gait, name, foot=p["foot"], duration=duration, compare=False, servo=sweep_servo(p["servo_speed_deg_s"]),
             perturbation=Perturbation(friction=p["friction"])).metrics
    return {**{a: p[a] for a in AXES}, "distance_m": m["distance_m"], "fell": m["fell"],
            "fall_time_s": m["fall_time_s"], "keyframe_reach_min": m["keyframe_reach"]["min"],
            "foot_clearance_min_m": m["foot_clearance_m"]["min_m"],
            "single_support_fraction": m["single_support_fraction"], "gait": gait.name, "profile": profile,
            "duration_s": duration}


def write_results(rows: list[dict], path) -> Path:
    """results.csv: one row per grid point (COLUMNS); booleans 0/1, None empty, floats as Python's repr."""
    return write_table(path, COLUMNS, rows)


def best_row(rows: list[dict]) -> dict | None:
    """The point that walked furthest without falling (the first of equals), or None."""
    ok = [r for r in rows if not r["fell"]]
    return max(ok, key=lambda r: r["distance_m"]) if ok else None
