#!/usr/bin/env python3
"""Firmware-in-the-loop benchmark (docs/sim.md "Firmware in the loop"): the real-time factor of
Twin(targets="firmware") on the default walk episode (paper gait, sim profile, 5 s) on one core,
where the time of a step goes (simavr's 16000 cycles, MuJoCo's mj_step, the servo model, the rest:
Python glue), the chip stepped in smaller cycle batches for comparison, and the walk against the
Python-driven twin (targets="frames") for both hand-overs. Best of `--repeats` within one run.

    make -C firmware fil && .venv/bin/python bench/fil.py [--repeats 3] [--json]
"""
import argparse
import json
import os
import time

import mujoco
import numpy as np
from tqdm import tqdm

from watschel_sim.firmware import Lockstep
from watschel_sim.model import servo_setpoints
from watschel_sim.twin import STATE, Twin
from watschel_sim.walk import EPISODE_S, walk

PROFILE = "sim"


def episode(targets: str, handover: str = "frame"):
    twin = Twin(targets=targets)
    if twin.firmware is not None:
        twin.firmware.handover = handover
    t = time.perf_counter()
    r = walk("paper", PROFILE, duration=EPISODE_S, compare=False, twin=twin)
    return r, time.perf_counter() - t, twin


def chip_only(seq_twin: Twin, batch_cycles: int) -> float:
    """s of wall time per 1 ms step for the chip alone playing the episode's sequence, `batch_cycles` a call."""
    lock = Lockstep(seq_twin.calibration, 0.001)
    lock.power_on(hold=seq_twin.pulses_of_pose(seq_twin.standing))
    from watschel_keyframes.gait import gait_path, load_gait
    from watschel_sim.walk import chunked_sequences, plan_episode
    g = load_gait(gait_path("paper"))
    plan = plan_episode(g, PROFILE, duration=EPISODE_S)
    (seq,) = chunked_sequences(g, PROFILE, plan.names, g.joint_poses(seq_twin.geometry), 100)
    lock.play(seq)
    lock.begin()
    n = int(EPISODE_S * 1000)
    t = time.perf_counter()
    c0 = lock.chip.cycle
    for k in range(1, n * 16000 // batch_cycles + 1):
        lock.chip.step(c0 + k * batch_cycles)
    return (time.perf_counter() - t) / n


def mujoco_only(twin: Twin, ctrl: np.ndarray) -> tuple[float, float]:
    """(s per mj_step alone, s per step of mj_step + getState + sensor copy as the lockstep records)."""
    m, d = twin.model, twin.data
    twin.reset()
    state = np.empty(mujoco.mj_stateSize(m, STATE))
    t = time.perf_counter()
    for row in ctrl:
        d.ctrl[twin._act] = row
        mujoco.mj_step(m, d)
    bare = (time.perf_counter() - t) / len(ctrl)
    twin.reset()
    sens = np.empty((len(ctrl), m.nsensordata))
    t = time.perf_counter()
    for k, row in enumerate(ctrl):
        d.ctrl[twin._act] = row
        mujoco.mj_step(m, d)
        mujoco.mj_getState(m, d, state, STATE)
        sens[k] = d.sensordata
    return bare, (time.perf_counter() - t) / len(ctrl)


def servo_only(twin: Twin, sent: np.ndarray) -> float:
    """s per step of the servo model called once per step, as the lockstep calls it."""
    held, c = sent[0].copy(), twin.calibration.to_angle(sent[0])
    t = time.perf_counter()
    for row in sent:
        _, a, c = servo_setpoints(row[None], twin.servo, 0.001, twin.calibration.to_angle, held, c)
        held = a[0]
    return (time.perf_counter() - t) / len(sent)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})   # one core
    best = {}
    for _ in tqdm(range(args.repeats), desc="episodes", unit="repeat"):
        for key, targets, handover in (("frames", "frames", "frame"), ("firmware", "firmware", "frame"),
                                       ("firmware_edge", "firmware", "edge")):
            r, wall, twin = episode(targets, handover)
            if key not in best or wall < best[key][1]:
                best[key] = (r, wall, twin)
    (fr, fr_wall, _), (fw, fw_wall, twin), (ed, _, _) = best["frames"], best["firmware"], best["firmware_edge"]
    sim_s = fw.run.duration
    n = len(fw.run.time)
    sent = twin.calibration.to_pulse_float(fw.run.target)
    chip = min(chip_only(twin, 16000) for _ in range(args.repeats))
    chip_small = min(chip_only(twin, 800) for _ in range(args.repeats))
    bare, recorded = min(mujoco_only(twin, fw.run.ctrl) for _ in range(args.repeats))
    servo = min(servo_only(twin, sent) for _ in range(args.repeats))
    per_step = fw_wall / n
    out = {
        "episode": f"paper gait, profile {PROFILE}, {EPISODE_S:g} s, 1 ms steps, one core",
        "rtf_firmware": sim_s / fw_wall, "rtf_frames_rollout": fr.run.duration / fr_wall,
        "us_per_step_firmware": 1e6 * per_step,
        "us_per_step": {"simavr_16000_cycles": 1e6 * chip, "mujoco_step": 1e6 * bare,
                        "mujoco_record": 1e6 * (recorded - bare), "servo_model": 1e6 * servo,
                        "python_glue": 1e6 * (per_step - chip - recorded - servo)},
        "emulated_mhz": 16000 / (1e6 * chip),   # CPU cycles per wall-clock µs (sleep skips ahead)
        "chip_800_cycle_batches_vs_16000": chip_small / chip,
        "distance_mm": {"frames": 1000 * fr.metrics["distance_m"], "firmware": 1000 * fw.metrics["distance_m"],
                        "firmware_edge": 1000 * ed.metrics["distance_m"]},
        "distance_diff_mm": 1000 * abs(fw.metrics["distance_m"] - fr.metrics["distance_m"]),
        "max_gcom_diff_mm": 1000 * float(np.abs(fw.run.gcom - fr.run.gcom).max()),
        "edge_distance_diff_mm": 1000 * abs(ed.metrics["distance_m"] - fr.metrics["distance_m"]),
        "edge_max_gcom_diff_mm": 1000 * float(np.abs(ed.run.gcom - fr.run.gcom).max()),
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    u = out["us_per_step"]
    print(f"{out['episode']}")
    print(f"firmware in the loop: real-time factor {out['rtf_firmware']:.1f}x ({out['us_per_step_firmware']:.1f} µs "
          f"per step); Python frames + rollout: {out['rtf_frames_rollout']:.1f}x")
    print(f"per step: simavr {u['simavr_16000_cycles']:.1f} µs ({out['emulated_mhz']:.0f} MHz of CPU cycles: the "
          f"sleeping CPU skips ahead), mj_step {u['mujoco_step']:.1f} µs, recording {u['mujoco_record']:.1f} µs, "
          f"servo model {u['servo_model']:.1f} µs, rest (Python glue, ctypes) {u['python_glue']:.1f} µs")
    print(f"chip in 800-cycle calls instead of one 16000-cycle call per step: x{out['chip_800_cycle_batches_vs_16000']:.2f}"
          " the simavr time")
    d = out["distance_mm"]
    print(f"distance: frames {d['frames']:.4f} mm, firmware {d['firmware']:.4f} mm (|diff| {out['distance_diff_mm']:.6f}"
          f" mm, max gCoM diff {out['max_gcom_diff_mm']:.6f} mm); edge hand-over {d['firmware_edge']:.4f} mm (|diff| "
          f"{out['edge_distance_diff_mm']:.4f} mm, max gCoM diff {out['edge_max_gcom_diff_mm']:.4f} mm)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
