"""`watschel-sim`: command line of the twin. Subcommands register themselves in SUBCOMMANDS.

    watschel-sim render --gait paper --profile sim --out run.mp4 --png run.png
    watschel-sim walk [--gait FILE] [--profile sim] [--feet DESIGN] [--cycles N] [--out DIR] [--json] [--firmware]
                      [--gyro-adapt]
    watschel-sim fil-robustness [--duration 5] [--cases A,B] [--out DIR] [--json]   (firmware in the loop)
    watschel-sim tune [--generations 12] [--population 16] [--workers 0] [--dry-run] [--amplitudes [--out-gait F]]
    watschel-sim tune --servo-speed S [--generations N] [--population N]   (constrained; writes profile speed_<S>)
    watschel-sim robustness [--gait paper] [--profile P | --servo-speed S] [--corners] [--out DIR] [--json]
    watschel-sim feet [--profile sim] [--duration 5] [--check 30]
    watschel-sim sweep-speed [--gait paper] [--profiles sim,real] [--speeds 50,100,200,400,600] [--out DIR]
    watschel-sim sweep [--feet A,B] [--servo-speeds 50,100] [--timing-scale 0.8,1] [--friction 1] | --grid F.yaml
    watschel-sim throw [--speeds 50,100] [--alphas 0.1,0.2] [--factors 1,1.6] [--variants pure,drag,from_stand]
                       [--foot F] [--out DIR] [--json] [--quiet]   (the lean-throw map, watschel_sim.throw)
    watschel-sim sensitivity [--gait waddle] [--profile P | --servo-speed S] [--kp 2,4] [--kv ..] [--deadband ..]
                       [--torque ..] [--feet A,B] [--shift-ms -5,5] [--out DIR] [--json]   (watschel_sim.sensitivity)
tune, feet, sweep-speed and sweep take `--ray [HOST:PORT]`: their episodes run as Ray tasks on that cluster,
or on a local Ray instance without an address (watschel_sim.executor, docs/sweeps.md).
    watschel-sim identify STEP.csv [--dry-run] [--json]   (watschel_sim.identify.main)
    watschel-sim replay BAG [--feet DESIGN] [--settle 0.5]   (a bag twin_node recorded, parameter `record`)

To add a subcommand (`walk`, `tune`, ...): write `def add_<name>(sub)` that creates its parser with
`sub.add_parser(...)` and sets `func=` to a function(args) -> int, and append it to SUBCOMMANDS.
Modules that import mujoco are imported inside the functions: MuJoCo picks its GL backend when it is first
imported, so `render.select_gl()` must run before (render itself imports mujoco only when it draws).
Every bad option is one line naming it, exit 2 (watschel_core.cli), and is refused before anything runs.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from watschel_core.bag import read_description, read_messages
from watschel_core.cli import Parser, option, pipe_safe
from watschel_core.names import TOPIC
from watschel_core.numbers import number
from watschel_core.sequence import KeyframeSequence
from watschel_keyframes.gait import DEFAULT_GAIT, gait_path, load_gait
from watschel_keyframes.gaitfile import block, dump

from .firmware import FirmwareMissing, firmware_files
from .render import select_gl, write_video

MAX_FPS = 240.0  # frames per second of a rendered video (4 physics steps a frame)


def bad(opt: str, reason) -> ValueError:
    """The error of an option refused after parsing, worded as argparse's: 'argument --x: <reason>'."""
    return ValueError(f"argument {opt}: {' '.join(str(reason).split())}")


def bounded(value, opt: str, **bounds):
    """number() for an option whose bound needs a module that imports mujoco (so not in its argparse type)."""
    return number(value, f"argument {opt}:", **bounds)


def writable_file(path: str, opt: str) -> None:
    """Refuse `path` unless a file can be written there (checked before anything runs; nothing is left)."""
    existed = os.path.exists(path)
    try:
        with open(path, "ab"):
            pass
    except OSError as e:
        raise bad(opt, f"cannot write {path}: {e.strerror}") from None
    if not existed:
        os.remove(path)


def writable_dir(path: str, opt: str) -> None:
    """Create the folder `path` (with its parents) and refuse it unless a file can be written in it."""
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as e:
        raise bad(opt, f"cannot write into {path}: {e.strerror}") from None


def _check_feet(names, opt: str):
    """config/feet.yaml's designs (description.Feet), refusing any of `names` it does not have (its message, `opt`)."""
    from .description import load_feet

    feet = load_feet()
    for f in names:
        try:
            feet[f]
        except ValueError as e:
            raise bad(opt, e) from None
    return feet


def _foot_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--foot", default=None, help="foot design of config/feet.yaml (default: its `default`)")


def ray_address(text: str) -> str:
    """The argparse type of --ray: a head's HOST:PORT (watschel_sim.executor.check_address); '' (argparse passes
    the const of a bare --ray through the type too): a local instance."""
    from .executor import check_address

    if text == "":
        return ""
    try:
        return check_address(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _ray_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ray", nargs="?", const="", default=None, type=ray_address, metavar="HOST:PORT",
                   help="run the episodes as Ray tasks on the cluster whose head is HOST:PORT (`ray start --head "
                        "--port=6379`), or on a local Ray instance without an address (docs/sweeps.md)")


GAIT_HELP = f"gait name in config/gaits/ or a path to a gait YAML (default {DEFAULT_GAIT})"
PROFILE_HELP = ("timing profile of the gait (default: the gait's speed_<S> for the servo speed S, --servo-speed or "
                "the twin's servo, or the nearest tuned speed; sim for a gait without speed_<S> profiles)")


def _gait_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gait", default=DEFAULT_GAIT, help=GAIT_HELP)
    p.add_argument("--profile", default=None, help=PROFILE_HELP)
    p.add_argument("--cycles", type=option(integer=True, low=0), default=None,
                   help="gait cycles (default: the gait file's)")


def _gait(args):
    """The gait of --gait with its --profile checked (None: not checked here, see _pick)."""
    try:
        gait = load_gait(gait_path(args.gait))
    except ValueError as e:
        raise bad("--gait", e) from None
    if args.profile is not None:
        try:
            gait.durations(args.profile)
        except ValueError as e:
            raise bad("--profile", e) from None
    return gait


def _pick(gait, args, servo=None) -> tuple[str, str]:
    """(profile, why): --profile, else the one tuned for --servo-speed, else for the twin's servo (`servo`,
    default load_servo(): nominal or identified) (episodes.pick_profile)."""
    from .episodes import pick_profile
    from .model import load_servo

    try:
        return pick_profile(gait, args.profile, getattr(args, "servo_speed", None),
                            twin_speed_deg_s=math.degrees((servo or load_servo()).speed))
    except ValueError as e:
        raise bad("--profile", e) from None


