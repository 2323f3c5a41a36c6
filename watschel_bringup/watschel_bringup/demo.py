"""The main job (`make demo`): the default gait through the whole pipeline over ROS 2, walked by the twin.

1. 3D-LIP plan (watschel_lip, config/lip_paper.yaml): the footstep table of the reference pattern.
2. keyframe_publisher (its own process) loads the gait (default: the waddle, watschel_keyframes.gait.DEFAULT_GAIT)
   with the timing profile tuned for the servo speed, solves the IK and publishes `keyframe_sequence`
   (latched); this process receives it too and prints the table.
3. twin_node (its own process, headless, `rate` x faster than real time, its servo at --servo-speed) plays
   the sequence and
   writes the walk report (gcom.csv, summary.json, Figs. 14-16 with the matched LIP reference, MP4)
   into --out, then announces it on `walk_report`; this process prints where and the headline numbers.
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import time

from watschel_core.cli import Parser, option
from watschel_core.config import load_geometry
from watschel_core.sequence import KeyframeSequence, check_count
from watschel_keyframes.gait import DEFAULT_GAIT, Gait, gait_path, load_gait
from watschel_keyframes.ros import receive_sequence
from watschel_keyframes.table import keyframe_table
from watschel_lip.report import footstep_table
from watschel_sim.episodes import pick_profile, verdict
from watschel_sim.model import load_servo
from watschel_sim.render import available_gl
from watschel_sim.walk import EPISODE_S, headline, sweep_servo

from .ros import receive_report

# deg/s: the demo's servo. Not measured: a loaded 9 g analog servo (sold at 500-600 deg/s unloaded), where the
# waddle's speed_400 profile meets the twin's constraints; at the paper's 50 deg/s (the twin's nominal servo)
# no gait lifts a foot (docs/walk.md). --servo-speed 0 plays the twin's own servo (nominal or identified).
DEMO_SERVO_SPEED = 400.0


class OptionError(ValueError):
    """A command-line value the demo refuses: one line naming the option, exit status 2."""

    def __init__(self, option: str, reason):
        super().__init__(f"argument {option}: {reason}")


def parser() -> Parser:
    ap = Parser(prog="watschel-demo", description=__doc__.splitlines()[0])
    ap.add_argument("--gait", default=DEFAULT_GAIT, help=f"gait name in config/gaits/ or a path (default {DEFAULT_GAIT})")
    ap.add_argument("--profile", default=None, help="timing profile (default: the gait's speed_<S> for the servo "
                    "speed S, or the nearest tuned one; sim for a gait without speed_<S> profiles)")
    ap.add_argument("--servo-speed", type=option(low=0, unit="deg/s"), default=DEMO_SERVO_SPEED, metavar="DEG_S",
                    help=f"the twin's servo speed limit (default {DEMO_SERVO_SPEED:g}, an assumed loaded 9 g servo; "
                         "0: the twin's own servo, the paper's 50 deg/s or config/servo_identified.yaml)")
    ap.add_argument("--cycles", type=option(integer=True, low=0), default=None,
                    help=f"gait cycles (default: enough for the paper's {EPISODE_S:g} s episode)")
    ap.add_argument("--foot", default="", help="foot design of config/feet.yaml ('' = default)")
    ap.add_argument("--rate", type=option(low=0, low_open=True), default=5.0,
                    help="twin sim seconds per wall second (default 5)")
    ap.add_argument("--out", default="out/demo", help="report folder (default out/demo)")
    ap.add_argument("--no-video", action="store_true", help="skip the MP4")
    ap.add_argument("--timeout", type=option(low=0, low_open=True, high=3600, unit="s"), default=120.0,
                    help="s to wait for the twin's report, at most 3600 (default 120)")
    return ap


def checked(a: argparse.Namespace) -> tuple[Gait, int, str, str]:
    """(gait, cycles, report folder, why the profile), checked before any process starts; OptionError names the
    option. Sets a.profile when it was not given: the one tuned for the servo speed (episodes.pick_profile).

    Without --cycles: Gait.cycles_for the paper's episode (EPISODE_S), at least one. The keyframe count
    must fit the firmware's store; the report folder is created."""
    try:
        gait = load_gait(gait_path(a.gait))
    except ValueError as e:  # GaitError: the file, the key, the reason
        raise OptionError("--gait", e) from None
    try:
        servo = sweep_servo(a.servo_speed, "--servo-speed") if a.servo_speed > 0 else load_servo()
    except ValueError as e:
        raise OptionError("--servo-speed", str(e).removeprefix("--servo-speed").lstrip(": ")) from None
    if a.profile is not None and a.profile not in gait.profiles:
        raise OptionError("--profile", f"{gait.source} has no profile '{a.profile}' (have {sorted(gait.profiles)})")
    try:
        a.profile, why = pick_profile(gait, a.profile, None, twin_speed_deg_s=math.degrees(servo.speed))
    except ValueError as e:
        raise OptionError("--profile", e) from None
    try:
        cycles = a.cycles if a.cycles is not None else max(1, gait.cycles_for(EPISODE_S, a.profile))
        check_count(len(gait.start) + len(gait.cycle) * cycles + len(gait.end), load_geometry().max_keyframes,
                    f"gait '{gait.name}' with {cycles} cycle(s)")
    except ValueError as e:
        raise OptionError("--cycles", e) from None
    out = os.path.abspath(a.out)
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        raise OptionError("--out", f"cannot create {out}: {e.strerror}") from None
    return gait, cycles, out, why


