#!/usr/bin/env python3
"""How config/gaits/waddle.yaml's keyframes and its search_<S> starting timing were found: a cross-entropy
search over the waddle's amplitudes and a mirror-symmetric timing, on the robustness set of
config/robustness.yaml, with the constraints of `watschel-sim tune --servo-speed S` (docs/walk.md "The waddle
gait"). `watschel-sim tune` then tunes each segment on its own from the result; this script only searches the
keyframe family that `tune --amplitudes` cannot express (the first lean from the feet-together `ready` has its
own alpha and hip_z).

    python examples/search_waddle.py --servo-speed 400 --seed 0 --generations 10
    python examples/search_waddle.py --servo-speed 400 --start 0.29,0.34,0.0065,... --sd 0.05 --episode 30

A candidate (IK variables, eqs. 5-11; durations in s):
    alpha, alpha_first, stepp_diff, hip_z, ready, lean_first, swing_first, lean, swing, hip_z_first, stepp_diff_first
keyframes:
    ready             [hip_z_first, 0,            -stepp_diff_first, +stepp_diff_first]
    lean_right_first  [hip_z_first, +alpha_first, -stepp_diff_first, +stepp_diff_first]
    swing_left(_first)[hip_z,       +alpha,       +stepp_diff,       -stepp_diff]
    lean_left         [hip_z,       -alpha,       +stepp_diff,       -stepp_diff]
    swing_right       [hip_z,       -alpha,       -stepp_diff,       +stepp_diff]
    lean_right        [hip_z,       +alpha,       -stepp_diff,       +stepp_diff]
and the timing ready / lean_first / swing_first, then lean and swing for both sides. Every candidate goes
through watschel_ik.inverse (the paper's grid IK): an unreachable one is redrawn, never clamped. Rank:
feasible first (every constraint on every twin), by worst-twin distance; then by summed normalised violation
(Constraints.violation). Deterministic for a seed: numpy Generator(seed), results in submission order.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from watschel_core.config import config_dir, load_geometry
from watschel_ik.kinematics import UnreachableError, inverse
from watschel_keyframes.gait import load_gait
from watschel_sim.episodes import EpisodeTask, load_robustness, run_episode
from watschel_sim.executor import make_executor
from watschel_sim.tune import Score
from watschel_sim.walk import MAX_EPISODE_S, sweep_servo

NAMES = ("alpha", "alpha_first", "stepp_diff", "hip_z", "ready", "lean_first", "swing_first", "lean", "swing",
         "hip_z_first", "stepp_diff_first")
LOW = np.array([0.15, 0.15, 0.0, 0.078, 0.2, 0.04, 0.04, 0.04, 0.04, 0.078, 0.0])
HIGH = np.array([0.34, 0.40, 0.012, 0.088, 1.0, 0.4, 0.8, 0.4, 0.8, 0.088, 0.012])
START_PROFILE = "search_400"   # without --start: the gait file's keyframes and this profile's timing
ELITE, MIN_SD = 6, 0.02     # elite size; the sampling std never shrinks below 2 % of each box width
GAIT = "waddle"             # the gait file whose sequence and stand keyframes the candidates use


def keyframes(x) -> dict:
    a, a1, st, hz = x[:4]
    hz1, st1 = x[9], x[10]
    return {"ready": [hz1, 0.0, -st1, st1], "lean_right_first": [hz1, a1, -st1, st1],
            "swing_left_first": [hz, a, st, -st], "lean_left": [hz, -a, st, -st], "swing_right": [hz, -a, -st, st],
            "lean_right": [hz, a, -st, st], "swing_left": [hz, a, st, -st]}


def start_of(gait) -> np.ndarray:
    """The candidate a gait of this family holds: its keyframes (IK variables) and START_PROFILE's timing."""
    k, d = gait.keyframes, gait.durations(START_PROFILE)
    return np.array([k["lean_right"][1], k["lean_right_first"][1], k["lean_right"][3], k["lean_right"][0],
                     d["ready"], d["lean_right_first"], d["swing_left_first"], d["lean_right"], d["swing_right"],
                     k["ready"][0], k["ready"][3]], float)