# ---------------------------------------------------------------------- render
def cmd_render(args) -> int:
    gait = _gait(args)
    for path, opt in ((args.out, "--out"), (args.png, "--png")):
        if path:
            writable_file(path, opt)
    backend = select_gl()  # before anything imports mujoco
    from .twin import Run, Twin
    from .walk import MAX_EPISODE_S

    for name in ("stand", "settle"):
        bounded(getattr(args, name), f"--{name}", low=0, high=MAX_EPISODE_S, unit="s")
    profile, _ = _pick(gait, args)
    try:
        seq = gait.joint_sequence(profile, cycles=args.cycles)
    except ValueError as e:
        raise bad("--cycles", e) from None
    twin = Twin(args.foot)
    vis = twin.model.vis.global_
    bounded(args.width, "--width", low=16, high=vis.offwidth, integer=True)   # the model's offscreen buffer
    bounded(args.height, "--height", low=16, high=vis.offheight, integer=True)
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
    p.add_argument("--stand", type=option(low=0, unit="s"), default=1.0, help="seconds standing before the gait (default 1)")
    p.add_argument("--settle", type=option(low=0, unit="s"), default=1.0,
                   help="seconds after the gait's last keyframe (default 1)")
    p.add_argument("--out", default="watschel_run.mp4", help="MP4 file ('' for none)")
    p.add_argument("--png", default="watschel_run.png", help="PNG file of one frame")
    p.add_argument("--png-time", type=option(low=0, unit="s"), default=None,
                   help="time (s) of the PNG frame (default: mid-run)")
    p.add_argument("--fps", type=option(low=0, low_open=True, high=MAX_FPS), default=30.0)
    p.add_argument("--width", type=option(integer=True, low=16), default=640)
    p.add_argument("--height", type=option(integer=True, low=16), default=480)
    p.set_defaults(func=cmd_render)


# ---------------------------------------------------------------------- walk
SERVO_OPTIONS = {"speed": "--servo-speed", "latency_frames": "--latency-frames"}


def _servo(args):
    """The twin's servo (load_servo()) with --servo-speed (deg/s) and --latency-frames, each checked against
    its plausible range in config/twin.yaml (servo.ranges)."""
    from .model import load_servo, load_twin_config

    cfg = load_twin_config()
    speed = None if args.servo_speed is None else math.radians(args.servo_speed)
    return cfg.servo_ranges.pick(load_servo(cfg), SERVO_OPTIONS, speed=speed, latency_frames=args.latency_frames)


def cmd_walk(args) -> int:
    gait = _gait(args)
    writable_dir(args.out, "--out")
    if args.gyro_adapt and not args.firmware:
        raise bad("--gyro-adapt", "needs --firmware (the adaptive clock runs in the firmware)")
    if args.firmware:
        try:
            firmware_files()   # the ELF and the lockstep library, before anything runs
        except FirmwareMissing as e:
            raise bad("--firmware", e) from None
    if not args.no_video:
        select_gl()  # before anything imports mujoco
    from .episodes import verdict
    from .report import summary, write_report
    from .walk import EPISODE_S, MAX_EPISODE_S, headline, plan_episode, walk

    servo = _servo(args)
    profile, why = _pick(gait, args, servo)
    settle = bounded(args.settle, "--settle", low=0, high=MAX_EPISODE_S, unit="s")
    duration = None
    if args.cycles is None:
        duration = bounded(args.duration or EPISODE_S, "--duration", low=0, low_open=True, high=MAX_EPISODE_S, unit="s")
    try:
        plan_episode(gait, profile, args.cycles, duration, settle)  # the length, before a twin is built
    except ValueError as e:
        raise bad("--cycles" if duration is None else "--duration", e) from None
    result = walk(gait, profile, foot=args.foot, cycles=args.cycles, duration=duration, settle=settle,
                  servo=servo, targets="firmware" if args.firmware else "frames", gyro_adapt=args.gyro_adapt)
    choice = {"profile": profile, "reason": why}
    files = write_report(result, args.out, plots=not args.no_plots, video=not args.no_video,
                         extra={"profile_choice": choice})
    s = summary(result)
    s["profile_choice"] = choice
    if args.json:
        s["report_dir"] = str(args.out)
        print(json.dumps(s, indent=2))
    else:
        print(f"profile '{profile}': {why}")
        print(headline(s))
        print(verdict(s))
        print(f"report: {args.out} ({', '.join(sorted(os.path.basename(f) for f in files.values()))})")
    return 0


