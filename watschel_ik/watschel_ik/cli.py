"""watschel-ik: inverse or forward kinematics from the command line.

  watschel-ik --hip-z 0.083 --alpha 0.3 --stepp-diff 0.005 0.005 [--method grid|lattice|analytic] [--json]
  watschel-ik --forward D11 D12 D21 D22 [--json]
Exit status 2 with a one-line reason on bad or unreachable input; each option's range is in its
error message (hip_z in (0, stretched leg + l3/2] m, |alpha| < pi/2, |stepp_diff| <= stretched leg).
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from watschel_core.cli import Parser, option, pipe_safe
from watschel_core.config import ConfigError, Geometry, load_geometry, load_servos
from watschel_core.names import JOINT_NAMES, POSE_NAMES

from .kinematics import METHODS, forward, inverse


def parser(g: Geometry) -> argparse.ArgumentParser:
    """Options with their ranges from the geometry: what no leg of it could reach is refused at once.

    hip_z in (0, stretched leg + l3/2], |alpha| < pi/2 (eq. 6 divides by cos alpha), |stepp_diff| at most
    the stretched leg, |delta| at most pi/2; reachability inside these ranges is the IK's verdict.
    """
    leg = max(g.l11 + g.l12, g.l21 + g.l22)
    ap = Parser(prog="watschel-ik", description="Watschel inverse/forward kinematics (SI units: m, rad).")
    ap.add_argument("--hip-z", type=option(low=0, low_open=True, high=leg + g.l3 / 2, unit="m"),
                    help="hip-centre height (m)")
    ap.add_argument("--alpha", type=option(low=-math.pi / 2, high=math.pi / 2, low_open=True, high_open=True,
                                           unit="rad"),
                    help="sideways lean, roll of the hip bar (rad)")
    ap.add_argument("--stepp-diff", type=option(low=-leg, high=leg, unit="m"), nargs=2, metavar=("S1", "S2"),
                    help="hip-end x minus foot x, right and left (m; > 0: the foot behind)")
    ap.add_argument("--method", choices=METHODS, default="grid",
                    help="grid: the paper's search; lattice: both joints on servo pulses; analytic: closed form")
    ap.add_argument("--forward", type=option(low=-math.pi / 2, high=math.pi / 2, unit="rad"), nargs=4,
                    metavar=("D11", "D12", "D21", "D22"), help="joint angles (rad): print the pose instead")
    ap.add_argument("--json", action="store_true", help="machine-readable output")
    return ap


@pipe_safe
def main(argv=None) -> int:
    try:
        g, cal = load_geometry(), load_servos()
    except ConfigError as e:
        print(f"watschel-ik: error: {e}", file=sys.stderr)
        return 2
    ap = parser(g)
    a = ap.parse_args(argv)
    try:
        if a.forward is not None:
            if any(v is not None for v in (a.hip_z, a.alpha, a.stepp_diff)):
                ap.error("--forward excludes --hip-z/--alpha/--stepp-diff")
            deltas = np.array(a.forward)
            bad = (deltas < g.lower) | (deltas > g.upper)
            if bad.any():
                j = int(np.argmax(bad))
                raise ValueError(f"argument --forward: {JOINT_NAMES[j]} = {deltas[j]} rad is outside its limits "
                                 f"[{g.lower[j]:.4f}, {g.upper[j]:.4f}]")
            pose = forward(deltas, g)
        else:
            if a.hip_z is None or a.alpha is None or a.stepp_diff is None:
                ap.error("give --hip-z, --alpha and --stepp-diff S1 S2 (or --forward D11 D12 D21 D22)")
            pose = np.array([a.hip_z, a.alpha, *a.stepp_diff])
            deltas = inverse(pose, g, method=a.method, servos=cal)
        pulses = cal.to_pulse(deltas)
    except ValueError as e:  # UnreachableError, ConfigError, limits
        print(f"watschel-ik: error: {e}", file=sys.stderr)
        return 2
    result = {
        "pose": dict(zip(POSE_NAMES, map(float, pose))),
        "achieved": dict(zip(POSE_NAMES, map(float, forward(cal.to_angle(pulses), g)))),
        "joints": {n: {"rad": float(d), "deg": math.degrees(d), "pulse_us": int(p)}
                   for n, d, p in zip(JOINT_NAMES, deltas, pulses)},
    }
    if a.json:
        print(json.dumps(result, indent=2))
    else:
        print("pose:      " + "  ".join(f"{k} = {v:+.5f}" for k, v in result["pose"].items()))
        print("commanded: " + "  ".join(f"{k} = {v:+.5f}" for k, v in result["achieved"].items())
              + "  (FK of the integer pulses)")
        for n, j in result["joints"].items():
            print(f"{n:17s} {j['rad']:+.5f} rad  {j['deg']:+8.3f} deg  {j['pulse_us']:5d} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
