"""The main job (`make demo`): the paper gait through the whole pipeline over ROS 2.

keyframe_publisher (its own process) loads the gait, solves the IK and publishes
`keyframe_sequence`; this process receives it over DDS, validates it and prints the keyframe
table. Later stages (LIP plan, twin) print their parts when their packages are installed.
"""
from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time

from .gait import load_gait
from .sequence import KeyframeSequence
from .table import keyframe_table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="watschel-demo", description=__doc__.splitlines()[0])
    ap.add_argument("--gait", default="paper")
    ap.add_argument("--profile", default="real")
    ap.add_argument("--cycles", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=30.0, help="s to wait for the sequence")
    a = ap.parse_args(argv)

    from .ros import receive_sequence

    gait = load_gait(a.gait)  # fail early, here, on a bad gait file
    print(f"gait '{gait.name}' ({gait.source}), profile '{a.profile}', {a.cycles} cycle(s)")
    t0 = time.monotonic()
    pub = subprocess.Popen([sys.executable, "-m", "watschel_keyframes.publisher_node", "--ros-args",
                            "-p", f"gait:={a.gait}", "-p", f"profile:={a.profile}", "-p", f"cycles:={a.cycles}"])
    try:
        msg = receive_sequence(timeout=a.timeout, node_name="watschel_demo")
    finally:
        pub.send_signal(signal.SIGTERM)
        pub.wait(10)
    if msg is None:
        print(f"error: no keyframe_sequence received within {a.timeout} s", file=sys.stderr)
        return 1
    seq = KeyframeSequence.from_msg(msg).validate()
    _, _, names = gait.task_sequence(a.profile, a.cycles)
    seq = KeyframeSequence(seq.times, seq.positions, names=names)
    print(f"received keyframe_sequence over DDS from keyframe_publisher after {time.monotonic() - t0:.2f} s: "
          f"{len(seq)} keyframes, {seq.duration:.3f} s")
    print(keyframe_table(seq))
    try:
        from watschel_lip.cli import footstep_table
    except ImportError:
        pass
    else:
        print("\n3D-LIP walking pattern with modified foot placement (config/lip_paper.yaml):")
        print(footstep_table(None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