def add_walk(sub) -> None:
    p = sub.add_parser("walk", help="walk one episode headless; write gcom.csv, summary.json, Figs. 14-16, MP4")
    _gait_args(p)
    p.add_argument("--feet", "--foot", dest="foot", default=None,
                   help="foot design of config/feet.yaml (default: its `default`)")
    p.add_argument("--duration", type=option(low=0, low_open=True, unit="s"), default=None,
                   help="episode length in s of repeated cycles (default 5, the paper's episode; "
                        "ignored with --cycles, which plays start, N cycles and end)")
    p.add_argument("--settle", type=option(low=0, unit="s"), default=0.5, help="s after the end keyframes (with --cycles)")
    p.add_argument("--out", default="out/walk", help="report folder (default out/walk)")
    p.add_argument("--servo-speed", type=option(low=0, low_open=True, unit="deg/s"), default=None, metavar="DEG_S",
                   help="servo speed limit in deg/s (default: the twin's servo; range: config/twin.yaml servo.ranges)")
    p.add_argument("--latency-frames", type=option(integer=True, low=0), default=None, metavar="N",
                   help="servo latency in 20 ms frames (default: the twin's servo; range: config/twin.yaml)")
    p.add_argument("--firmware", action="store_true",
                   help="the real firmware drives the servos: its ELF on an emulated ATmega328P in lockstep "
                        "(docs/sim.md; build it with `make -C firmware fil`); summary.json target_source")
    p.add_argument("--gyro-adapt", action="store_true",
                   help="with --firmware: PLAY with the firmware's gyro-adaptive keyframe clock (docs/adapt.md; "
                        "hand-over edge); summary.json gyro_adapt, clock_correction_ms")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout")
    p.add_argument("--no-video", action="store_true", help="skip the MP4 (no OpenGL needed)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=cmd_walk)


# ---------------------------------------------------------------------- fil-robustness
def cmd_fil_robustness(args) -> int:
    writable_dir(args.out, "--out")
    try:
        firmware_files()
    except FirmwareMissing as e:
        raise bad("--firmware", e) from None
    from .fil_robustness import CASES, run_set, table, totals, write_set

    cases = CASES
    if args.cases:
        names = {c.name: c for c in CASES}
        unknown = [n for n in args.cases.split(",") if n not in names]
        if unknown:
            raise bad("--cases", f"unknown case {unknown[0]!r}; one of {', '.join(names)}")
        cases = tuple(names[n] for n in args.cases.split(","))
    rows = run_set(cases, duration=args.duration, progress=not args.quiet)
    files = write_set(rows, args.out)
    if args.json:
        print(json.dumps({"rows": rows, "totals": totals(rows)}, indent=2))
    else:
        print(table(rows))
        print(f"report: {args.out} ({', '.join(sorted(os.path.basename(str(f)) for f in files.values()))})")
    return 0


def add_fil_robustness(sub) -> None:
    p = sub.add_parser("fil-robustness", help="firmware in the loop: open loop vs the gyro-adaptive clock over "
                                              "servo speed, friction, pushes, slopes and sideways pulls (table + PNG)")
    p.add_argument("--duration", type=option(low=0, low_open=True, high=60, unit="s"), default=5.0,
                   help="episode length in s (default 5, the paper's)")
    p.add_argument("--cases", default="", help="comma-separated case names (default: all of fil_robustness.CASES)")
    p.add_argument("--out", default="out/fil_robustness", help="report folder (table.md, rows.json, robustness.png)")
    p.add_argument("--json", action="store_true", help="print the rows and totals as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_fil_robustness)


# ---------------------------------------------------------------------- tune
def _tune_line(result) -> str:
    sc, st = result.score, result.settings
    amps = f", amplitudes {result.amplitudes}" if result.amplitudes else ""
    if st.constrained:
        lift = "-" if sc.clearance_min_m is None else f"{sc.clearance_min_m * 1000:.2f} mm"
        reach = "-" if sc.reach_min is None else f"{sc.reach_min:.2f}"
        amps += (f"; {'FEASIBLE' if result.feasible else 'INFEASIBLE'} at {st.servo_speed:g} deg/s on "
                 f"{len(result.perturbations)} twins: violation {sc.violation:.3f}, worst-twin reach {reach}, "
                 f"clearance {lift}, {result.trade_off['feasible']} feasible candidates")
    return (f"best: worst-case {sc.score_m * 100:.2f} cm, nominal {sc.nominal_m * 100:.2f} cm in {st.episode_s:g} s = "
            f"{result.speed_m_s * 100:.2f} cm/s{amps} ({result.evaluated} candidates, "
            f"{result.rejected_unreachable} unreachable rejected, {result.workers} workers)")


def cmd_tune(args) -> int:
    from .executor import reach
    from .tune import (
        TuneSettings,
        profile_note,
        tune,
        tuned_gait_header,
        tuning_record,
        write_profile,
        write_tuned_gait,
    )

    _gait(args)
    st = TuneSettings(gait=args.gait, base_profile=args.profile, foot=args.foot, generations=args.generations,
                      population=args.population, elite=args.elite, low=args.low, high=args.high, seed=args.seed,
                      episode_s=args.episode, check_s=args.check, spread=args.spread, workers=args.workers,
                      amplitudes=args.amplitudes, alpha_scale=tuple(args.alpha_scale),
                      step_scale=tuple(args.step_scale), hip_z_offset=tuple(args.hip_z_offset), local=args.local,
                      backend=args.backend, servo_speed=args.servo_speed)
    if args.out_gait and not args.amplitudes:
        raise bad("--out-gait", "--out-gait needs --amplitudes (a timing-only search writes a profile into --gait)")
    if args.servo_speed is not None:
        from .walk import sweep_servo

        sweep_servo(args.servo_speed, "argument --servo-speed:")   # twin.yaml's plausible range
    st.validate()  # ValueError naming the setting: exit 2
    if args.servo_speed is not None and args.plot:
        writable_file(args.plot, "--plot")
    reach(args.ray)
    result = tune(st, progress=not args.quiet, ray_address=args.ray)
    args.write_profile = args.write_profile or result.profile
    if args.servo_speed is not None and args.plot:
        from .plots import fig_tradeoff

        to = result.trade_off
        fig_tradeoff(result.points, args.plot, f"tune --servo-speed {args.servo_speed:g}: {to['candidates']} candidates on "
                     f"{len(result.perturbations)} twins, {to['feasible']} feasible; {to['reaching_on_every_twin']} reach, "
                     f"{to['lifting_on_every_twin']} lift on every twin")
        print(f"wrote {args.plot}", file=sys.stderr)
    src = gait_path(args.gait)
    out = Path(args.out_gait) if args.out_gait else src.with_name(src.stem + "_tuned.yaml")
    if args.json:
        print(json.dumps(result.as_dict(), indent=2))
    else:
        print(_tune_line(result))
        if args.amplitudes:
            print("\n".join("# " + line for line in tuned_gait_header(result, out.stem).splitlines()))
        record = {"note": profile_note(result), "durations": result.durations, "tuning": tuning_record(result)}
        print(dump({"profiles": {args.write_profile: block(record)}}), end="")
    if args.dry_run:
        return 0
    if args.amplitudes:
        write_tuned_gait(out, result, args.write_profile)
        print(f"wrote {out} (profile {args.write_profile}); {src} unchanged", file=sys.stderr)
    else:
        write_profile(result.gait_file, args.write_profile, result)
        print(f"wrote profiles.{args.write_profile} into {result.gait_file}", file=sys.stderr)
    return 0


def add_tune(sub) -> None:
    p = sub.add_parser("tune", help="search the segment durations in the twin (robust, parallel) and write the profile")
    p.add_argument("--gait", default=DEFAULT_GAIT, help=GAIT_HELP)
    p.add_argument("--profile", default=None, help="profile the search starts from (default: the one it writes, "
                   "speed_<S> with --servo-speed S, else sim; else the nearest tuned speed_<S'>; else real)")
    p.add_argument("--write-profile", default=None,
                   help="profile the result is written to (default: speed_<S> with --servo-speed S, else sim)")
    p.add_argument("--servo-speed", type=option(low=0, low_open=True, unit="deg/s"), default=None, metavar="DEG_S",
                   help="tune for this nominal servo speed under the constraints and on the robustness set of "
                        "config/robustness.yaml (range: config/twin.yaml servo.ranges); writes profile speed_<S>")
    _foot_arg(p)
    p.add_argument("--generations", type=option(integer=True, low=1), default=12)
    p.add_argument("--population", type=option(integer=True, low=1), default=16)
    p.add_argument("--elite", type=option(integer=True, low=1), default=4)
    p.add_argument("--low", type=option(low=0, low_open=True, unit="s"), default=None,
                   help="shortest segment, s (default 0.02; with --servo-speed min_segment_frames frames, 0.04)")
    p.add_argument("--high", type=option(low=0, low_open=True, unit="s"), default=None,
                   help="longest segment, s (default 0.5; with --servo-speed 2.0)")
    p.add_argument("--seed", type=option(integer=True, low=0), default=0)
    p.add_argument("--episode", type=option(low=0, low_open=True, unit="s"), default=5.0,
                   help="s per scored episode (the paper's 5 s)")
    p.add_argument("--check", type=option(low=0, unit="s"), default=30.0,
                   help="s the best must walk, on every twin without falling and forward (0: skip)")
    p.add_argument("--spread", type=option(low=0, high=1, high_open=True), default=0.1,
                   help="perturbation of friction, mass, servo speed (0.1 = +-10%%)")
    p.add_argument("--workers", type=option(integer=True, low=0), default=0,
                   help="native threads (--backend batch) or processes (pool); 0 = all cores")
    p.add_argument("--backend", default="batch",
                   help="batch: episodes as native MuJoCo batches in this process (default); pool: spawned "
                        "worker processes; the same results (watschel_sim.tune.BACKENDS; --ray sends them to Ray)")
    _ray_arg(p)
    p.add_argument("--amplitudes", action="store_true",
                   help="also search alpha/stepp_diff scale factors and a hip_z offset of the start and cycle "
                        "keyframes (IK-checked); writes a new gait file (--out-gait), never --gait")
    p.add_argument("--alpha-scale", type=option(), nargs=2, default=[0.5, 1.2], metavar=("LO", "HI"),
                   help="bounds of the factor on alpha (default 0.5 1.2)")
    p.add_argument("--step-scale", type=option(), nargs=2, default=[0.5, 1.3], metavar=("LO", "HI"),
                   help="bounds of the factor on stepp_diff_1/2 (default 0.5 1.3)")
    p.add_argument("--hip-z-offset", type=option(unit="m"), nargs=2, default=[-0.005, 0.005], metavar=("LO", "HI"),
                   help="bounds of the hip_z offset, m (default -0.005 0.005)")
    p.add_argument("--local", type=option(low=0, high=2), default=0.0,
                   help="> 0: generation 0 samples around the start profile with this log-std (0: log-uniform)")
    p.add_argument("--out-gait", default=None,
                   help="with --amplitudes: the new gait file (default config/gaits/<gait>_tuned.yaml)")
    p.add_argument("--plot", default=None, metavar="PNG",
                   help="with --servo-speed: every candidate in the reach-clearance plane (worst twin), a PNG")
    p.add_argument("--dry-run", action="store_true", help="do not write the gait file")
    p.add_argument("--json", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_tune)


# ---------------------------------------------------------------------- feet
def _feet_job(job):
    from .walk import walk

    design, gait, profile, duration, check = job
    r = walk(gait, profile, foot=design, duration=duration, compare=False)
    row = {"foot": design, "distance_m": r.metrics["distance_m"], "speed_m_s": r.metrics["speed_m_s"],
           "fell": r.metrics["fell"], "max_tilt_rad": r.metrics["max_tilt_rad"],
           "y_drift_m": r.metrics["y_drift_m"], "single_support_fraction": r.metrics["single_support_fraction"]}
    if check > 0:
        c = walk(gait, profile, foot=design, duration=check, compare=False)
        row.update(check_s=check, check_distance_m=c.metrics["distance_m"], check_fell=c.metrics["fell"],
                   check_fall_time_s=c.metrics["fall_time_s"])
    return row


def cmd_feet(args) -> int:
    from .description import load_feet
    from .executor import make_executor, reach
    from .walk import MAX_EPISODE_S

    bounded(args.duration, "--duration", low=0, low_open=True, high=MAX_EPISODE_S, unit="s")
    bounded(args.check, "--check", low=0, high=MAX_EPISODE_S, unit="s")
    args.profile, _ = _pick(_gait(args), args)
    feet = load_feet()
    designs = args.designs or list(feet.designs)
    for d in designs:
        if d not in feet.designs:
            raise bad("--designs", f"unknown foot design '{d}'; have {sorted(feet.designs)}")
    jobs = [(d, args.gait, args.profile, args.duration, args.check) for d in designs]
    reach(args.ray)
    with make_executor(min(len(jobs), os.cpu_count() or 1), args.ray) as ex:
        rows = ex.map(_feet_job, jobs)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"gait '{args.gait}' profile '{args.profile}': {args.duration:g} s episode"
          + (f", then {args.check:g} s for falls" if args.check > 0 else ""))
    print(f"| design | distance ({args.duration:g} s) | speed | fell | max tilt | y drift |"
          + (f" distance ({args.check:g} s) | fell ({args.check:g} s) |" if args.check > 0 else ""))
    print("| --- | --- | --- | --- | --- | --- |" + (" --- | --- |" if args.check > 0 else ""))
    for r in rows:
        line = (f"| `{r['foot']}` | {r['distance_m'] * 1000:.1f} mm | {r['speed_m_s'] * 100:.2f} cm/s | "
                f"{'yes' if r['fell'] else 'no'} | {r['max_tilt_rad']:.3f} rad | {r['y_drift_m'] * 1000:.1f} mm |")
        if args.check > 0:
            line += (f" {r['check_distance_m'] * 1000:.1f} mm | "
                     + (f"yes, at {r['check_fall_time_s']:.2f} s" if r["check_fell"] else "no") + " |")
        print(line)
    return 0


def add_feet(sub) -> None:
    p = sub.add_parser("feet", help="the foot-design study (paper Fig. 13): distance and falls per design")
    p.add_argument("--gait", default=DEFAULT_GAIT, help=GAIT_HELP)
    p.add_argument("--profile", default=None, help=PROFILE_HELP)
    p.add_argument("--designs", nargs="*", default=None, help="designs of config/feet.yaml (default: all)")
    p.add_argument("--duration", type=option(low=0, low_open=True, unit="s"), default=5.0)
    p.add_argument("--check", type=option(low=0, unit="s"), default=30.0,
                   help="s of a second episode counting falls (0: skip)")
    _ray_arg(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_feet)


# ---------------------------------------------------------------------- sweep-speed
def number_list(**bounds):
    """An argparse type: comma-separated numbers, each checked as option(**bounds)."""
    one = option(**bounds)

    def convert(text: str):
        items = [t.strip() for t in text.split(",")]
        if not text.strip() or any(not t for t in items):
            raise argparse.ArgumentTypeError(f"must be a comma-separated list of numbers, got {text!r}")
        return [one(t) for t in items]

    convert.__name__ = "list"
    return convert


def cmd_sweep_speed(args) -> int:
    from tqdm import tqdm

    from .episodes import sweep_profiles
    from .executor import make_executor, reach
    from .plots import fig_distance_vs_speed
    from .report import write_sweep_csv
    from .tune import MAX_WORKERS
    from .walk import MAX_EPISODE_S, SWEEP_SPEEDS_DEG_S, sweep_episode, sweep_servo

    gait = _gait(argparse.Namespace(gait=args.gait, profile=None))
    profiles = sweep_profiles(gait) if args.profiles is None else [p.strip() for p in args.profiles.split(",")]
    for p in profiles:
        if not p:
            raise bad("--profiles", f"an empty profile name in {args.profiles!r}")
        try:
            gait.durations(p)
        except ValueError as e:
            raise bad("--profiles", e) from None
    bounded(args.duration, "--duration", low=0, low_open=True, high=MAX_EPISODE_S, unit="s")
    bounded(args.workers, "--workers", low=0, high=MAX_WORKERS, integer=True)
    speeds = SWEEP_SPEEDS_DEG_S if args.speeds is None else args.speeds
    for v in speeds:
        sweep_servo(v, "--speeds")   # each in twin.yaml's plausible range
    reach(args.ray)
    writable_dir(args.out, "--out")
    jobs = [(args.gait, p, v, args.foot, args.duration) for p in profiles for v in speeds]
    workers = min(len(jobs), args.workers or os.cpu_count() or 1)
    with (make_executor(workers, args.ray, in_process=workers == 1) as ex,
          tqdm(total=len(jobs), desc="sweep-speed", unit="episode", disable=args.quiet, dynamic_ncols=True) as bar):
        rows = ex.map(sweep_episode, jobs, on_result=lambda i, r: bar.update(1))
    csv_path = write_sweep_csv(rows, Path(args.out) / "sweep_speed.csv")
    png = fig_distance_vs_speed(rows, Path(args.out) / "fig_distance_vs_servo_speed.png",
                                f"gait {gait.name}, foot {rows[0]['foot']}: distance in "
                                f"{args.duration:g} s against the servo speed")
    if args.json:
        print(json.dumps({"rows": rows, "csv": str(csv_path), "png": png}, indent=2))
        return 0
    print(f"| profile | servo | distance ({args.duration:g} s) | reach min | clearance min | single support | fell |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        reach, lift = r["keyframe_reach_min"], r["foot_clearance_min_m"]
        print(f"| `{r['profile']}` | {r['servo_speed_deg_s']:g} deg/s | {r['distance_m'] * 1000:.1f} mm | "
              f"{'-' if reach is None else f'{reach:.2f}'} | {'-' if lift is None else f'{lift * 1000:.2f} mm'} | "
              f"{r['single_support_fraction'] * 100:.0f} % | "
              + (f"yes, at {r['fall_time_s']:.2f} s" if r["fell"] else "no") + " |")
    print(f"wrote {csv_path}, {png}")
    return 0


def add_sweep_speed(sub) -> None:
    p = sub.add_parser("sweep-speed", help="distance, keyframe reach, foot clearance against the servo speed, per "
                       "timing profile of a gait: a CSV and a PNG")
    p.add_argument("--gait", default=DEFAULT_GAIT, help=GAIT_HELP)
    p.add_argument("--profiles", default=None, help="comma-separated timing profiles (default: the gait's "
                   "speed_<S> profiles and real; sim,real for a gait without speed_<S> profiles)")
    p.add_argument("--speeds", type=number_list(low=0, low_open=True, unit="deg/s"),
                   default=None, help="comma-separated servo speeds in deg/s (default: walk.SWEEP_SPEEDS_DEG_S, "
                                      "issue 11's five from 50 to 600; range: config/twin.yaml servo.ranges)")
    _foot_arg(p)
    p.add_argument("--duration", type=option(low=0, low_open=True, unit="s"), default=5.0, help="s per episode")
    p.add_argument("--out", default="out/sweep", help="folder of sweep_speed.csv and the PNG (default out/sweep)")
    p.add_argument("--workers", type=option(integer=True, low=0), default=0, help="processes (0 = all cores)")
    _ray_arg(p)
    p.add_argument("--json", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep_speed)


# ---------------------------------------------------------------------- robustness
ROBUSTNESS_COLUMNS = ("perturbation", "distance_m", "fell", "fall_time_s", "reach_min", "reach_worst_keyframe",
                      "clearance_min_m", "clearance_worst_step", "single_support_fraction", "check_distance_m",
                      "check_fell", "check_reach_min", "check_clearance_min_m", "check_met")


def cmd_robustness(args) -> int:
    import csv

    from tqdm import tqdm

    from .episodes import EpisodeTask, load_robustness, run_episode
    from .executor import make_executor, reach
    from .plots import fig_robustness
    from .tune import MAX_WORKERS, tuned_keys
    from .walk import MAX_EPISODE_S

    gait = _gait(args)
    if args.servo_speed is not None:
        from .walk import sweep_servo

        sweep_servo(args.servo_speed, "argument --servo-speed:")
    profile, why = _pick(gait, args)
    duration = bounded(args.duration, "--duration", low=0, low_open=True, high=MAX_EPISODE_S, unit="s")
    check = bounded(args.check, "--check", low=0, high=MAX_EPISODE_S, unit="s")
    bounded(args.workers, "--workers", low=0, high=MAX_WORKERS, integer=True)
    writable_dir(args.out, "--out")
    rob = load_robustness()
    twins = rob.twins("corners" if args.corners else None)
    durations = tuple(sorted(gait.durations(profile).items()))
    short = rob.constraints.short_segments(dict(durations), tuned_keys(gait))
    tasks = [EpisodeTask(str(gait_path(args.gait)), durations, args.foot, p, args.servo_speed, duration) for p in twins]
    if check > 0:
        tasks += [EpisodeTask(str(gait_path(args.gait)), durations, args.foot, p, args.servo_speed, check) for p in twins]
    workers = min(len(tasks), args.workers or os.cpu_count() or 1)
    reach(args.ray)
    with tqdm(total=len(tasks), desc="robustness", unit="episode", disable=args.quiet, dynamic_ncols=True) as bar, \
            make_executor(workers, args.ray, in_process=workers == 1 and args.ray is None) as ex:
        outs = ex.map(run_episode, tasks, on_result=lambda i, r: bar.update(1))
    rows = outs[:len(twins)]
    c = rob.constraints
    for r, o in zip(rows, outs[len(twins):]):
        r.update(check_distance_m=o["distance_m"], check_fell=o["fell"], check_reach_min=o["reach_min"],
                 check_clearance_min_m=o["clearance_min_m"], check_met=c.met(o))
    feasible = not short and c.feasible(rows)
    holds = feasible and all(r["check_met"] for r in rows) if check > 0 else None
    speed = "the twin's servo" if args.servo_speed is None else f"{args.servo_speed:g} deg/s nominal"
    out = Path(args.out)
    with open(out / "robustness.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(ROBUSTNESS_COLUMNS)
        for r in rows:
            w.writerow(["" if r.get(k) is None else (int(r[k]) if isinstance(r[k], bool) else r[k])
                        for k in ROBUSTNESS_COLUMNS])
    png = fig_robustness(rows, out / "fig_robustness.png",
                         f"gait {gait.name}, profile {profile}, servo {speed}: {len(rows)} twins, {duration:g} s"
                         + (" - meets every constraint" if feasible else " - does not meet every constraint"))
    doc = {"gait": gait.name, "profile": profile, "profile_choice": {"profile": profile, "reason": why},
           "servo_speed_deg_s": args.servo_speed, "twins": "corners" if args.corners else rob.mode,
           "duration_s": duration, "check_s": check, "constraints": c.as_dict(), "short_segments": short,
           "feasible": feasible, "holds_over_check": holds, "violation": c.violation(rows) + len(short), "rows": rows,
           "csv": str(out / "robustness.csv"), "png": png}
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    print(f"gait '{gait.name}' profile '{profile}' ({why}), servo {speed}, {len(rows)} twins "
          f"({doc['twins']}), {duration:g} s" + (f", then {check:g} s" if check > 0 else ""))
    if short:
        print(f"segments shorter than {c.min_segment_frames} frames ({c.min_segment_s:g} s): {', '.join(short)}")
    print(f"| twin | distance ({duration:g} s) | fell | reach min | clearance min | single support |"
          + (f" distance ({check:g} s) | fell ({check:g} s) | reach min ({check:g} s) | clearance min ({check:g} s) |"
             if check > 0 else ""))
    print("| --- | --- | --- | --- | --- | --- |" + (" --- | --- | --- | --- |" if check > 0 else ""))
    for r in rows:
        reach, lift = r["reach_min"], r["clearance_min_m"]
        line = (f"| {r['perturbation']} | {r['distance_m'] * 1000:.1f} mm | {'yes' if r['fell'] else 'no'} | "
                f"{'-' if reach is None else f'{reach:.2f}'} ({r['reach_worst_keyframe']}) | "
                f"{'-' if lift is None else f'{lift * 1000:.2f} mm'} ({r['clearance_worst_step']}) | "
                f"{r['single_support_fraction'] * 100:.0f} % |")
        if check > 0:
            cr, cl = r["check_reach_min"], r["check_clearance_min_m"]
            line += (f" {r['check_distance_m'] * 1000:.1f} mm | {'yes' if r['check_fell'] else 'no'} | "
                     f"{'-' if cr is None else f'{cr:.2f}'} | {'-' if cl is None else f'{cl * 1000:.2f} mm'} |")
        print(line)
    over = "" if holds is None else (f"; over the {check:g} s check: " + ("holds on every twin" if holds else
                                     "does NOT hold on every twin"))
    print(("meets every constraint" if feasible else "does NOT meet every constraint")
          + f" (reach >= {c.reach_min:g}, clearance >= {c.clearance_min_m * 1000:g} mm, forward, no fall; "
            f"violation {doc['violation']:.3f}){over}; wrote {out / 'robustness.csv'}, {png}")
    return 0


def _nominal_speed_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--servo-speed", type=option(low=0, low_open=True, unit="deg/s"), default=None, metavar="DEG_S",
                   help="nominal servo speed in deg/s (default: the twin's servo); picks profile speed_<S> without "
                        "--profile")


def add_robustness(sub) -> None:
    p = sub.add_parser("robustness", help="one timing profile on the robustness set of config/robustness.yaml: "
                       "distance, fall, reach, clearance per twin; a CSV and a PNG")
    _gait_args(p)
    _foot_arg(p)
    _nominal_speed_arg(p)
    p.add_argument("--corners", action="store_true",
                   help="every combination of the extreme levels (16 twins) instead of config's one-at-a-time set")
    p.add_argument("--duration", type=option(low=0, low_open=True, unit="s"), default=5.0, help="s per episode")
    p.add_argument("--check", type=option(low=0, unit="s"), default=30.0,
                   help="s of a second episode per twin for falls (0: skip)")
    p.add_argument("--out", default="out/robustness", help="folder of robustness.csv and fig_robustness.png")
    p.add_argument("--workers", type=option(integer=True, low=0), default=0, help="processes (0 = all cores)")
    _ray_arg(p)
    p.add_argument("--json", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_robustness)


# ---------------------------------------------------------------------- sweep (a grid)
def name_list(text: str):
    """An argparse type: comma-separated names."""
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        raise argparse.ArgumentTypeError(f"must be a comma-separated list of names, got {text!r}")
    return items


def _sweep_grid(args):
    """The checked Grid of --grid or of the axis options (not both); errors name the option or the file's key."""
    from .description import load_feet
    from .sweep import AXIS_KEYS, AXIS_OPTIONS, load_grid, make_grid

    given = {a: getattr(args, k) for k, a in AXIS_KEYS.items() if getattr(args, k) is not None}
    if args.grid is not None:
        if given:
            raise bad("--grid", f"give the axes in the grid file or as options, not both (got "
                                f"{', '.join(AXIS_OPTIONS[a] for a in given)} too)")
        try:
            axes = load_grid(args.grid)
        except ValueError as e:
            raise bad("--grid", e) from None
        return make_grid(axes, {a: f"{args.grid}: '{k}'" for k, a in AXIS_KEYS.items()})
    if given.get("foot") == ["all"]:
        given["foot"] = list(load_feet().designs)
    return make_grid(given)


def cmd_sweep(args) -> int:
    from tqdm import tqdm

    from .executor import make_executor, reach
    from .plots import fig_sweep_heatmap
    from .sweep import AXIS_LABELS, METRICS, axis_name, best_row, sweep_point, sweep_tasks, write_results
    from .tune import MAX_WORKERS
    from .walk import MAX_EPISODE_S

    gait = _gait(args)
    args.profile, _ = _pick(gait, args)
    bounded(args.workers, "--workers", low=0, high=MAX_WORKERS, integer=True)
    bounded(args.duration, "--duration", low=0, low_open=True, high=MAX_EPISODE_S, unit="s")
    grid = _sweep_grid(args)
    tasks = sweep_tasks(gait, args.profile, grid, args.duration,
                        f"{args.grid}: 'timing_scale'" if args.grid else "--timing-scale")
    vary = grid.varying() + [a for a in grid.axes if a not in grid.varying()]
    if args.heatmap is not None and len(args.heatmap) != 2:
        raise bad("--heatmap", f"needs two axes X,Y, got {','.join(args.heatmap)!r}")
    x, y = (axis_name(a) for a in args.heatmap) if args.heatmap else (vary[0], vary[1])
    if x == y:
        raise bad("--heatmap", f"needs two different axes, got {x} twice")
    reach(args.ray)
    writable_dir(args.out, "--out")
    workers = min(len(tasks), args.workers or os.cpu_count() or 1)
    with (make_executor(workers, args.ray, in_process=workers == 1) as ex,
          tqdm(total=len(tasks), desc="sweep", unit="point", disable=args.quiet, dynamic_ncols=True) as bar):
        rows = ex.map(sweep_point, tasks, on_result=lambda i, r: bar.update(1))
    out = Path(args.out)
    csv_path = write_results(rows, out / "results.csv")
    pngs = [] if args.no_plots else [
        fig_sweep_heatmap(rows, grid.axes, x, y, m, out / f"heatmap_{m}.png",
                          f"gait {gait.name}, profile {args.profile}, {args.duration:g} s episodes", AXIS_LABELS)
        for m in METRICS]
    best = best_row(rows)
    if args.json:
        print(json.dumps({"rows": rows, "csv": str(csv_path), "png": pngs, "axes": grid.axes}, indent=2))
        return 0
    sizes = " x ".join(f"{len(v)} {a}" for a, v in grid.axes.items())
    fell = sum(bool(r["fell"]) for r in rows)
    print(f"{len(rows)} points ({sizes}), {fell} fell; " + (
        "furthest without falling: " + ", ".join(f"{a} {best[a]}" for a in grid.axes)
        + f": {best['distance_m'] * 1000:.1f} mm in {args.duration:g} s" if best else "every point fell"))
    print(f"wrote {csv_path}" + (f", {len(pngs)} heat maps ({x} x {y})" if pngs else ""))
    return 0


def add_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="one episode per point of a grid (foot designs x servo speeds x timing scale x "
                       "friction): results.csv and heat maps (docs/sweeps.md)")
    p.add_argument("--gait", default=DEFAULT_GAIT, help=GAIT_HELP)
    p.add_argument("--profile", default=None, help="timing profile the timing scale applies to (default: "
                   "as walk picks it for the twin's servo)")
    p.add_argument("--feet", type=name_list, default=None, metavar="A,B",
                   help="foot designs of config/feet.yaml, comma-separated, or 'all' (default: its `default`)")
    p.add_argument("--servo-speeds", type=number_list(low=0, low_open=True, unit="deg/s"), default=None,
                   metavar="V,..", help="servo speeds in deg/s (default: the twin's; range: config/twin.yaml)")
    p.add_argument("--timing-scale", type=number_list(low=0, low_open=True), default=None, metavar="S,..",
                   help="factors on every segment duration of --profile, in [0.1, 10] (default 1)")
    p.add_argument("--friction", type=number_list(low=0, low_open=True), default=None, metavar="F,..",
                   help="factors on the soles' sliding friction, in [0.05, 10] (default 1)")
    p.add_argument("--grid", default=None, metavar="FILE.yaml",
                   help="the axes as a YAML mapping (feet, servo_speeds, timing_scale, friction: lists) instead")
    p.add_argument("--duration", type=option(low=0, low_open=True, unit="s"), default=5.0, help="s per episode")
    p.add_argument("--heatmap", type=name_list, default=None, metavar="X,Y",
                   help="the heat maps' axes: foot, servo_speed, timing_scale, friction (default: the first two "
                        "that vary)")
    p.add_argument("--out", default="out/grid", help="folder of results.csv and the heat maps (default out/grid)")
    p.add_argument("--workers", type=option(integer=True, low=0), default=0, help="processes (0 = all cores)")
    _ray_arg(p)
    p.add_argument("--no-plots", action="store_true", help="skip the heat maps")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)


