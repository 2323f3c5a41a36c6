"""`watschel-sim`: command line of the twin. Subcommands register themselves in SUBCOMMANDS.

    watschel-sim render --gait paper --profile sim --out run.mp4 --png run.png

To add a subcommand (`walk`, `tune`, ...): write `def add_<name>(sub)` that creates its parser with
`sub.add_parser(...)` and sets `func=` to a function(args) -> int, and append it to SUBCOMMANDS.
Modules that import mujoco are imported inside the functions, so `render` can choose the GL backend first.
"""
from __future__ import annotations

import argparse
import json
import sys


def _foot_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--foot", default=None, help="foot design of config/feet.yaml (default: its `default`)")


def _gait_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gait", default="paper", help="gait name in config/gaits/ or a path to a gait YAML")
    p.add_argument("--profile", default="sim", help="timing profile of the gait (default: sim)")
    p.add_argument("--cycles", type=int, default=None, help="gait cycles (default: the gait file's)")


def load_sequence(args):
    from watschel_keyframes.gait import gait_path, load_gait

    if args.cycles is not None and args.cycles < 0:
        raise ValueError(f"--cycles must be >= 0, got {args.cycles}")
    return load_gait(gait_path(args.gait)).joint_sequence(args.profile, cycles=args.cycles)


def cmd_render(args) -> int:
    from .render import select_gl

    backend = select_gl()
    from .twin import Run, Twin
    from .render import write_video

    for name in ("stand", "settle"):
        if getattr(args, name) < 0:
            raise ValueError(f"--{name} must be >= 0 s, got {getattr(args, name)}")
    if args.fps <= 0 or args.width < 16 or args.height < 16:
        raise ValueError("--fps must be > 0 and --width/--height >= 16")
    seq = load_sequence(args)
    twin = Twin(args.foot)
    runs = []
    if args.stand > 0:
        stand = twin.hold(args.stand)
        runs.append(stand)
    run = twin.play(seq, reset=False, settle=args.settle)
    if runs:  # one time axis: standing first, then the gait
        run.time = run.time + runs[0].duration
        runs.append(run)
        run = Run.concat(runs)
    info = write_video(twin, run, args.out, args.png, png_time=args.png_time, fps=args.fps,
                       width=args.width, height=args.height)
    info.update(run.summary(), backend=backend, keyframes=len(seq), gait_duration_s=seq.duration)
    print(json.dumps(info, indent=2))
    return 0


def add_render(sub) -> None:
    p = sub.add_parser("render", help="play a gait headless and write an MP4 and a PNG frame (offscreen GL)")
    _gait_args(p)
    _foot_arg(p)
    p.add_argument("--stand", type=float, default=1.0, help="seconds standing before the gait (default 1)")
    p.add_argument("--settle", type=float, default=1.0, help="seconds after the gait's last keyframe (default 1)")
    p.add_argument("--out", default="watschel_run.mp4", help="MP4 file ('' for none)")
    p.add_argument("--png", default="watschel_run.png", help="PNG file of one frame")
    p.add_argument("--png-time", type=float, default=None, help="time (s) of the PNG frame (default: mid-run)")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.set_defaults(func=cmd_render)


SUBCOMMANDS = [add_render]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="watschel-sim", description="Watschel's MuJoCo digital twin")
    sub = ap.add_subparsers(dest="command", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as e:  # ConfigError, SequenceError are ValueErrors
        print(f"watschel-sim {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
