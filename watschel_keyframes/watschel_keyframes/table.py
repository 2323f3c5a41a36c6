"""Plain-text keyframe table: times, joint angles in degrees, servo pulses."""
from __future__ import annotations

import numpy as np

from watschel_core.config import ServoCalibration, load_servos
from watschel_core.sequence import KeyframeSequence


def keyframe_table(seq: KeyframeSequence, servos: ServoCalibration | None = None) -> str:
    cal = servos or load_servos()
    pulses = cal.to_pulse(seq.positions)
    deg = np.degrees(seq.positions)
    names = seq.names or [""] * len(seq)
    width = max([len(n) for n in names] + [8])
    head = (f"{'#':>3} {'keyframe':<{width}} {'t [s]':>7}  {'d11':>7} {'d12':>7} {'d21':>7} {'d22':>7} [deg]"
            f"  {'p11':>5} {'p12':>5} {'p21':>5} {'p22':>5} [us]")
    rows = [head, "-" * len(head)]
    for k in range(len(seq)):
        rows.append(f"{k:>3} {names[k]:<{width}} {seq.times[k]:7.3f}  "
                    + " ".join(f"{v:+7.2f}" for v in deg[k]) + "      "
                    + " ".join(f"{int(v):5d}" for v in pulses[k]))
    return "\n".join(rows)