# ---------------------------------------------------------------------- throw (the lean-throw map)
def _throw_table(rows: list[dict]) -> str:
    lines = ["| variant | alpha | factor | segment | reach | left foot clearance | peak roll (commanded) | fell | ok |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        if r["skipped"]:
            lines.append(f"| {r['variant']} | {r['alpha_rad']:g} rad | {r['factor']:g} | skipped: {r['skipped']} "
                         "| | | | | |")
            continue
        reach, lift = r["reach"], r["clearance_m"]
        lines.append(f"| {r['variant']} | {r['alpha_rad']:g} rad | {r['factor']:g} | {r['segment_s'] * 1000:.0f} ms | "
                     f"{'-' if reach is None else f'{reach:.2f}'} | {'-' if lift is None else f'{lift * 1000:.1f} mm'} | "
                     f"{r['roll_peak_rad']:.2f} ({r['roll_commanded_rad']:.2f}) rad | "
                     + (f"yes, at {r['fall_time_s']:.2f} s" if r["fell"] else "no") + f" | {'yes' if r['ok'] else 'no'} |")
    return "\n".join(lines)


def cmd_throw(args) -> int:
    from tqdm import tqdm

    from watschel_core.files import write_table

    from .episodes import load_robustness
    from .plots import fig_throw
    from .throw import ALPHAS_RAD, COLUMNS, FACTORS, SPEEDS_DEG_S, VARIANTS, check_grid, summarize, throw_map

    names = {k: f"argument --{k}:" for k in ("speeds", "alphas", "factors", "variants")}
    axes = check_grid(args.speeds or SPEEDS_DEG_S, args.alphas or ALPHAS_RAD, args.factors or FACTORS,
                      args.variants or VARIANTS, names)
    if args.foot is not None:
        _check_feet([args.foot], "--foot")
    writable_dir(args.out, "--out")
    n = len(axes[0]) * len(axes[1]) * len(axes[2]) * len(axes[3])
    with tqdm(total=n, desc="throw", unit="episode", disable=args.quiet, dynamic_ncols=True) as bar:
        rows = throw_map(*axes, foot=args.foot, on_row=lambda r: bar.update(1))
    c = load_robustness().constraints
    out = Path(args.out)
    csv_path = write_table(out / "throw.csv", COLUMNS, rows)
    foot = rows[0]["foot"]
    png = fig_throw(rows, out / "fig_throw.png", f"watschel-sim throw, foot {foot}: the left foot's lift over the "
                    "throw -alpha -> +alpha (pure, drag) or stand -> +alpha (from_stand)")
    per_speed = summarize(rows, c)
    doc = {"foot": foot, "constraints": c.as_dict(), "speeds_deg_s": axes[0], "alphas_rad": axes[1],
           "factors": axes[2], "variants": axes[3], "per_speed": per_speed,
           "files": {"csv": csv_path.name, "png": Path(png).name}}
    if _summary(out, doc, rows, args.json):
        return 0
    for key, s in per_speed.items():
        print(f"\n### {key} deg/s, foot {foot}")
        print(_throw_table([r for r in rows if r["servo_speed_deg_s"] == s["servo_speed_deg_s"]]))
        print(s["verdict"])
    print(f"\nwrote {csv_path}, {out / 'summary.json'}, {png}")
    return 0


def _summary(out: Path, doc: dict, rows: list, as_json: bool) -> bool:
    """Write out/summary.json; with --json also print it with the rows (True: the caller prints nothing else)."""
    with open(out / "summary.json", "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")
    if as_json:
        print(json.dumps(dict(doc, rows=rows), indent=2))
    return as_json


def add_throw(sub) -> None:
    p = sub.add_parser("throw", help="the lean-throw map: can the servo throw the body over so that the unloaded "
                       "foot lifts 2 mm while the joints reach 0.8 of the move, without a fall (docs/walk.md)")
    p.add_argument("--speeds", type=number_list(low=0, low_open=True, unit="deg/s"), default=None, metavar="V,..",
                   help="servo speeds in deg/s (default 50,100,200,400,600; range: config/twin.yaml servo.ranges)")
    p.add_argument("--alphas", type=number_list(low=0, low_open=True, high=math.pi / 2, high_open=True, unit="rad"),
                   default=None, metavar="A,..", help="lean amplitudes in rad, in (0, pi/2) (default 0.1,0.15,0.2,0.25,0.3)")
    p.add_argument("--factors", type=number_list(low=0, low_open=True), default=None, metavar="K,..",
                   help="the throw lasts K x its largest joint travel / the servo speed, K in (0, 10] "
                        "(default 1,1.3,1.6,2), at least 2 servo frames")
    p.add_argument("--variants", type=name_list, default=None, metavar="V,..",
                   help="pure (only the roll), drag (the left foot also moves 2 cm), from_stand (no left lean "
                        "first); default all three")
    _foot_arg(p)
    p.add_argument("--out", default="out/throw", help="folder of throw.csv, summary.json, fig_throw.png "
                                                      "(default out/throw)")
    p.add_argument("--json", action="store_true", help="print summary.json with the rows")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_throw)


