#!/usr/bin/env python3
"""Upload time against wire time, and playback pulse/timing errors, on the emulated ATmega328P.

Uploads of 16, 64, sequence.max_keyframes and the firmware's capacity, with the emulator paced to the
wall clock (--speed 1) so its UART runs at the real 115200 baud; ratio = measured upload time / time
on the wire of the request bytes at 115200 baud 8N1 (goal <= 1.2). Then > 10 s of playback at full
emulation speed: the worst pulse error against KeyframeSequence.sample, the frame period error and
the keyframe time error, all from the cycle-exact edge log.

    .venv/bin/python bench/serial.py [--repeats 3]
"""
from __future__ import annotations

import sys
from pathlib import Path

# This file is bench/serial.py: as a script its folder comes first on sys.path and would hide
# pyserial's `serial` package from the bridge. Drop it.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from conftest_firmware import F_CPU, EmulatedChip, build_firmware, reference_pulses  # noqa: E402
from watschel_core import protocol as P  # noqa: E402
from watschel_core.config import load_geometry, load_servos  # noqa: E402
from watschel_core.sequence import KeyframeSequence  # noqa: E402
from watschel_servo_bridge.bridge import Bridge  # noqa: E402


def random_seq(rng, g, n, dt=0.02):
    return KeyframeSequence(0.1 + dt * np.arange(n), rng.uniform(g.lower, g.upper, (n, 4)))


def bench_upload(tmp, g, sv, sizes, repeats, window):
    rows = []
    rng = np.random.default_rng(0)
    with EmulatedChip(Path(tmp), speed=1.0) as chip:
        with Bridge(chip.port, calibration=sv, window=window, timeout=1.0, reset_wait=0) as b:
            for n in sizes:
                seq = random_seq(rng, g, n)
                times = []
                for _ in range(repeats):
                    sent = b.bytes_sent
                    t0 = time.perf_counter()
                    b.upload(seq)
                    times.append(time.perf_counter() - t0)
                    wire = P.wire_seconds(b.bytes_sent - sent)
                rows.append((n, wire, float(np.median(times)), b.resends))
    return rows


def bench_playback(tmp, g, sv):
    rng = np.random.default_rng(1)
    k = np.arange(40)
    # every third keyframe on the 20 ms frame grid, the others 1-19 ms off it
    times = (260 + 300 * k + np.where(k % 3 == 0, 0, rng.integers(1, 20, size=40))) / 1000.0
    seq = KeyframeSequence(times, rng.uniform(g.lower, g.upper, (len(times), 4)))
    with EmulatedChip(Path(tmp)) as chip:
        with Bridge(chip.port, calibration=sv, reset_wait=0) as b:
            sid = b.upload(seq)
            held = b.status().pulses
            ack = b.play(sid, repeat=1)
            while b.status().playing:
                time.sleep(0.05)
            time.sleep(0.1)
            starts, widths = chip.frames()
    f0, d_ms = ack.start_frame, ack.duration_ms
    frames = np.arange(f0 - 1, f0 + d_ms // 20 + 5)
    want = reference_pulses(seq, sv, f0, frames, held)   # watschel_core.frames: the firmware's arithmetic
    err = np.abs(widths[frames] - want)
    # what a continuous model assumes instead: sample(t) at each frame start, no integer keyframe pulses
    t_s = np.clip((frames - f0) * sv.frame_period, 0.0, None)
    cont = sv.to_pulse_float(seq.sample(t_s, start=sv.to_angle(held)))
    own = np.abs(widths[frames] - cont)
    periods = np.diff(starts[frames]) / F_CPU
    kf_err = [abs((starts[f0 + round(t * 1000) // 20] - starts[f0]) / F_CPU - t)
              for t in seq.times if round(t * 1000) % 20 == 0]
    return seq, err, own, periods, kf_err, d_ms


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    build_firmware()
    g, sv = load_geometry(), load_servos()
    with tempfile.TemporaryDirectory() as tmp:
        with EmulatedChip(Path(tmp)) as chip, Bridge(chip.port, calibration=sv, reset_wait=0) as b:
            cap = b.info.capacity
        sizes = sorted({16, 64, g.max_keyframes, cap})
        print("upload, emulator paced to the wall clock (UART at 115200 baud 8N1, UBRR 16 with U2X)")
        print(f"{'keyframes':>9} {'window':>6} {'wire ms':>8} {'upload ms':>9} {'ratio':>6}")
        for window in (4, 1):
            for n, wire, t, resends in bench_upload(tmp, g, sv, sizes, args.repeats, window):
                print(f"{n:>9} {window:>6} {wire * 1e3:8.1f} {t * 1e3:9.1f} {t / wire:6.2f}"
                      + (f"  ({resends} resends)" if resends else ""))
        seq, err, own, periods, kf_err, d_ms = bench_playback(tmp, g, sv)
    print(f"playback of {len(seq)} keyframes, {d_ms / 1000:.2f} s, {err.shape[0]} frames x 4 servos:")
    print(f"  pulse error vs watschel_core.frames (the firmware's arithmetic): max {err.max():.4f} us, "
          f"{int((err > 0).sum())} of {err.size} pulses differ")
    print(f"  pulse difference vs continuous sample(t) at frame starts (µs, unrounded): max {own.max():.4f}, "
          f"mean {own.mean():.4f}")
    print(f"  frame period: {periods.min() * 1e3:.6f} .. {periods.max() * 1e3:.6f} ms")
    print(f"  keyframe time error ({len(kf_err)} keyframes on the 20 ms grid): max {max(kf_err) * 1e6:.3f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
