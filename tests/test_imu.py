"""The IMU (issue 14 part 2): the emulated MPU-6050 on the chip's TWI, the firmware's interrupt-driven driver
and roll estimate, the twin's sensor model, and the open loop unchanged beside them.

Real components only: the firmware built by make on libsimavr (firmware/sim/fil.c's MPU-6050), MuJoCo.
"""
from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from conftest_firmware import FIRMWARE
from watschel_core import protocol as P
from watschel_core.config import load_servos
from watschel_core.frames import FramePlayback
from watschel_sim.firmware import F_CPU, FirmwareError, Lockstep
from watschel_sim.imu import ACCEL_SENSOR, GYRO_SENSOR, G
from watschel_sim.twin import Twin
from watschel_sim.walk import EPISODE_S, walk

_CAL = load_servos()
HOLD = [int(v) for v in (_CAL.pulse_min + _CAL.pulse_max) // 2]   # mid-range pulses of config/servos.yaml


def registers(accel, gyro, temp):
    """The datasheet's conversion at the firmware's set-up: +-2 g (16384 LSB/g), +-500 deg/s (65.5 LSB per deg/s),
    TEMP_OUT = (T - 36.53) x 340; big-endian from 0x3B (accel x y z, temp, gyro x y z)."""
    v = [*(np.asarray(accel) / G * 16384), (temp - 36.53) * 340, *(np.degrees(gyro) * 65.5)]
    return np.clip(np.floor(np.abs(v) + 0.5) * np.sign(v), -32768, 32767).astype(int)


def test_known_register_values_come_back_through_the_firmwares_driver(fil_built):
    lock = Lockstep(Twin().calibration, 0.001)
    chip = lock.chip
    lock.power_on(hold=HOLD)
    assert [chip.imu_register(r) for r in (0x6B, 0x1A, 0x1B, 0x1C, 0x75)] == [0x00, 0x03, 0x08, 0x00, 0x68], \
        "the driver woke it (PWR_MGMT_1 reset value 0x40 = sleep), set DLPF 3, +-500 deg/s, +-2 g"
    accel, gyro = [1.5, -2.25, 9.0], [0.1, -0.2, 0.3]
    chip.imu_sample(accel, gyro, 31.0)
    before = lock.imu().samples
    lock.warm_up(1.0)
    rep = lock.imu()
    assert rep.flags & P.IMU_FOUND and rep.errors == 0
    # the firmware reads what the roll needs: 0x3D-0x44 = accel y, accel z, temp, gyro x (registers 1-4)
    want = registers(accel, gyro, 31.0)[1:5]
    assert np.array_equal(rep.values, want), (rep.values, want)
    assert rep.samples - before >= 100, f"{rep.samples - before} samples in 1 s: the driver reads at >= 100 Hz"
    big = [40.0, -40.0, 0.0]   # beyond +-2 g: the registers saturate as the chip's do
    chip.imu_sample(big, [20.0, 0, 0], 25.0)
    lock.warm_up(0.02)
    assert lock.imu().values[0] == -32768 and lock.imu().values[3] == 32767
    # a burst read is never torn: the transactions in 1 s, each of 8 bytes
    n0, b0 = chip.imu_transactions, chip.imu_bytes_read
    lock.warm_up(1.0)
    assert (chip.imu_bytes_read - b0) == 8 * (chip.imu_transactions - n0) // 2   # SLA+W then SLA+R per read


def test_no_imu_on_the_bus_is_reported_and_refuses_the_adaptive_play(fil_built):
    lock = Lockstep(Twin().calibration, 0.001)
    lock.chip.imu_present(False)
    lock.power_on(hold=HOLD)
    lock.warm_up(0.5)
    rep = lock.imu()
    assert rep.flags == 0 and rep.samples == 0 and rep.errors > 0, rep
    s = lock.status()
    assert s.imu_flags == 0 and s.roll == 0.0
    with pytest.raises(FirmwareError, match="PLAY refused: NO_IMU"):
        lock._play_wire(np.array([0]), np.array([HOLD]), adapt=True)
    lock.power_on(hold=HOLD)   # open loop plays without it
    assert lock.last_play is not None


def test_twin_at_rest_reads_one_g_and_no_rotation(fil_built):
    twin = Twin()   # twin-only: the Python model
    twin.hold(0.5)
    a, g = twin.imu.truth(twin.data)
    assert np.allclose(a, [0, 0, G], atol=0.05) and np.allclose(g, 0, atol=1e-3), (a, g)
    samples = [twin.imu.sample(twin.data) for _ in range(400)]
    acc = np.array([s[0] for s in samples])
    gyr = np.array([s[1] for s in samples])
    imu = twin.imu
    assert np.allclose(acc.mean(0) - imu.accel_bias, a, atol=4 * imu.noise.accel_sigma / 20)
    assert np.allclose(gyr.mean(0) - imu.gyro_bias, g, atol=4 * imu.noise.gyro_sigma / 20)
    assert abs(acc.std(0).mean() / imu.noise.accel_sigma - 1) < 0.15, "the datasheet's noise per sample"
    assert twin.model.sensor(GYRO_SENSOR) and twin.model.sensor(ACCEL_SENSOR)

    fw = Twin(targets="firmware")   # the chip reads it over TWI: 1 g (+ the bias), no rotation, roll 0
    fw.hold(2.0)   # the placement's settling fades from the filter (tau 0.64 s)
    fw.firmware.ask()
    fw.hold(0.05)
    s, rep = fw.firmware.last_status, fw.firmware.last_imu
    assert s.imu_flags & P.IMU_CALIBRATED
    assert abs(s.roll) < 0.01 and abs(s.roll_rate) < 0.01, s
    az = rep.values[1] / 16384 * G
    assert abs(az - G - fw.imu.accel_bias[2]) < 5 * fw.imu.noise.accel_sigma, az   # one noisy sample
    assert abs(rep.values[3] / 65.5 - math.degrees(fw.imu.gyro_bias[0])) < 0.5, (rep.values, fw.imu.gyro_bias)


def test_open_loop_with_the_imu_polling_is_bit_identical_and_no_edge_moves(fil_built):
    """Adaptation off (PLAY without the flag): the pulses equal watschel_core.frames' arithmetic in every frame
    (the firmware before the IMU, tests/test_fil.py), and every edge sits on its cycle of the frame arithmetic
    while the driver reads the IMU at 200 Hz."""
    twin = Twin(targets="firmware")
    n0 = twin.firmware.chip.imu_transactions
    fw = walk("paper", "sim", duration=EPISODE_S, compare=False, twin=twin)
    lock = twin.firmware
    reads = (lock.chip.imu_transactions - n0) // 2
    assert reads >= 100 * EPISODE_S, f"{reads} IMU reads in {EPISODE_S} s"
    frames, widths = lock.frame_pulses()
    played = frames >= 0
    from test_fil import the_sequence
    start = twin.pulses_of_pose(twin.standing).astype(np.int64)
    ref = FramePlayback.from_sequence(the_sequence(twin), twin.calibration, start=start).pulses_at(frames[played])
    assert np.count_nonzero(widths[played].astype(np.int64) - ref) == 0
    rises, w = lock.edges()
    frame_cycles = lock.frame_cycles
    d8 = rises[:, 0] - rises[0, 0]
    dev_frame = np.abs(d8 - np.arange(len(d8)) * frame_cycles).max()
    dev_chain = np.abs(rises[:, 1:] - (rises[:, :-1] + w[:, :-1])).max()
    print(f"{rises.size} pulses, {reads} IMU reads: max deviation from the frame arithmetic {dev_frame} cycles "
          f"(D8 every {frame_cycles}), {dev_chain} cycles (each pin rises as the one before falls)")
    assert dev_frame == 0 and dev_chain == 0
    assert fw.metrics["distance_m"] > 0.01
    lock.ask()
    twin.hold(0.05)
    s = lock.last_status
    assert s.late_edges == 0 and s.correction_ms == 0 and not s.imu_flags & P.IMU_ADAPTING
    assert abs(s.roll) < 0.5 and s.imu_flags & P.IMU_CALIBRATED
    assert F_CPU == 16_000_000


def test_adaptive_clock_constant_is_the_lips_natural_frequency():
    """(A4)'s omega = sqrt(g / z_c) with z_c = the hip height of config/lip_paper.yaml's mapping: one source."""
    import re

    from watschel_lip.config import load_config
    header = (FIRMWARE / "core" / "ws_adapt.h").read_text()
    milli = int(re.search(r"#define WS_ADAPT_OMEGA_MILLI (\d+)L", header).group(1))
    assert milli == round(1000 * math.sqrt(G / load_config().hip_z)), milli


def test_adaptive_clock_survives_the_sideways_pull_the_open_loop_falls_to(fil_built):
    """The robustness set's "pull +0.62 N" (a constant sideways force on the hip bar, like the paper's servo
    cables, Fig. 11): the open loop falls, the gyro-adaptive clock waits out the lean and does not. Nominal:
    the adaptive clock changes nothing (its correction 0, the same distance)."""
    from watschel_sim.fil_robustness import CASES, case_twin, run_case
    case = {c.name: c for c in CASES}["pull +0.62 N"]
    open_loop = run_case(case, adapt=False)
    twin = case_twin(case, adapt=True)
    r = walk("paper", "sim", duration=EPISODE_S, compare=False, twin=twin, gyro_adapt=True)
    print(open_loop, r.metrics["fell"], r.metrics["clock_correction_ms"], sep="\n")
    assert open_loop["fell"] and not r.run.fell, (open_loop, r.metrics["message"])
    assert r.metrics["clock_correction_ms"] < 0 and open_loop["correction_ms"] == 0
    # the clock waited, the servo edges did not move: every D8 rise on the 20 ms grid, each pin as the one before falls
    rises, w = twin.firmware.edges()
    d8 = rises[:, 0] - rises[0, 0]
    assert np.abs(d8 - np.arange(len(d8)) * twin.firmware.frame_cycles).max() == 0
    assert np.abs(rises[:, 1:] - (rises[:, :-1] + w[:, :-1])).max() == 0
    assert twin.firmware.last_status.late_edges == 0 and twin.firmware.last_status.imu_flags & P.IMU_ADAPTING
    nominal = CASES[0]
    a, o = run_case(nominal, adapt=True), run_case(nominal, adapt=False)
    assert a["correction_ms"] == 0 and a["distance_m"] == o["distance_m"] and not a["fell"]


def test_cli_walk_gyro_adapt(fil_built, tmp_path):
    import json
    import sys
    out = tmp_path / "walk"
    r = subprocess.run([sys.executable, "-m", "watschel_sim.cli", "walk", "--firmware", "--gyro-adapt", "--duration",
                        "1", "--no-video", "--no-plots", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["target_source"] == "firmware" and s["gyro_adapt"] is True and s["clock_correction_ms"] <= 0
    r = subprocess.run([sys.executable, "-m", "watschel_sim.cli", "walk", "--gyro-adapt", "--no-video",
                        "--out", str(tmp_path / "x")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--gyro-adapt" in r.stderr and "--firmware" in r.stderr
    r = subprocess.run([sys.executable, "-m", "watschel_sim.cli", "fil-robustness", "--cases", "nominal,moon",
                        "--out", str(tmp_path / "y")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--cases" in r.stderr and "moon" in r.stderr


def test_cli_fil_robustness_writes_table_and_plot(fil_built, tmp_path):
    import json
    import sys
    out = tmp_path / "rob"
    r = subprocess.run([sys.executable, "-m", "watschel_sim.cli", "fil-robustness", "--cases", "nominal",
                        "--duration", "1", "--quiet", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = json.loads((out / "rows.json").read_text())["rows"]
    assert [(x["case"], x["adaptive"]) for x in rows] == [("nominal", False), ("nominal", True)]
    assert "| nominal | no |" in (out / "table.md").read_text() and (out / "robustness.png").stat().st_size > 1000