# ---------------------------------------------------------------------- sensitivity
def cmd_sensitivity(args) -> int:
    from tqdm import tqdm

    from watschel_core.files import write_table

    from .episodes import load_robustness
    from .executor import make_executor
    from .model import load_servo
    from .plots import fig_sensitivity
    from .sensitivity import (
        COLUMNS,
        MAX_CHANGES,
        SHIFTS_S,
        default_servo_values,
        foot_changes,
        run_changes,
        servo_changes,
        summarize,
        timing_changes,
    )
    from .tune import MAX_WORKERS
    from .walk import MAX_EPISODE_S, sweep_servo

    gait = _gait(args)
    servo = load_servo() if args.servo_speed is None else sweep_servo(args.servo_speed, "argument --servo-speed:")
    speed = math.degrees(servo.speed)
    profile, why = _pick(gait, args, servo)
    duration = bounded(args.duration, "--duration", low=0, low_open=True, high=MAX_EPISODE_S, unit="s")
    bounded(args.workers, "--workers", low=0, high=MAX_WORKERS, integer=True)
    feet = _check_feet([args.foot] if args.foot else [], "--foot")
    _check_feet(args.feet or [], "--feet")
    nominal_foot = args.foot or feet.default
    values = {k: v if getattr(args, k) is None else getattr(args, k) for k, v in default_servo_values(servo).items()}
    changes = []
    for k, v in values.items():
        try:
            changes += servo_changes(servo, **{k: v})
        except ValueError as e:
            raise bad(f"--{k}", e) from None
    changes += foot_changes(args.feet if args.feet is not None else list(feet.designs), nominal_foot)
    shifts = [v / 1000.0 for v in args.shift_ms] if args.shift_ms is not None else list(SHIFTS_S)
    changes += timing_changes(gait, profile, shifts)
    if len(changes) + 1 > MAX_CHANGES:
        raise bad("--shift-ms", f"{len(changes) + 1} episodes: at most {MAX_CHANGES} per call")
    writable_dir(args.out, "--out")
    workers = min(len(changes) + 1, args.workers or os.cpu_count() or 1)
    with tqdm(total=len(changes) + 1, desc="sensitivity", unit="episode", disable=args.quiet, dynamic_ncols=True) as bar, \
            make_executor(workers, None, in_process=workers == 1) as ex:
        rows = run_changes(gait_path(args.gait), profile, speed, changes, duration, args.foot, executor=ex,
                           on_row=lambda r: bar.update(1))
    out = Path(args.out)
    csv_path = write_table(out / "sensitivity.csv", COLUMNS, rows)
    title = f"gait {gait.name}, profile {profile}, servo {speed:g} deg/s, foot {nominal_foot}, {duration:g} s"
    png = fig_sensitivity(rows, out / "fig_sensitivity.png", f"watschel-sim sensitivity: {title}")
    summary = summarize(rows)
    doc = {"gait": gait.name, "profile": profile, "profile_choice": {"profile": profile, "reason": why},
           "servo_speed_deg_s": speed, "foot": nominal_foot, "duration_s": duration,
           "constraints": load_robustness().constraints.as_dict(), **summary,
           "files": {"csv": csv_path.name, "png": Path(png).name}}
    if _summary(out, doc, rows, args.json):
        return 0
    print(f"{title} (profile: {why}); one change at a time from the nominal twin")
    print("| change | distance | fell | reach min | clearance min | every constraint |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        if r["skipped"]:
            print(f"| {r['change']} | skipped: {r['skipped']} | | | | |")
            continue
        reach, lift = r["reach_min"], r["clearance_min_m"]
        print(f"| {r['change']} | {r['distance_m'] * 1000:.1f} mm | {'yes' if r['fell'] else 'no'} | "
              f"{'-' if reach is None else f'{reach:.3f}'} ({r['reach_worst_keyframe']}) | "
              f"{'-' if lift is None else f'{lift * 1000:.2f} mm'} ({r['clearance_worst_step']}) | "
              f"{'yes' if r['met'] else 'no'} |")
    print(summary["verdict"])
    print(f"wrote {csv_path}, {out / 'summary.json'}, {png}")
    return 0


def add_sensitivity(sub) -> None:
    p = sub.add_parser("sensitivity", help="one profile on the nominal twin with one unmeasured thing changed at a time "
                       "(servo kp, kv, deadband, torque; the foot; each segment +-5 ms): which keep every constraint")
    _gait_args(p)
    _foot_arg(p)
    _nominal_speed_arg(p)
    for k, unit, default in (("kp", "N m/rad", "x0.67, 0.83, 1.17, 1.33, 2 the twin's"),
                             ("kv", "N m s/rad", "x0.6, 1.6 the twin's"), ("deadband", "us", "5,10"),
                             ("torque", "N m", "x0.75, 1.25 the twin's")):
        p.add_argument(f"--{k}", type=number_list(low=0, unit=unit), default=None, metavar="V,..",
                       help=f"servo {k} values, {unit} (default {default}; range: config/twin.yaml servo.ranges)")
    p.add_argument("--feet", type=name_list, default=None, metavar="F,..",
                   help="foot designs to try instead of the nominal one (default: every other design of config/feet.yaml)")
    p.add_argument("--shift-ms", type=number_list(low=-1000, high=1000, unit="ms"), default=None, metavar="MS,..",
                   help="each tuned segment shifted by each value, one at a time (default -5,5; a list that starts "
                        "negative needs the =: --shift-ms=-10,10)")
    p.add_argument("--duration", type=option(low=0, low_open=True, unit="s"), default=5.0,
                   help="s per episode (the paper's 5)")
    p.add_argument("--workers", type=option(integer=True, low=0), default=0, help="processes (0 = all cores)")
    p.add_argument("--out", default="out/sensitivity",
                   help="folder of sensitivity.csv, summary.json, fig_sensitivity.png (default out/sensitivity)")
    p.add_argument("--json", action="store_true", help="print summary.json with the rows")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sensitivity)


