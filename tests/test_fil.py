"""Firmware in the loop: the real ELF on the emulated ATmega328P (libwatschel_fil.so) drives the twin.

The proof of issue 14 (part 1): on the default gait's episode the pulses measured on D8-D11 equal
watschel_core.frames' arithmetic in every frame, and the walk equals the Python-driven twin's
(targets="frames"). Real components only: the firmware built by make, libsimavr, MuJoCo.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from watschel_core.frames import FramePlayback, wire_times
from watschel_core.sequence import KeyframeSequence
from watschel_keyframes.gait import gait_path, load_gait
from watschel_sim.firmware import MAKE_TARGET, FirmwareError, FirmwareMissing, Lockstep
from watschel_sim.twin import Twin
from watschel_sim.walk import EPISODE_S, chunked_sequences, plan_episode, walk

PROFILE = "sim"   # the default gait and profile of `watschel-sim walk`


@pytest.fixture(scope="module")
def episode(fil_built):
    """The default walk (paper gait, sim profile, the paper's 5 s), once from the Python frames, once from the chip."""
    frames = walk("paper", PROFILE, duration=EPISODE_S, compare=False, targets="frames")
    twin = Twin(targets="firmware")
    fw = walk("paper", PROFILE, duration=EPISODE_S, compare=False, twin=twin)
    return frames, fw, twin


def the_sequence(twin: Twin) -> KeyframeSequence:
    g = load_gait(gait_path("paper"))
    plan = plan_episode(g, PROFILE, duration=EPISODE_S)
    seqs = chunked_sequences(g, PROFILE, plan.names, g.joint_poses(twin.geometry), twin.geometry.max_keyframes)
    assert len(seqs) == 1, "the default episode fits the firmware's store: one UPLOAD, one PLAY"
    return seqs[0]


def test_pin_pulses_equal_the_frame_arithmetic_bit_for_bit(episode):
    _, fw, twin = episode
    lock = twin.firmware
    frames, widths = lock.frame_pulses()
    assert np.array_equal(widths, np.rint(widths)), "every measured width is whole µs, to the cycle"
    played = frames >= 0
    n_frames = int(round(fw.run.duration / twin.calibration.frame_period))
    assert played.sum() >= n_frames, "every frame of the episode was measured on all four pins"
    start = twin.pulses_of_pose(twin.standing).astype(np.int64)
    ref = FramePlayback.from_sequence(the_sequence(twin), twin.calibration, start=start).pulses_at(frames[played])
    diff = widths[played].astype(np.int64) - ref
    assert np.count_nonzero(diff) == 0, f"{np.count_nonzero(diff)} of {diff.size} pulses differ"
    assert np.all(widths[frames == -1] == start), "before PLAY's first frame the chip holds the standing pulses"
    home = twin.pulses_of_pose(np.clip(np.zeros(4), twin.geometry.lower, twin.geometry.upper))
    assert np.all(widths[0] == home), "at power-on the firmware holds its home pose (firmware/gen/ws_config.h)"
    # what the twin's servos got: the measured pulse of the frame playing, every step
    step_frame = np.arange(len(fw.run.time)) // 20   # step k is applied from t = k ms (Run.time: its end)
    sent = twin.calibration.to_pulse_float(fw.run.target)
    assert np.allclose(sent, ref[step_frame], atol=1e-6)
    assert lock.last_play[1] == wire_times(the_sequence(twin).times)[-1]   # PLAY's ACK: the duration in ms


def test_walk_equals_the_python_driven_twin(episode):
    frames, fw, _ = episode
    a, b = frames.run, fw.run
    assert b.target_source == "firmware" and a.target_source == "frames"
    assert len(a.time) == len(b.time) and not b.fell
    d_distance = abs(fw.metrics["distance_m"] - frames.metrics["distance_m"])
    d_gcom = float(np.abs(a.gcom - b.gcom).max())
    print(f"distance frames {frames.metrics['distance_m'] * 1000:.4f} mm, firmware {fw.metrics['distance_m'] * 1000:.4f}"
          f" mm, |diff| {d_distance * 1000:.6f} mm; max gCoM difference {d_gcom * 1000:.6f} mm")
    assert d_distance <= 1e-4
    assert fw.metrics["distance_m"] > 0.01, "it walks"
    assert fw.metrics["target_source"] == "firmware"


def test_edge_handover_is_causal(fil_built):
    """handover="edge": a servo acts on a frame's pulse only after its falling edge, 1 to 7.1 ms into the frame."""
    twin = Twin(targets="firmware")
    twin.firmware.handover = "edge"
    seq = the_sequence(twin)
    run = twin.play(seq, duration=1.0)
    frames, widths = twin.firmware.frame_pulses()
    sent = np.rint(twin.calibration.to_pulse_float(run.target)).astype(np.int64)
    by_frame = dict(zip(frames.tolist(), widths.astype(np.int64)))
    step = np.arange(len(run.time))
    for j in range(4):
        # the step after pin j's falling edge of frame n: n*20 ms + the widths of pins 0..j
        changed = np.flatnonzero(np.diff(sent[:, j])) + 1
        assert len(changed) > 10
        for k in changed:
            n = int(step[k] // 20)
            fall_ms = sum(by_frame[n][:j + 1]) / 1000
            assert sent[k, j] == by_frame[n][j]
            assert k - 20 * n == int(np.ceil(fall_ms + 1e-9)), f"servo {j}, step {k}"
    assert np.all(sent[:, 3][:7] == by_frame[-1][3]), "at t = 0 the last pulse seen is the held one"


def test_a_sequence_started_mid_run_plays_from_its_ack_frame(fil_built):
    twin = Twin(targets="firmware")
    twin.hold(0.1)
    seq = KeyframeSequence([0.1, 0.3], np.array([twin.standing + [-0.1, 0.1, -0.1, 0.1], twin.standing]))
    twin.start(seq)
    assert twin.firmware.busy, "after the first step the UPLOAD goes over the wire during the physics"
    twin.advance(0.6)
    lock = twin.firmware
    start_frame = lock.last_play[0] - lock.origin_frame   # PLAY's t = 0, in frames since sim t = 0
    assert 5 <= start_frame <= 8, "0.1 s of holding, then the bytes' wire time and up to two frames"
    frames, widths = lock.frame_pulses()
    held = twin.pulses_of_pose(twin.standing).astype(np.int64)
    ref = FramePlayback.from_sequence(seq, twin.calibration, start=held).pulses_at(frames - start_frame)
    assert np.array_equal(widths.astype(np.int64)[frames >= 0], ref[frames >= 0])


def test_refusal_and_missing_build_are_clear(fil_built, tmp_path):
    cal = Twin().calibration
    lock = Lockstep(cal, 0.001)
    mid = [int(v) for v in (cal.pulse_min + cal.pulse_max) // 2]   # mid-range pulses of config/servos.yaml
    with pytest.raises(FirmwareError, match="UPLOAD refused: PULSE_LIMIT"):
        lock._play_wire(np.array([0]), np.array([[3000, *mid[1:]]]))
    calls = []
    lock.power_on(hold=mid)
    lock.hooks.append(lambda lk: calls.append(lk.steps))
    lock.begin()
    for _ in range(5):
        lock.step()
    assert calls == [0] * lock.lead + [0, 1, 2, 3, 4], "a hook runs once before every chip step"
    assert np.array_equal(lock.latest_us, mid)

    env = dict(os.environ, WATSCHEL_FIRMWARE_BUILD=str(tmp_path))
    code = "from watschel_sim.twin import Twin\nTwin(targets='firmware')"
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert FirmwareMissing.__name__ in r.stderr and MAKE_TARGET in r.stderr
    r = subprocess.run([sys.executable, "-m", "watschel_sim.cli", "walk", "--firmware", "--no-video",
                        "--out", str(tmp_path / "out")], env=env, capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and MAKE_TARGET in r.stderr and "--firmware" in r.stderr, r.stderr


def test_cli_walk_firmware_records_its_source(fil_built, tmp_path):
    import json
    out = tmp_path / "walk"
    r = subprocess.run([sys.executable, "-m", "watschel_sim.cli", "walk", "--firmware", "--duration", "1",
                        "--no-video", "--no-plots", "--json", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["target_source"] == "firmware" and s["servo"]["target_source"] == "firmware"
    assert json.loads(r.stdout)["target_source"] == "firmware"
