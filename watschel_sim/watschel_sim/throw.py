"""The lean-throw map (issue 11 item 5 evidence): can a servo throw the body over far enough that the unloaded
foot leaves the floor, while the joints still reach their keyframe and the twin does not fall?

    from watschel_sim.throw import throw_map, summarize
    rows = throw_map([100, 200], [0.15, 0.2], [1.0, 1.6], ["pure", "drag"])   # one row per combination
    summarize(rows)["200"]["verdict"]

The IK keeps both feet on the floor in every keyframe (paper eqs. 5-6: a lean is a roll alpha of the hip bar
over two planted feet), so a foot can only leave the floor dynamically. One episode per (servo speed S, lean
alpha, timing factor, variant), on walk.perturbed_twin(foot) with walk.sweep_servo(S) and no perturbation:

    t = 0.3 s: stand                    [hip_z, 0, sd_1, sd_2]
    t = 1.3 s: lean to the left         [hip_z, -alpha, sd_1, sd_2]   (from_stand: stand again)
    t = 1.3 s + seg: the throw          [hip_z, +alpha, sd_1', sd_2']  alpha > 0: over the right foot
    t = 1.3 s + seg + hold_s: hold it

with hip_z of twin.yaml's standing pose, joint angles from watschel_ik.kinematics.inverse (the paper's grid
search, eqs. 6-11) on config/watschel.yaml's geometry, played by walk.play_chunks. Variants:

- "pure": stepp_diff 0 in every pose, only the roll changes;
- "drag": the throw also moves the unloaded left foot 2 cm, stepp_diff_2 +0.01 -> -0.01 m and the right one
  -0.01 -> +0.01 m (stand and the left lean keep -0.01, +0.01), what a paper-style lean keyframe does while
  that foot is still down;
- "from_stand": the throw starts from the stand pose, no left lean first.

The throw segment lasts seg = max(min_segment_s, factor x travel / S), rounded to 1 ms: travel the largest
joint travel of the throw (rad), S in rad/s, min_segment_s the constraints' 2 servo frames (0.04 s,
config/robustness.yaml). Measured per episode: the reach of the throw segment (walk.keyframe_reach: the
joints at its end + the servo latency, projected onto the commanded travel), the clearance (the largest
Run.clearance of the left sole over the throw segment and the hold, from the segment's start + latency),
fell (Run.fell or Run.blew_up), the hip's peak roll (from Run.base_quat) and the roll the IK pose commands
(watschel_ik.forward of its joint angles, eqs. 1-5). ok: reach >= reach_min, clearance >= clearance_min_m
and no fall (config/robustness.yaml constraints). A pose the IK cannot reach gives a row with `skipped`
(the reason) and nothing measured: never a clamp. Deterministic: the twin's fixed timestep, no randomness.
"""
from __future__ import annotations

import math

import numpy as np

from watschel_core.config import load_geometry
from watschel_core.names import LEG_NAMES
from watschel_core.numbers import number
from watschel_core.sequence import KeyframeSequence
from watschel_ik.kinematics import UnreachableError, forward, inverse

from .episodes import load_robustness
from .model import load_twin_config
from .walk import (
    MAX_EPISODE_S,
    SWEEP_SPEEDS_DEG_S,
    Perturbation,
    WalkResult,
    _at,
    _delay,
    keyframe_reach,
    perturbed_twin,
    play_chunks,
    sweep_servo,
)

SPEEDS_DEG_S = SWEEP_SPEEDS_DEG_S          # issue 11's nominal servo speeds, 50 to 600 deg/s
ALPHAS_RAD = (0.1, 0.15, 0.2, 0.25, 0.3)   # the paper gait leans 0.3 rad
FACTORS = (1.0, 1.3, 1.6, 2.0)             # x the time the throw's largest joint travel takes at S
VARIANTS = ("pure", "drag", "from_stand")
STAND_S = 0.3        # s: stand reached (from the standing pose the twin starts in)
LEAN_S = 1.3         # s: the left lean (or the stand) reached; the throw starts here
HOLD_S = 1.2         # s the throw's pose is held after it
MAX_HOLD_S = 10.0    # s
DRAG_M = 0.01        # m: the drag variant's stepp_diff, +-1 cm (the left foot moves 2 cm)
MAX_FACTOR = 10.0    # a throw 10 x slower than the servo is quasi-static: the bound keeps an episode short
MAX_VALUES = 20      # values per axis (speeds, alphas, factors)
MAX_ROWS = 2000      # episodes per map (about 0.1 s of wall time each here)
SWING_FOOT = LEG_NAMES[1]   # alpha > 0 leans right, over the right foot: the left one is unloaded
COLUMNS = ("servo_speed_deg_s", "alpha_rad", "factor", "variant", "foot", "travel_rad", "segment_s", "reach",
           "clearance_m", "fell", "fall_time_s", "roll_peak_rad", "roll_commanded_rad", "ok", "skipped")