def offscreen_env(video: bool) -> tuple[dict, bool]:
    """The twin process's environment (MUJOCO_GL for the MP4) and whether it can render at all."""
    env = dict(os.environ)
    if video:
        try:
            env["MUJOCO_GL"] = available_gl()  # the twin process renders offscreen with it
            if env["MUJOCO_GL"] == "osmesa":
                env["PYOPENGL_PLATFORM"] = "osmesa"
        except RuntimeError as e:
            print(f"no offscreen OpenGL, report without MP4: {e}")
            video = False
    return env, video


def clear_summary(out: str) -> None:
    """Remove a previous run's summary.json from the report folder: never report old numbers."""
    summary = os.path.join(out, "summary.json")
    if os.path.exists(summary):
        os.remove(summary)


def start_nodes(a: argparse.Namespace, gait: Gait, cycles: int, out: str, video: bool, env: dict):
    """twin_node and keyframe_publisher, each its own process: (twin, publisher)."""
    twin = subprocess.Popen([sys.executable, "-m", "watschel_sim.twin_node", "--ros-args",
                             "-p", f"rate:={float(a.rate)}", *(["-p", f"foot:={a.foot}"] if a.foot else []),
                             "-p", f"servo_speed:={float(a.servo_speed)}",
                             "-p", f"report_dir:={out}", "-p", f"record:={os.path.join(out, 'bag')}",
                             "-p", f"report_gait:={gait.source}", "-p", f"report_profile:={a.profile}",
                             "-p", f"video:={'true' if video else 'false'}"], env=env)
    pub = subprocess.Popen([sys.executable, "-m", "watschel_keyframes.publisher_node", "--ros-args",
                            "-p", f"gait:={gait.source}", "-p", f"profile:={a.profile}", "-p", f"cycles:={cycles}"],
                           env=env)
    return twin, pub


def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def stage_reference() -> None:
    """1. The reference: 3D-LIP with modified foot placement."""
    print("== 1. 3D-LIP walking pattern with modified foot placement (reference)")
    print(footstep_table(None))


def stage_sequence(gait: Gait, profile: str, cycles: int, t_start: float) -> KeyframeSequence | None:
    """2. Receive keyframe_publisher's sequence over DDS and print it, keyframes named; None if none came."""
    msg = receive_sequence(timeout=30.0, node_name="watschel_demo")
    if msg is None:
        print("error: no keyframe_sequence received within 30 s", file=sys.stderr)
        return None
    seq = KeyframeSequence.from_msg(msg).validate()
    _, _, names = gait.task_sequence(profile, cycles)
    seq = KeyframeSequence(seq.times, seq.positions, names=names)
    print(f"received keyframe_sequence over DDS from keyframe_publisher after {time.monotonic() - t_start:.2f} s: "
          f"{len(seq)} keyframes, {seq.duration:.3f} s")
    print(keyframe_table(seq))
    return seq


def stage_walk(report: dict | None, twin: subprocess.Popen, timeout: float, t_start: float) -> int:
    """3. What the twin walked (its walk_report): the headline and the report's files; the exit code."""
    if report is None:
        print(f"error: no walk_report from twin_node within {timeout} s (exit code {twin.returncode})",
              file=sys.stderr)
        return 1
    print(headline(report))
    print(verdict(report))
    print(f"report: {report['report_dir']} ({', '.join(sorted(report['files'].values()))})")
    print(f"demo finished in {time.monotonic() - t_start:.1f} s")
    return 0 if not report["fell"] else 1


def main(argv=None) -> int:
    a = parser().parse_args(argv)
    t_start = time.monotonic()
    try:
        gait, cycles, out, why = checked(a)
    except OptionError as e:
        print(f"watschel-demo: error: {e}", file=sys.stderr)
        return 2
    stage_reference()
    servo = (f"{a.servo_speed:g} deg/s (assumed, not measured: `watschel-sim identify` measures yours)"
             if a.servo_speed > 0 else "the twin's own")
    print(f"\n== 2. gait '{gait.name}' ({gait.source}), profile '{a.profile}' ({why}), {cycles} cycle(s) -> IK -> "
          f"keyframe_sequence; servo {servo}")
    env, video = offscreen_env(not a.no_video)
    clear_summary(out)
    twin, pub = start_nodes(a, gait, cycles, out, video, env)
    try:
        if stage_sequence(gait, a.profile, cycles, t_start) is None:
            return 1
        print(f"\n== 3. twin_node (headless, {a.rate:g}x real time) walks it; report -> {out}")
        report = receive_report(a.timeout, procs=(twin,))
    finally:
        _stop(pub)
        _stop(twin)
    return stage_walk(report, twin, a.timeout, t_start)


if __name__ == "__main__":
    sys.exit(main())