# ---------------------------------------------------------------------- identify
def cmd_identify(args) -> int:
    from .identify import main as identify_main

    return identify_main(args.rest, prog="watschel-sim identify")


def add_identify(sub) -> None:
    # The options are identify's own (watschel_sim.identify.add_arguments), parsed by its main: that module
    # imports mujoco, which must not happen while the parser is built (render.select_gl first). This parser
    # has no option prefix, so it hands every word, options included, to identify's.
    p = sub.add_parser("identify", add_help=False, prefix_chars="\x00", help="fit the servo model to a recorded step response "
                       "(STEP.csv: time, commanded pulse, horn angle) and write config/servo_identified.yaml")
    p.add_argument("rest", nargs="*", help="STEP.csv and identify's options (--help)")
    p.set_defaults(func=cmd_identify)


# ---------------------------------------------------------------------- replay
def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def recorded_walk(path: str):
    """(sequence, t0, gcom times (n,), gcom xy (n, 2)) of the last keyframe_sequence in a twin_node bag;
    t0 is the twin's sim time when it arrived (the gcom stamp published last before it). BagError/ValueError."""
    msgs = read_messages(path)
    seqs = [(t, m) for topic, _, t, m in msgs if topic.rsplit("/", 1)[-1] == TOPIC]
    gcom = [(t, m) for topic, _, t, m in msgs if topic.rsplit("/", 1)[-1] == "gcom"]
    if not seqs or not gcom:
        raise ValueError(f"{path}: the bag needs {TOPIC} and gcom messages (a twin_node recording); it has "
                         f"{len(seqs)} and {len(gcom)}")
    t_seq, msg = seqs[-1]
    seq = KeyframeSequence.from_msg(msg)   # SequenceError (a ValueError) if malformed
    before = [m for t, m in gcom if t <= t_seq]
    t0 = _stamp(before[-1]) if before else _stamp(gcom[0][1])
    times = np.array([_stamp(m) for _, m in gcom])
    xy = np.array([[m.point.x, m.point.y] for _, m in gcom])
    return seq, t0, times, xy