def roll_of(quat) -> np.ndarray:
    """(N,) roll (rad) about the world's x axis of (N, 4) quaternions (w, x, y, z): the Z-Y-X Euler angle,
    atan2(2 (w x + y z), 1 - 2 (x^2 + y^2)); > 0 lifts the left (+y) side, as alpha > 0 does."""
    q = np.asarray(quat, float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


def check_grid(speeds, alphas, factors, variants, names: dict | None = None):
    """The axes as lists, each checked (ValueError naming `names[axis]`, default the argument's name): speeds
    in twin.yaml's plausible servo speed range (walk.sweep_servo), alphas in (0, pi/2) rad, factors in
    (0, MAX_FACTOR], variants of VARIANTS; no value twice, at most MAX_VALUES values an axis and MAX_ROWS rows
    in all."""
    names = {k: (names or {}).get(k, k) for k in ("speeds", "alphas", "factors", "variants")}
    axes = {}
    for key, values in (("speeds", speeds), ("alphas", alphas), ("factors", factors), ("variants", variants)):
        try:
            n = len(values)
        except TypeError:
            raise ValueError(f"{names[key]} must be a list, got {type(values).__name__}") from None
        limit = len(VARIANTS) if key == "variants" else MAX_VALUES
        if not 1 <= n <= limit:
            raise ValueError(f"{names[key]} must hold 1 to {limit} values, got {n}")
        axes[key] = list(values)
    for v in axes["speeds"]:
        number(v, names["speeds"], low=0, low_open=True, unit="deg/s")
        sweep_servo(v, names["speeds"])
    for v in axes["alphas"]:
        number(v, names["alphas"], low=0, high=math.pi / 2, low_open=True, high_open=True, unit="rad")
    for v in axes["factors"]:
        number(v, names["factors"], low=0, high=MAX_FACTOR, low_open=True)
    for v in axes["variants"]:
        if not isinstance(v, str) or v not in VARIANTS:
            raise ValueError(f"{names['variants']} must be some of {', '.join(VARIANTS)}, got {v!r}")
    for key, values in axes.items():
        twice = next((v for i, v in enumerate(values) if v in values[:i]), None)
        if twice is not None:
            raise ValueError(f"{names[key]} {twice!r} is given twice")
    rows = len(axes["speeds"]) * len(axes["alphas"]) * len(axes["factors"]) * len(axes["variants"])
    if rows > MAX_ROWS:
        raise ValueError(f"{names['speeds']} x {names['alphas']} x {names['factors']} x {names['variants']} "
                         f"give {rows} episodes, more than {MAX_ROWS}")
    return ([float(v) for v in axes["speeds"]], [float(v) for v in axes["alphas"]],
            [float(v) for v in axes["factors"]], list(axes["variants"]))


def task_poses(variant: str, alpha: float, hip_z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stand, before the throw, the throw) in IK variables [hip_z, alpha, stepp_diff_1, stepp_diff_2]."""
    sd_from, sd_to = ((-DRAG_M, DRAG_M), (DRAG_M, -DRAG_M)) if variant == "drag" else ((0.0, 0.0), (0.0, 0.0))
    stand = np.array([hip_z, 0.0, *sd_from])
    before = stand if variant == "from_stand" else np.array([hip_z, -alpha, *sd_from])
    return stand, before, np.array([hip_z, alpha, *sd_to])


def segment_time(travel: float, speed_deg_s: float, factor: float, min_segment_s: float) -> float:
    """s the throw lasts: max(min_segment_s, factor x travel / S), rounded to 1 ms (the twin's timestep)."""
    return max(min_segment_s, round(factor * travel / math.radians(speed_deg_s), 3))


def throw_episode(twin, speed_deg_s: float, alpha: float, factor: float, variant: str, hold_s: float = HOLD_S,
                  geometry=None, constraints=None, hip_z: float | None = None) -> dict:
    """One row of the map (module doc) on `twin` (a servo at speed_deg_s; play_chunks resets it first)."""
    g = geometry or load_geometry()
    c = constraints or load_robustness().constraints
    hip_z = load_twin_config().standing[0] if hip_z is None else hip_z
    row = {"servo_speed_deg_s": float(speed_deg_s), "alpha_rad": float(alpha), "factor": float(factor),
           "variant": variant, "foot": twin.foot, **{k: None for k in COLUMNS[5:]}}
    row.update(fell=False, ok=False)
    try:
        stand, before, throw = (inverse(p, g) for p in task_poses(variant, alpha, hip_z))
    except UnreachableError as e:
        row["skipped"] = f"unreachable: {' '.join(str(e).split())}"
        return row
    travel = float(np.abs(throw - before).max())
    seg = segment_time(travel, speed_deg_s, factor, c.min_segment_s)
    times = np.array([STAND_S, LEAN_S, LEAN_S + seg, LEAN_S + seg + hold_s])
    names = ["stand", "stand_still" if variant == "from_stand" else "lean_left", "throw", "hold"]
    poses = np.array([stand, before, throw, throw])
    seq = KeyframeSequence(times, poses, names=names)
    run = play_chunks(twin, [seq], float(times[-1]))
    result = WalkResult(run=run, gait=None, profile="throw", foot=twin.foot, names=names, key_times=times,
                        cycle_starts=np.array([]), standing_com_z=float(run.com_z[0]), key_angles=poses)
    reach = next((s["reach"] for s in keyframe_reach(result)["segments"] if s["keyframe"] == "throw"), None)
    t0 = LEAN_S + _delay(run)
    window = slice(_at(run, t0), len(run.time)) if run.duration >= t0 else slice(0, 0)
    clearance = (float(run.clearance[window, LEG_NAMES.index(SWING_FOOT)].max())
                 if run.clearance is not None and window.stop > window.start else None)
    roll = roll_of(run.base_quat[window])
    fell = bool(run.fell or run.blew_up)
    row.update(travel_rad=travel, segment_s=seg, reach=reach, clearance_m=clearance, fell=fell,
               fall_time_s=run.fall_time, roll_peak_rad=float(roll.max()) if len(roll) else None,
               roll_commanded_rad=float(forward(throw, g)[1]),
               ok=bool(reach is not None and reach >= c.reach_min and clearance is not None
                       and clearance >= c.clearance_min_m and not fell))
    return row


def throw_map(speeds=SPEEDS_DEG_S, alphas=ALPHAS_RAD, factors=FACTORS, variants=VARIANTS, foot: str | None = None,
              hold_s: float = HOLD_S, on_row=None) -> list[dict]:
    """One row (COLUMNS) per (speed, alpha, factor, variant), in that nesting order; on_row(row) after each
    (a progress bar). Bad axes or hold_s: ValueError naming them, before anything runs."""
    speeds, alphas, factors, variants = check_grid(speeds, alphas, factors, variants)
    hold_s = number(hold_s, "hold_s", low=0, low_open=True, high=MAX_HOLD_S, unit="s")
    g, c, hip_z = load_geometry(), load_robustness().constraints, load_twin_config().standing[0]
    longest = LEAN_S + MAX_FACTOR * math.pi / math.radians(min(speeds)) + hold_s
    assert longest <= MAX_EPISODE_S, longest   # the bounds above keep every episode within an episode's limit
    rows = []
    for s in speeds:
        twin = perturbed_twin(foot, Perturbation(), servo=sweep_servo(s, "speeds"))   # reset before each episode
        for a in alphas:
            for k in factors:
                for v in variants:
                    row = throw_episode(twin, s, a, k, v, hold_s, g, c, hip_z)
                    rows.append(row)
                    if on_row is not None:
                        on_row(row)
    return rows


def _reaching(rows, reach_min):
    return [r for r in rows if not r["skipped"] and not r["fell"] and r["reach"] is not None
            and r["reach"] >= reach_min and r["clearance_m"] is not None]


def describe(row: dict) -> str:
    """'pure, alpha 0.2 rad, factor 1.6 (segment 0.126 s): reach 0.88, lift 17.9 mm, no fall'."""
    return (f"{row['variant']}, alpha {row['alpha_rad']:g} rad, factor {row['factor']:g} (segment "
            f"{row['segment_s']:.3f} s): reach {row['reach']:.2f}, lift {row['clearance_m'] * 1000:.1f} mm, "
            + (f"fell at {row['fall_time_s']:.2f} s" if row["fell"] else "no fall"))


def summarize(rows: list[dict], constraints=None) -> dict:
    """Per servo speed (key f'{S:g}'): `best`, the ok row with the most clearance, else the row with the most
    clearance of those that reach reach_min without a fall (None if none does); `ok_rows`, `rows`, `fell`,
    and a one-line `verdict`."""
    c = constraints or load_robustness().constraints
    out = {}
    for s in dict.fromkeys(r["servo_speed_deg_s"] for r in rows):
        mine = [r for r in rows if r["servo_speed_deg_s"] == s]
        ok = [r for r in mine if r["ok"]]
        pool = ok or _reaching(mine, c.reach_min)
        best = max(pool, key=lambda r: r["clearance_m"]) if pool else None
        lifted = [r for r in mine if r["clearance_m"] is not None and r["clearance_m"] >= c.clearance_min_m]
        if ok:
            verdict = (f"{s:g} deg/s: {len(ok)} of {len(mine)} throws lift the left foot >= "
                       f"{c.clearance_min_m * 1000:g} mm with reach >= {c.reach_min:g} and no fall; the highest: "
                       + describe(best))
        elif best is not None:
            verdict = (f"{s:g} deg/s: no throw lifts {c.clearance_min_m * 1000:g} mm with reach >= {c.reach_min:g} "
                       f"and no fall ({len(lifted)} of {len(mine)} lift it 2 mm, falls included); of those that reach, the "
                       "highest: "
                       + describe(best))
        else:
            verdict = (f"{s:g} deg/s: no throw reaches {c.reach_min:g} without a fall ({len(lifted)} of {len(mine)} lift "
                       f"the foot {c.clearance_min_m * 1000:g} mm, falls included)")
        out[f"{s:g}"] = {"servo_speed_deg_s": s, "rows": len(mine), "ok_rows": len(ok),
                         "fell": sum(bool(r["fell"]) for r in mine), "skipped": sum(bool(r["skipped"]) for r in mine),
                         "best": best, "best_is_ok": bool(ok), "verdict": verdict}
    return out
