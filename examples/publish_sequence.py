#!/usr/bin/env python3
"""Publish a gait's keyframe sequence on `keyframe_sequence` from your own script.

    python examples/publish_sequence.py --gait waddle --profile real --cycles 3

The twin node or the servo bridge (or anything subscribed) plays it. Edit the sequence freely:
it is validated before sending (joint limits, increasing times, firmware capacity).
"""
import argparse
import sys

from watschel_keyframes import load_gait
from watschel_keyframes.gait import DEFAULT_GAIT
from watschel_keyframes.ros import publish_sequence

ap = argparse.ArgumentParser()
ap.add_argument("--gait", default=DEFAULT_GAIT)
ap.add_argument("--profile", default="real")
ap.add_argument("--cycles", type=int, default=None)
ap.add_argument("--timeout", type=float, default=5.0, help="s to wait for a subscriber")
a = ap.parse_args()

seq = load_gait(a.gait).joint_sequence(a.profile, a.cycles)  # IK in-process, validated
n = publish_sequence(seq, wait_for_subscribers=1, timeout=a.timeout)
print(f"published {len(seq)} keyframes ({seq.duration:.2f} s) to {n} subscriber(s)")
sys.exit(0 if n else 1)
