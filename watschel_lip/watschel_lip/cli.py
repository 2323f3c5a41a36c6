"""watschel-lip CONFIG [--json] [--plot [FILE.png]] [--keyframes]

Plans the 3D-LIP walk of a parameter file (config/lip_paper.yaml, config/lip_kajita.yaml),
prints the footstep table in the paper's form (target steps, modified steps as differences of
successive placements, absolute placements) and writes the paper's Fig. 6 with --plot.
--keyframes also maps the plan to Watschel task-space keyframes and prints them.
Exit status: 0 done, 2 bad arguments or parameter file, 3 plan not reachable by Watschel.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from watschel_core.cli import Parser

from .config import LipConfigError, load_config
from .mapping import MappingError
from .plot import fig6
from .report import format_table, plan_json

PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def main(argv=None) -> int:
    ap = Parser(prog="watschel-lip", description=__doc__.split("\n\n")[1],
                formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config", help="LIP parameter file, e.g. config/lip_paper.yaml")
    ap.add_argument("--json", action="store_true", help="print the plan as JSON instead of the table")
    ap.add_argument("--plot", nargs="?", const="", metavar="FILE.png",
                    help="write Fig. 6 (default: <config name>_fig6.png in the current folder)")
    ap.add_argument("--keyframes", action="store_true",
                    help="map the plan to Watschel task-space keyframes and print them")
    args = ap.parse_args(argv)
    target = None if args.plot is None else Path(args.plot or f"{Path(args.config).stem}_fig6.png")
    if target is not None and target.suffix.lower() not in PLOT_SUFFIXES:
        ap.error(f"argument --plot: {str(target)!r} must end in {', '.join(PLOT_SUFFIXES)}")
    try:
        cfg = load_config(args.config)
        plan = cfg.plan()
    except LipConfigError as e:
        print(f"watschel-lip: error: {e}", file=sys.stderr)
        return 2
    out = plan_json(plan, (cfg.reported_step_x, cfg.reported_step_y)) if args.json else None
    if out is None:
        print(format_table(plan, header=f"3D-LIP footsteps of {args.config}",
                           reported=(cfg.reported_step_x, cfg.reported_step_y)))
    status = 0
    if args.keyframes:
        try:
            tk = cfg.task_keyframes()
        except MappingError as e:
            print(f"watschel-lip: plan not reachable by Watschel: {e}", file=sys.stderr)
            status = 3
        else:
            if out is not None:
                out["task_keyframes"] = {"names": list(tk.names), "times": tk.times.tolist(),
                                         "positions": tk.poses.tolist(),
                                         "joints": tk.joints.tolist()}
            else:
                print(f"\nWatschel task-space keyframes ({len(tk)}; x scale {tk.length_scale:g} m, "
                      f"y scale {tk.lateral_scale:.4g} m, time scale {tk.time_scale:.4g}):")
                print(f"{'t [s]':>8} {'support':>8}" + "".join(f"{n:>14}" for n in tk.names))
                for t, side, pose in zip(tk.times, tk.support, tk.poses):
                    print(f"{t:8.4f} {side:>8}" + "".join(f"{v:14.5f}" for v in pose))
    if target is not None:
        try:
            fig6(plan, target, reported=(cfg.reported_step_x, cfg.reported_step_y))
        except OSError as e:
            print(f"watschel-lip: error: argument --plot: cannot write {str(target)!r}: {e.strerror or e}",
                  file=sys.stderr)
            return 2
        print(f"wrote {target}", file=sys.stderr if out is not None else sys.stdout)
    if out is not None:
        print(json.dumps(out, indent=1))
    return status


if __name__ == "__main__":
    sys.exit(main())
