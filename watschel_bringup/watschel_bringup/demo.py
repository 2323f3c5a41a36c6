"""The main job (`make demo`): the paper gait through the whole pipeline over ROS 2, walked by the twin.

1. 3D-LIP plan (watschel_lip, config/lip_paper.yaml): the footstep table of the reference pattern.
2. keyframe_publisher (its own process) loads the paper gait's 8 keyframes, solves the IK and
   publishes `keyframe_sequence` (latched); this process receives it too and prints the table.
3. twin_node (its own process, headless, `rate` x faster than real time) plays the sequence and
   writes the walk report (gcom.csv, summary.json, Figs. 14-16 with the matched LIP reference, MP4)
   into --out, then announces it on `walk_report`; this process prints where and the headline numbers.
"""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

from watschel_core.cli import Parser, option
from watschel_core.config import load_geometry
from watschel_core.sequence import KeyframeSequence, check_count
from watschel_keyframes.gait import gait_path, load_gait
from watschel_keyframes.ros import receive_sequence
from watschel_keyframes.table import keyframe_table
from watschel_lip.report import footstep_table
from watschel_sim.render import available_gl
from watschel_sim.walk import headline

from .ros import receive_report


def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def main(argv=None) -> int:
    ap = Parser(prog="watschel-demo", description=__doc__.splitlines()[0])
    ap.add_argument("--gait", default="paper")
    ap.add_argument("--profile", default="sim", help="timing profile (default: sim, the twin's tuned timing)")
    ap.add_argument("--cycles", type=option(integer=True, low=0), default=None,
                    help="gait cycles (default: enough for the paper's 5 s episode)")
    ap.add_argument("--foot", default="", help="foot design of config/feet.yaml ('' = default)")
    ap.add_argument("--rate", type=option(low=0, low_open=True), default=5.0,
                    help="twin sim seconds per wall second (default 5)")
    ap.add_argument("--out", default="out/demo", help="report folder (default out/demo)")
    ap.add_argument("--no-video", action="store_true", help="skip the MP4")
    ap.add_argument("--timeout", type=option(low=0, low_open=True, unit="s"), default=120.0,
                    help="s to wait for the twin's report")
    a = ap.parse_args(argv)
    t_start = time.monotonic()
    option_name, out = "--gait", os.path.abspath(a.out)
    try:  # fail early, here, before any process starts
        gait = load_gait(gait_path(a.gait))
        option_name = "--profile"
        if a.profile not in gait.profiles:
            raise ValueError(f"{gait.source} has no profile '{a.profile}' (have {sorted(gait.profiles)})")
        option_name = "--cycles"
        if a.cycles is not None:
            check_count(len(gait.start) + len(gait.cycle) * a.cycles + len(gait.end), load_geometry().max_keyframes,
                        f"gait '{gait.name}' with {a.cycles} cycle(s)")
        option_name = "--out"
        os.makedirs(out, exist_ok=True)
    except (ValueError, OSError) as e:
        reason = f"cannot create {out}: {e.strerror}" if isinstance(e, OSError) else e
        print(f"watschel-demo: error: argument {option_name}: {reason}", file=sys.stderr)
        return 2

    # 1. The reference: 3D-LIP with modified foot placement.
    print("== 1. 3D-LIP walking pattern with modified foot placement (reference)")
    print(footstep_table(None))

    # 2. Keyframes -> IK -> keyframe_sequence over ROS.
    d = gait.profiles[a.profile]
    cyc = sum(d[n] for n in gait.cycle)
    cycles = a.cycles if a.cycles is not None else max(1, math.ceil((5.0 - sum(d[n] for n in gait.start)) / cyc))
    print(f"\n== 2. gait '{gait.name}' ({gait.source}), profile '{a.profile}', {cycles} cycle(s) -> IK -> "
          f"keyframe_sequence")
    video = not a.no_video
    env = dict(os.environ)
    if video:
        try:
            env["MUJOCO_GL"] = available_gl()  # the twin process renders offscreen with it
            if env["MUJOCO_GL"] == "osmesa":
                env["PYOPENGL_PLATFORM"] = "osmesa"
        except RuntimeError as e:
            print(f"no offscreen OpenGL, report without MP4: {e}")
            video = False
    for f in ("summary.json",):  # never report a previous run's numbers
        if os.path.exists(os.path.join(out, f)):
            os.remove(os.path.join(out, f))
    twin = subprocess.Popen([sys.executable, "-m", "watschel_sim.twin_node", "--ros-args",
                             "-p", f"rate:={float(a.rate)}", *(["-p", f"foot:={a.foot}"] if a.foot else []),
                             "-p", f"report_dir:={out}",
                             "-p", f"report_gait:={gait.source}", "-p", f"report_profile:={a.profile}",
                             "-p", f"video:={'true' if video else 'false'}"], env=env)
    pub = subprocess.Popen([sys.executable, "-m", "watschel_keyframes.publisher_node", "--ros-args",
                            "-p", f"gait:={gait.source}", "-p", f"profile:={a.profile}", "-p", f"cycles:={cycles}"],
                           env=env)
    try:
        msg = receive_sequence(timeout=30.0, node_name="watschel_demo")
        if msg is None:
            print("error: no keyframe_sequence received within 30 s", file=sys.stderr)
            return 1
        seq = KeyframeSequence.from_msg(msg).validate()
        _, _, names = gait.task_sequence(a.profile, cycles)
        seq = KeyframeSequence(seq.times, seq.positions, names=names)
        print(f"received keyframe_sequence over DDS from keyframe_publisher after {time.monotonic() - t_start:.2f} s: "
              f"{len(seq)} keyframes, {seq.duration:.3f} s")
        print(keyframe_table(seq))

        # 3. The twin walks it and writes the report.
        print(f"\n== 3. twin_node (headless, {a.rate:g}x real time) walks it; report -> {out}")
        report = receive_report(a.timeout, procs=(twin,))
    finally:
        _stop(pub)
        _stop(twin)
    if report is None:
        print(f"error: no walk_report from twin_node within {a.timeout} s (exit code {twin.returncode})",
              file=sys.stderr)
        return 1
    print(headline(report))
    print(f"report: {report['report_dir']} ({', '.join(sorted(report['files'].values()))})")
    print(f"demo finished in {time.monotonic() - t_start:.1f} s")
    return 0 if not report["fell"] else 1


if __name__ == "__main__":
    sys.exit(main())
