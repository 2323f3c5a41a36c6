"""Benchmark: the closed-form 3D-LIP planner against an Euler-integrated one, in one run.

A 1,000-step walk (Kajita's textbook parameters: T_sup 0.8 s, z_c 0.8 m, a 10, b 1, s_x 0.3 m,
s_y 0.2 m, first and last s_x 0) is planned and sampled at 1 kHz
  * closed form: watschel_lip.lip.plan + LipPlan.sample (no integration);
  * Euler: the way common public implementations do it: explicit Euler on ẍ = g/z_c (x - p*)
    with 100 substeps per sample, the next placement computed from the integrated state
    at each support switch (same formulas, watschel_lip.lip.walk_primitive/modified_placement).
Prints wall times, the speed ratio and the Euler planner's error against the closed form.
`python bench/lip.py [--steps N] [--rate HZ] [--substeps K]`
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from tqdm import tqdm

from watschel_lip.lip import G, modified_placement, next_step, plan, walk_primitive

T_SUP, Z_C, A, B, SX, SY = 0.8, 0.8, 10.0, 1.0, 0.3, 0.2


def steps(n):
    sx = [0.0] + [SX] * (n - 2) + [0.0]
    return sx, [SY] * n


def closed_form(n, rate):
    sx, sy = steps(n)
    res = plan(sx, sy, T_SUP, Z_C, a=A, b=B)
    s = res.sample(1.0 / rate)
    return res, s


def euler(n, rate, substeps):
    """Explicit Euler planner; returns placements (n+1, 2) and the CoM samples (K, 2)."""
    sx, sy = steps(n)
    s_ext = next_step(np.column_stack([sx, sy]))  # s^(N+1) = 0: the walk stops, as plan() by default
    t_c = math.sqrt(Z_C / G)
    w2 = G / Z_C
    per_phase = int(round(T_SUP * rate))
    h = 1.0 / (rate * substeps)
    x = y = vx = vy = 0.0
    ref = [(0.0, 0.0)]
    placements = [(0.0, 0.0)]
    out = np.empty(((n + 1) * per_phase + 1, 2))
    out[0] = x, y
    k = 1
    for phase in tqdm(range(n + 1), desc="Euler planner", unit="step", leave=False,
                      mininterval=2.0):
        px, py = placements[-1]
        for _ in range(per_phase):
            for _ in range(substeps):
                ax, ay = w2 * (x - px), w2 * (y - py)
                x, y = x + vx * h, y + vy * h
                vx, vy = vx + ax * h, vy + ay * h
            out[k] = x, y
            k += 1
        m = phase + 1
        if m > n:
            break
        s = s_ext[m - 1]
        ref.append((ref[-1][0] + s[0], ref[-1][1] - (-1) ** m * s[1]))
        bar, vbar = walk_primitive(s_ext[m], m, T_SUP, t_c)
        placements.append((
            modified_placement(ref[-1][0] + bar[0], vbar[0], x, vx, T_SUP, t_c, A, B),
            modified_placement(ref[-1][1] + bar[1], vbar[1], y, vy, T_SUP, t_c, A, B)))
    return np.array(placements), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--rate", type=float, default=1000.0, help="samples per second")
    ap.add_argument("--substeps", type=int, default=100, help="Euler substeps per sample")
    args = ap.parse_args(argv)
    if args.steps < 2 or args.rate <= 0 or args.substeps < 1:
        ap.error("need --steps >= 2, --rate > 0, --substeps >= 1")

    t0 = time.perf_counter()
    res, s = closed_form(args.steps, args.rate)
    t_closed = time.perf_counter() - t0
    t0 = time.perf_counter()
    p_euler, com_euler = euler(args.steps, args.rate, args.substeps)
    t_euler = time.perf_counter() - t0

    com = np.column_stack([s.x, s.y])
    err = np.hypot(*(com_euler - com).T)
    p_err = np.hypot(*(p_euler - res.modified).T)
    phases = args.steps + 1
    first = err[: 10 * int(round(T_SUP * args.rate))].max()
    print(f"plan: {args.steps} steps, {res.duration:.1f} s walk, {len(s.t)} samples at {args.rate:g} Hz; "
          f"Euler: {args.substeps} substeps per sample ({len(s.t) * args.substeps:.3g} steps)")
    print(f"closed form : {t_closed * 1e3:10.1f} ms  ({t_closed / phases * 1e6:8.1f} us per support phase)")
    print(f"Euler       : {t_euler * 1e3:10.1f} ms  ({t_euler / phases * 1e6:8.1f} us per support phase)")
    print(f"speed ratio Euler / closed form: {t_euler / t_closed:.1f}x")
    print(f"Euler CoM error vs closed form: max {err.max():.3e} m (first 10 steps {first:.3e} m), "
          f"rms {np.sqrt(np.mean(err ** 2)):.3e} m")
    print(f"Euler placement error vs closed form: max {p_err.max():.3e} m")


if __name__ == "__main__":
    main()
