"""The real bridge against the real firmware on the emulated ATmega328P, checked pulse by pulse.

Every servo frame in the edge log is compared with KeyframeSequence.sample at that frame's time,
converted to µs by ServoCalibration.to_pulse; frame periods and keyframe times come from the CPU
cycle counts (16 MHz, cycle-exact emulation).
"""
from __future__ import annotations

import time

import numpy as np
import pytest

from conftest_firmware import F_CPU, reference_pulses, wait_until_holding
from watschel_core import protocol as P
from watschel_core.sequence import KeyframeSequence
from watschel_servo_bridge.bridge import NakError

FRAME_CYCLES = 320_000   # 20 ms at 16 MHz


def random_sequence(rng, geometry, n, durations_ms, first_ms):
    times = (first_ms + np.concatenate([[0], np.cumsum(durations_ms[: n - 1])])) / 1000.0
    q = rng.uniform(geometry.lower, geometry.upper, size=(n, 4))
    return KeyframeSequence(times, q).validate(geometry)


def test_info_handshake(bridge, servos, geometry):
    info = bridge.info
    assert info.protocol == P.PROTOCOL_VERSION and info.servo_count == 4
    assert info.capacity >= geometry.max_keyframes
    assert info.pulse_min == tuple(int(v) for v in servos.pulse_min)
    assert info.pulse_max == tuple(int(v) for v in servos.pulse_max)
    assert info.frame_period_us == round(servos.frame_period * 1e6)
    s = bridge.status()
    assert s.state == P.STATE_HOLDING and not s.has_sequence
    assert s.pulses == tuple(int(v) for v in servos.to_pulse(np.zeros(4)))   # home: every joint at 0 rad


def test_playback_pulse_by_pulse(chip, bridge, servos, geometry):
    """> 10 s of playback (two cycles of a 5.4 s sequence), every frame within 1 µs of sample(t)."""
    rng = np.random.default_rng(6)
    # segment lengths on and off the 20 ms grid; keyframe 0 at 260 ms, reached from the held home pose
    durations = np.array([300, 100, 300, 100, 300, 100, 300, 137, 253, 480, 20, 40, 310, 290, 600, 173, 447,
                          200, 250, 250, 160])
    seq = random_sequence(rng, geometry, 22, durations, 260)
    d_ms = round(seq.duration * 1000)
    assert 2 * seq.duration > 10.0
    seq_id = bridge.upload(seq)
    held = bridge.status().pulses
    ack = bridge.play(seq_id, repeat=2)
    assert ack.duration_ms == d_ms
    s = wait_until_holding(bridge)
    assert s.cycle == 2 and s.keyframe == len(seq) - 1
    time.sleep(0.1)
    starts, widths = chip.frames()
    f0 = ack.start_frame
    end = f0 + 2 * d_ms // 20 + 10
    assert len(starts) > end, "edge log shorter than the playback"
    frames = np.arange(f0 - 1, end)
    want = reference_pulses(seq, servos, f0, frames, held, repeat=2)
    got = widths[frames]
    err = np.abs(got - want)
    assert err.max() <= 1.0, f"pulse error {err.max()} us at frame {frames[np.argmax(err.max(axis=1))]}"
    # the integer pulses are produced exactly: every width is a whole number of microseconds, to the cycle
    assert np.all(got == np.rint(got))
    assert s.late_edges == 0 and s.late_frames == 0 and s.rx_overruns == 0
    # frames every 20 ms, on the crystal
    periods = np.diff(starts[f0 - 1:end])
    assert np.all(np.abs(periods - FRAME_CYCLES) <= 16), f"frame periods {periods.min()}..{periods.max()} cycles"
    # keyframe times: the frame at t_k (keyframes on the 20 ms grid) shows keyframe k, at t_k after t = 0
    t0_cycle = starts[f0]
    checked = 0
    for c in range(2):
        for k, tk in enumerate(seq.times):
            ms = round(tk * 1000) + c * d_ms
            if ms % 20:
                continue
            f = f0 + ms // 20
            assert abs((starts[f] - t0_cycle) / F_CPU - ms / 1000) < 1e-4
            assert np.all(np.abs(widths[f] - servos.to_pulse(seq.positions[k])) <= 1)
            checked += 1
    assert checked >= 20


def test_stop_holds_pose(chip, bridge, servos, geometry):
    rng = np.random.default_rng(1)
    seq = random_sequence(rng, geometry, 20, np.full(19, 500), 500)
    seq_id = bridge.upload(seq)
    ack = bridge.play(seq_id, repeat=0)      # forever
    time.sleep(0.4)
    last = bridge.stop()
    assert last > ack.start_frame
    s = bridge.status()
    assert s.state == P.STATE_HOLDING
    time.sleep(0.3)
    starts, widths = chip.frames()
    assert len(starts) > last + 20
    held = widths[last]
    assert np.all(widths[last:] == held), "pose moved after STOP"
    # up to the stop the movement was the sequence's
    frames = np.arange(ack.start_frame, last + 1)
    want = reference_pulses(seq, servos, ack.start_frame, frames, widths[ack.start_frame - 1], repeat=0)
    err = np.abs(widths[frames] - want)
    i, j = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() <= 1, f"frame {frames[i]} servo {j}: {widths[frames[i]]} us, want {want[i]}"


def test_upload_replaces_only_when_complete(bridge, servos, geometry):
    """A new upload is staged beside the stored sequence; the stored one plays until the commit."""
    rng = np.random.default_rng(2)
    a = random_sequence(rng, geometry, 40, np.full(39, 100), 100)
    b = random_sequence(rng, geometry, geometry.max_keyframes, np.full(geometry.max_keyframes - 1, 60), 100)
    id_a = bridge.upload(a)
    bridge.play(id_a, repeat=0)
    id_b = bridge.upload(b)             # while a plays: the arena holds 2 x max_keyframes
    s = bridge.status()
    assert s.playing and s.playing_id == id_a and s.stored_id == id_b and s.stored_keyframes == len(b)
    # a third one while a (no longer stored) still plays: it may overwrite neither a nor b
    c = random_sequence(rng, geometry, geometry.max_keyframes, np.full(geometry.max_keyframes - 1, 50), 100)
    with pytest.raises(NakError, match="BUSY") as e:
        bridge.upload(c)
    assert e.value.code == P.Err.BUSY
    s = bridge.status()
    assert s.playing and s.playing_id == id_a and s.stored_id == id_b and s.stored_keyframes == len(b)
    ack = bridge.play(id_b, repeat=1)
    assert ack.duration_ms == round(b.duration * 1000)
    assert bridge.status().playing_id == id_b