def durations(x) -> dict:
    r, l1, s1, lean, swing = (float(v) for v in x[4:9])
    return {"stand_up": 0.3, "ready": r, "lean_right_first": l1, "swing_left_first": s1, "lean_left": lean,
            "swing_right": swing, "lean_right": lean, "swing_left": swing, "stand_down": 0.3}


def joint_poses(x, geometry):
    """((keyframe, 4 joint angles), ...) by the paper's grid IK, or None where any keyframe is out of reach."""
    kf = keyframes(x)
    try:
        q = inverse(np.array(list(kf.values()), float), geometry)
    except UnreachableError:
        return None
    return tuple((n, tuple(float(v) for v in row)) for n, row in zip(kf, q))


def rounded(x) -> np.ndarray:
    """Into the box; alphas to 1 mrad, lengths to 0.5 mm, durations to 1 ms (the twin's timestep)."""
    x = np.clip(np.asarray(x, float), LOW, HIGH).copy()
    x[:2] = np.round(x[:2], 3)
    for i in (2, 3, 9, 10):
        x[i] = round(x[i] / 5e-4) * 5e-4
    x[4:9] = np.round(x[4:9], 3)
    return x


def evaluate(ex, gait_file, xs, twins, speed, seconds, geometry, bar):
    """Per candidate the outcomes on every twin (None: unreachable)."""
    tasks, owner = [], []
    for i, x in enumerate(xs):
        p = joint_poses(x, geometry)
        if p is None:
            continue
        for tw in twins:
            tasks.append(EpisodeTask(gait_file, tuple(durations(x).items()), perturbation=tw, servo_speed_deg_s=speed,
                                     poses=p, seconds=seconds))
            owner.append(i)
    outs = ex.map(run_episode, tasks, on_result=lambda i, r: bar.update(1))
    res = [[] for _ in xs]
    for i, o in zip(owner, outs):
        res[i].append(o)
    return [r or None for r in res]


def write_gait(x, speed, out, score_line):
    """The waddle gait file with the candidate's keyframes and its timing as profile search_<S>."""
    src = yaml.safe_load((config_dir() / "gaits" / f"{GAIT}.yaml").read_text())
    kf = dict(src["keyframes"])
    for n, v in keyframes(x).items():
        kf[n] = dict(zip(("hip_z", "alpha", "stepp_diff_1", "stepp_diff_2"), (round(float(u), 6) for u in v)))
    doc = {"name": src["name"], "keyframes": kf, "sequence": src["sequence"],
           "profiles": {f"search_{speed:g}": {"note": score_line, "durations": durations(x)}}}
    Path(out).write_text(yaml.safe_dump(doc, sort_keys=False))