def cmd_replay(args) -> int:
    seq, t0, times, xy = recorded_walk(args.bag)
    from .description import load_feet
    from .twin import Twin

    recorded_foot = read_description(args.bag).get("watschel.foot")
    foot = args.foot or recorded_foot       # the design the recording says it ran with, unless --feet is given
    if foot is not None and foot not in load_feet().designs:
        raise ValueError(f"{args.bag}: foot design {foot!r} is not in config/feet.yaml")
    twin = Twin(foot)
    twin.advance(t0)             # stand as long as the recorded twin stood
    twin.start(seq)
    run = twin.advance(seq.duration + args.settle)
    t = twin.time - run.duration + run.time   # absolute sim times of the replay's steps
    keep = (t >= times[0]) & (t <= times[-1])
    if not keep.any():
        raise ValueError(f"{args.bag}: no recorded gcom after the sequence started (sim time {t0:.3f} s)")
    rec = np.column_stack([np.interp(t[keep], times, xy[:, k]) for k in (0, 1)])
    diff = np.linalg.norm(run.gcom[keep] - rec, axis=1)
    d_new = float(run.gcom[keep][-1, 0] - run.gcom[keep][0, 0])
    d_rec = float(rec[-1, 0] - rec[0, 0])
    print(f"replayed {len(seq)} keyframes ({seq.duration:.3f} s) from {args.bag} at sim time t0 = {t0:.3f} s over "
          f"{t[keep][-1] - t[keep][0]:.2f} s: distance {d_new * 100:.2f} cm (recorded {d_rec * 100:.2f} cm, "
          f"difference {(d_new - d_rec) * 1000:+.2f} mm); gCoM difference max {diff.max() * 1000:.2f} mm, "
          f"RMS {np.sqrt(np.mean(diff ** 2)) * 1000:.2f} mm; fell: {run.fell}")
    return 0


