#!/usr/bin/env python3
"""Benchmark: batched grid IK and closed-form IK against the authors' style of grid search.

Baseline, written the way the authors' workspace does it: for every pose and leg, a 10^4-point
grid over delta_i1, eq. (7)/(10) per point, the feasible points filtered and the best kept in
Python. Same poses, same run; prints poses/s and speed-up ratios, and each method's accuracy
(largest foot position error, as solved and as commanded in integer servo pulses).
"""
import argparse
import math
import time

import numpy as np

from watschel_core.config import load_geometry, load_servos
from watschel_ik.kinematics import forward, inverse, leg_lengths


def baseline_inverse(pose, g, n_grid=10_000):
    """Per pose and leg: a Python loop over a 10^4-point grid (the authors' approach)."""
    out = np.empty(4)
    hip_z, alpha = pose[0], pose[1]
    l1 = (hip_z - g.l3 / 2 * math.sin(alpha)) / math.cos(alpha)  # eq. (6)
    l2 = g.l3 * math.tan(alpha) + l1  # eq. (9)
    for leg, (length, step, a, b) in enumerate(((l1, pose[2], g.l11, g.l12), (l2, pose[3], g.l21, g.l22))):
        j1, j2 = 2 * leg, 2 * leg + 1
        candidates = []
        for d1 in np.linspace(g.lower[j1], g.upper[j1], n_grid):
            arg = (length - a * math.cos(d1)) / b
            if -1.0 <= arg <= 1.0:
                d2 = math.acos(arg)  # eq. (7) / (10)
                if g.lower[j2] <= d2 <= g.upper[j2]:
                    candidates.append((abs(a * math.sin(d1) + b * math.sin(d2) - step), d1, d2))  # eq. (8)/(11)
        _, out[j1], out[j2] = min(candidates)
    return out


def rate(fn, n):
    t = time.perf_counter()
    result = fn()
    return n / (time.perf_counter() - t), result


def foot_error(q, pose, g):
    """Largest distance (m) between a foot and its target, in the leg's x-z plane (eqs. 1-3, 6, 9)."""
    target_l = np.stack(leg_lengths(pose, g), axis=-1)
    l = np.stack([g.l11 * np.cos(q[..., 0]) + g.l12 * np.cos(q[..., 1]),
                  g.l21 * np.cos(q[..., 2]) + g.l22 * np.cos(q[..., 3])], axis=-1)
    s = forward(q, g)[..., 2:]
    return np.hypot(l - target_l, s - pose[..., 2:]).max()


def errors(q, pose, g, cal):
    """(foot error as solved, as commanded: every joint rounded to its integer servo pulse)."""
    return foot_error(q, pose, g), foot_error(cal.to_angle(cal.to_pulse(q)), pose, g)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=20000, help="poses for the batched solvers")
    ap.add_argument("--baseline-poses", type=int, default=40, help="poses for the slow baseline")
    a = ap.parse_args()
    g, cal = load_geometry(), load_servos()
    rng = np.random.default_rng(0)
    q = rng.uniform(g.lower + 0.02, g.upper - 0.02, size=(a.poses, 4))
    poses = forward(q, g)
    nb = a.baseline_poses
    r_base, q_base = rate(lambda: np.array([baseline_inverse(p, g) for p in poses[:nb]]), nb)
    rows = [("baseline (Python, 1e4 grid)", r_base, q_base)]
    for method, label in (("grid-exhaustive", "grid, every pulse (numpy)"), ("grid", "grid, bracketed (numpy)"),
                          ("lattice", "lattice, both joints on pulses"),
                          ("analytic", "analytic (closed form)")):
        r, res = rate(lambda: inverse(poses, g, method, cal), a.poses)
        rows.append((label, r, res))
    print(f"{a.poses} random poses; baseline on the first {nb}. Grid points per leg: baseline 10000 (linspace), "
          f"pulse grid {len(cal.grid(0))}/{len(cal.grid(2))} (every integer-us servo pulse)")
    print(f"{'solver':<30}{'poses/s':>11}{'ratio':>10}   {'foot error [m]: solved':>27}{'as commanded':>14}")
    for name, r, res in rows:
        e = errors(res[:nb], poses[:nb], g, cal)
        print(f"{name:<30}{r:11.0f}{r / r_base:9.0f}x   {e[0]:27.2e}{e[1]:14.2e}")
    print("(errors over the same poses; 'as commanded' rounds every joint to its servo pulse, what the robot gets)")
    print(f"RATIO grid/baseline = {rows[2][1] / r_base:.0f}x, grid-exhaustive/baseline = {rows[1][1] / r_base:.0f}x, "
          f"lattice/baseline = {rows[3][1] / r_base:.0f}x, analytic/baseline = {rows[4][1] / r_base:.0f}x")


if __name__ == "__main__":
    main()
