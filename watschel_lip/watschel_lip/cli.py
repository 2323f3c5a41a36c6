"""watschel-lip CONFIG [--json] [--plot [FILE.png]] [--keyframes] [--stop-at-end | --no-stop-at-end] [--fit]

Plans the 3D-LIP walk of a parameter file (config/lip_paper.yaml, config/lip_kajita.yaml),
prints the footstep table in the paper's form (target steps, modified steps as differences of
successive placements, absolute placements) and writes the paper's Fig. 6 with --plot.
--keyframes also maps the plan to Watschel task-space keyframes and prints them.
--no-stop-at-end continues the walk after the last step (its primitive is that of the last step
again) instead of the textbook's stop; --stop-at-end forces the stop; default: the file's
stop_at_end. --fit compares the plan with the publication's modified steps of the file
(reported.*) over a range of T_sup and a/b and for readings of Fig. 4.25 other than the textbook's
(watschel_lip.paper_table; docs/lip.md).
Exit status: 0 done, 2 bad arguments or parameter file, 3 plan not reachable by Watschel.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from watschel_core.cli import Parser, pipe_safe

from .config import LipConfigError, load_config
from .mapping import MappingError
from .paper_table import report as fit_report
from .plot import fig6
from .report import format_table, plan_json

PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def _parser() -> Parser:
    ap = Parser(prog="watschel-lip", description=__doc__.split("\n\n")[1],
                formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config", help="LIP parameter file, e.g. config/lip_paper.yaml")
    ap.add_argument("--json", action="store_true", help="print the plan as JSON instead of the table")
    ap.add_argument("--plot", nargs="?", const="", metavar="FILE.png",
                    help="write Fig. 6 (default: <config name>_fig6.png in the current folder)")
    ap.add_argument("--keyframes", action="store_true",
                    help="map the plan to Watschel task-space keyframes and print them")
    ap.add_argument("--stop-at-end", action=argparse.BooleanOptionalAction, default=None,
                    help="plan the last step as a stop (s^(N+1) = 0, the textbook) or, with "
                         "--no-stop-at-end, walk on with the last step repeated (default: the file's "
                         "stop_at_end)")
    ap.add_argument("--fit", action="store_true",
                    help="compare with the file's reported modified steps over T_sup, a/b and readings "
                         "of Fig. 4.25 and print the residuals (instead of the table)")
    return ap


def _keyframes(cfg, out) -> int:
    """--keyframes: into the JSON `out` or printed; 3 when Watschel cannot reach the plan."""
    try:
        tk = cfg.task_keyframes()
    except MappingError as e:
        print(f"watschel-lip: plan not reachable by Watschel: {e}", file=sys.stderr)
        return 3
    if out is not None:
        out["task_keyframes"] = {"names": list(tk.names), "times": tk.times.tolist(),
                                 "positions": tk.poses.tolist(), "joints": tk.joints.tolist()}
        return 0
    print(f"\nWatschel task-space keyframes ({len(tk)}; x scale {tk.length_scale:g} m, "
          f"y scale {tk.lateral_scale:.4g} m, time scale {tk.time_scale:.4g}):")
    print(f"{'t [s]':>8} {'support':>8}" + "".join(f"{n:>14}" for n in tk.names))
    for t, side, pose in zip(tk.times, tk.support, tk.poses):
        print(f"{t:8.4f} {side:>8}" + "".join(f"{v:14.5f}" for v in pose))
    return 0


@pipe_safe
def main(argv=None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    if args.fit and (args.json or args.plot is not None or args.keyframes):
        ap.error("argument --fit: not allowed with --json, --plot or --keyframes")
    target = None if args.plot is None else Path(args.plot or f"{Path(args.config).stem}_fig6.png")
    if target is not None and target.suffix.lower() not in PLOT_SUFFIXES:
        ap.error(f"argument --plot: {str(target)!r} must end in {', '.join(PLOT_SUFFIXES)}")
    try:
        cfg = load_config(args.config)
        if args.stop_at_end is not None:
            cfg = cfg.with_values(stop_at_end=args.stop_at_end)
        plan = cfg.plan()
        fitted = fit_report(cfg) if args.fit else None
    except (LipConfigError, ValueError) as e:  # ValueError: --fit and a file without reported steps
        print(f"watschel-lip: error: {e}", file=sys.stderr)
        return 2
    if fitted is not None:
        print(fitted)
        return 0
    reported = (cfg.reported_step_x, cfg.reported_step_y)
    out = plan_json(plan, reported) if args.json else None
    if out is None:
        print(format_table(plan, header=f"3D-LIP footsteps of {args.config}", reported=reported))
    status = _keyframes(cfg, out) if args.keyframes else 0
    if target is not None:
        try:
            fig6(plan, target, reported=reported)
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