def fail(msg):
    print(f"search_waddle: {msg}", file=sys.stderr)
    sys.exit(2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--servo-speed", type=float, required=True, metavar="DEG_S")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--generations", type=int, default=10)
    ap.add_argument("--population", type=int, default=24)
    ap.add_argument("--start", default=None, metavar="X,..",
                    help=f"{len(NAMES)} numbers: {', '.join(NAMES)} (default: waddle.yaml's, {START_PROFILE})")
    ap.add_argument("--sd", type=float, default=0.15, help="first sampling std as a fraction of each box width")
    ap.add_argument("--episode", type=float, default=5.0, help="s per episode")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out-gait", default=None, help="write the best as a gait file (profile search_<S>)")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    try:
        sweep_servo(a.servo_speed, "--servo-speed")
    except ValueError as e:
        fail(str(e))
    for opt, v, lo, hi in (("--generations", a.generations, 1, 1000), ("--population", a.population, 1, 1000),
                           ("--workers", a.workers, 1, 64), ("--seed", a.seed, 0, 2**32 - 1)):
        if not lo <= v <= hi:
            fail(f"{opt} must be an integer in [{lo}, {hi}], got {v}")
    if not 0 < a.sd <= 1:
        fail(f"--sd must be in (0, 1], got {a.sd:g}")
    if not 0 < a.episode <= MAX_EPISODE_S:
        fail(f"--episode must be in (0, {MAX_EPISODE_S:g}] s, got {a.episode:g}")
    gait_file = str(config_dir() / "gaits" / f"{GAIT}.yaml")
    start = start_of(load_gait(gait_file))
    if a.start is not None:
        try:
            start = np.array([float(v) for v in a.start.split(",")])
        except ValueError:
            fail(f"--start must be {len(NAMES)} comma-separated numbers ({', '.join(NAMES)}), got {a.start!r}")
        if len(start) != len(NAMES) or not np.all(np.isfinite(start)) or np.any(start < LOW) or np.any(start > HIGH):
            fail(f"--start must be {len(NAMES)} finite numbers ({', '.join(NAMES)}) inside "
                 f"[{', '.join(f'{lo:g}..{hi:g}' for lo, hi in zip(LOW, HIGH))}], got {a.start!r}")
    geometry = load_geometry()
    rob = load_robustness()
    c, twins = rob.constraints, rob.twins()
    if joint_poses(rounded(start), geometry) is None:
        fail("--start: a keyframe is out of the IK's reach (watschel_ik.inverse)")
    rng = np.random.default_rng(a.seed)
    mu, sd = start.copy(), (HIGH - LOW) * a.sd
    scored = []
    bar = tqdm(total=a.generations * a.population * len(twins), desc="search_waddle", unit="episode",
               disable=a.quiet, dynamic_ncols=True)
    with bar, make_executor(a.workers, None, in_process=a.workers == 1) as ex:
        for gen in range(a.generations):
            xs = [rounded(start)] if gen == 0 else []
            while len(xs) < a.population:
                x = rounded(mu + sd * rng.standard_normal(len(mu)))
                if joint_poses(x, geometry) is not None:
                    xs.append(x)
            for x, o in zip(xs, evaluate(ex, gait_file, xs, twins, a.servo_speed, a.episode, geometry, bar)):
                sc = Score.of(o, c)   # the tuner's numbers: feasible, violation, worst distance, reach, clearance
                scored.append((sc.feasible, -sc.score_m if sc.feasible else sc.violation, x, o, sc))
            scored.sort(key=lambda s: (not s[0], s[1]))
            elite = np.array([s[2] for s in scored[:ELITE]])
            mu, sd = elite.mean(0), np.maximum(elite.std(0), (HIGH - LOW) * MIN_SD)
            feas, score, x, o, sc = scored[0]
            reach, lift = sc.reach_min, sc.clearance_min_m
            tqdm.write(f"generation {gen}: best {'feasible' if feas else 'infeasible'}, "
                       + (f"worst-twin distance {-score * 1000:.1f} mm" if feas else f"violation {score:.3f}")
                       + f", reach {'-' if reach is None else f'{reach:.3f}'}, clearance "
                       + ("-" if lift is None else f"{lift * 1000:.2f} mm"), file=sys.stderr)
    feas, score, x, o, _ = scored[0]
    best = dict(zip(NAMES, (round(float(v), 6) for v in x)))
    line = (f"examples/search_waddle.py --servo-speed {a.servo_speed:g} --seed {a.seed} --generations "
            f"{a.generations} --population {a.population} --episode {a.episode:g} --sd {a.sd:g}: "
            + ("feasible" if feas else f"INFEASIBLE (violation {score:.3f})") + f" on {len(twins)} twins")
    print(json.dumps({"best": best, "start": ",".join(f"{float(v):g}" for v in x), "feasible": bool(feas),
                      "score": float(score), "outcomes": o}, indent=1))
    if a.out_gait:
        write_gait(x, a.servo_speed, a.out_gait, line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