def add_replay(sub) -> None:
    p = sub.add_parser("replay", help="play a recorded bag's keyframe_sequence in the twin and compare the gCoM "
                                      "with the recorded one")
    p.add_argument("bag", help="a rosbag2 folder twin_node recorded (parameter `record`)")
    p.add_argument("--feet", "--foot", dest="foot", default=None,
                   help="foot design to replay with (default: the one the bag's metadata names, else config/feet.yaml's)")
    p.add_argument("--settle", type=option(low=0, high=60, unit="s"), default=0.5,
                   help="s compared after the sequence ends (twin_node's `settle`, default 0.5)")
    p.set_defaults(func=cmd_replay)


SUBCOMMANDS = [add_render, add_walk, add_fil_robustness, add_tune, add_feet, add_sweep_speed, add_sweep, add_robustness,
               add_throw, add_sensitivity, add_identify, add_replay]


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog="watschel-sim", description="Watschel's MuJoCo digital twin")
    sub = ap.add_subparsers(dest="command", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    return ap


@pipe_safe
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:   # the reader of stdout is gone (`| head`): pipe_safe ends quietly, status 141
        raise
    except (ValueError, OSError, RuntimeError) as e:  # ConfigError, SequenceError are ValueErrors
        print(f"watschel-sim {args.command}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
