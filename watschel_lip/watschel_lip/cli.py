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


from .config import LipConfigError, load_config
from .lip import LipPlan


def _row(label, values, width=9):
    return f"{label:<11}" + "".join(" " * width if v is None else f"{v:{width}.3f}" for v in values)


def format_table(plan: LipPlan, header: str = "", reported=None) -> str:
    """The footstep table: columns n = 0..N; s, s* for n >= 1 and p, p* for n >= 0.
    reported: optional (s_x*, s_y*) of a publication, printed below ours."""
    n_steps = plan.n_steps
    ms = plan.modified_steps()
    lines = []
    if header:
        lines.append(header)
    lines.append(f"T_sup = {plan.t_sup:.6g} s, z_c = {plan.z_c:g}, T_c = {plan.t_c:.4f} s, "
                 f"g = {plan.g:g}, a = {plan.a:g}, b = {plan.b:g}")
    lines.append(f"{'n':<11}" + "".join(f"{n:9d}" for n in range(n_steps + 1)))
    lines.append(_row("s_x", [None] + list(plan.steps[:, 0])))
    lines.append(_row("s_y", [None] + list(plan.steps[:, 1])))
    lines.append(_row("s_x*", [None] + list(ms[:, 0])))
    lines.append(_row("s_y*", [None] + list(ms[:, 1])))
    if reported is not None and len(reported[0]):
        lines.append(_row("paper s_x*", [None] + list(reported[0])))
    if reported is not None and len(reported[1]):
        lines.append(_row("paper s_y*", [None] + list(reported[1])))
    lines.append(_row("p_x", plan.reference[:, 0]))
    lines.append(_row("p_y", plan.reference[:, 1]))
    lines.append(_row("p*_x", plan.modified[:, 0]))
    lines.append(_row("p*_y", plan.modified[:, 1]))
    lines.append("s: target steps; s*: modified steps p*^(n) - p*^(n-1), y signed like s_y; "
                 "p, p*: target and modified placements (y left, REP 103)")
    if reported is not None and (len(reported[0]) or len(reported[1])):
        lines.append("paper: the modified steps the publication reports (docs/lip.md compares them)")
    return "\n".join(lines)


def footstep_table(config_path=None) -> str:
    """The paper-form footstep table of a LIP parameter file (None: config/lip_paper.yaml;
    used by `make demo`)."""
    cfg = load_config(config_path)
    return format_table(cfg.plan(), header=f"3D-LIP footsteps of {cfg.source}",
                        reported=(cfg.reported_step_x, cfg.reported_step_y))


def plan_json(plan: LipPlan, reported=((), ())) -> dict:
    return {
        "reported_modified_steps": {"x": list(reported[0]), "y": list(reported[1])},
        "t_sup": plan.t_sup, "z_c": plan.z_c, "g": plan.g, "a": plan.a, "b": plan.b,
        "t_c": plan.t_c,
        "steps": plan.steps.tolist(),
        "modified_steps": plan.modified_steps().tolist(),
        "reference": plan.reference.tolist(),
        "modified": plan.modified.tolist(),
        "target": plan.target.tolist(),
        "target_velocity": plan.target_velocity.tolist(),
        "switch_times": plan.switch_times.tolist(),
        "com": plan.com.tolist(),
        "com_velocity": plan.com_velocity.tolist(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="watschel-lip", description=__doc__.split("\n\n")[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config", help="LIP parameter file, e.g. config/lip_paper.yaml")
    ap.add_argument("--json", action="store_true", help="print the plan as JSON instead of the table")
    ap.add_argument("--plot", nargs="?", const="", metavar="FILE.png",
                    help="write Fig. 6 (default: <config name>_fig6.png in the current folder)")
    ap.add_argument("--keyframes", action="store_true",
                    help="map the plan to Watschel task-space keyframes and print them")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(args.config)
        plan = cfg.plan()
    except LipConfigError as e:
        print(f"watschel-lip: {e}", file=sys.stderr)
        return 2
    out = plan_json(plan, (cfg.reported_step_x, cfg.reported_step_y)) if args.json else None
    if out is None:
        print(format_table(plan, header=f"3D-LIP footsteps of {args.config}",
                           reported=(cfg.reported_step_x, cfg.reported_step_y)))
    status = 0
    if args.keyframes:
        from .mapping import MappingError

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
    if args.plot is not None:
        from .plot import fig6

        target = Path(args.plot or f"{Path(args.config).stem}_fig6.png")
        if target.suffix.lower() not in (".png", ".svg", ".pdf"):
            print(f"watschel-lip: --plot {target}: the file must end in .png, .svg or .pdf",
                  file=sys.stderr)
            return 2
        fig6(plan, target, reported=(cfg.reported_step_x, cfg.reported_step_y))
        print(f"wrote {target}", file=sys.stderr if out is not None else sys.stdout)
    if out is not None:
        print(json.dumps(out, indent=1))
    return status


if __name__ == "__main__":
    sys.exit(main())
