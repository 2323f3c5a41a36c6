"""watschel_core.frames is the firmware's frame arithmetic, bit for bit (docs/frames.md).

Three witnesses: the firmware's own code (firmware/build/play_frames: the real core, ws_app + ws_store +
ws_player, built for the host under ASan/UBSan) on many random sequences; the exact rational definition
of docs/frames.md evaluated with fractions; and the pulse widths measured on the emulated ATmega328P.
"""
from __future__ import annotations

import subprocess
from fractions import Fraction
from math import floor

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest_firmware import FIRMWARE, wait_until_holding
from watschel_core.config import load_servos
from watschel_core.frames import FramePlayback, end_frame, frame_ms, frame_pulses, hold_pulses, wire_keyframes
from watschel_core.sequence import KeyframeSequence
from watschel_servo_bridge.bridge import to_wire

PLAY_FRAMES = FIRMWARE / "build" / "play_frames"
PERIOD_MS = frame_ms(load_servos())
WRAP_FRAME = 2**32 // PERIOD_MS   # the first frame whose playback time (ms) no longer fits a u32
JUMP = 50_000_000                 # most frames between two asked for: 1e9 ms, under the player's 2^31 ms bound
MAX_CONTIGUOUS = 2500             # frames asked for from t = 0 (then windows around the cycle ends)


@pytest.fixture(scope="module")
def play_frames():
    r = subprocess.run(["make", "-C", str(FIRMWARE), "build/play_frames"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return PLAY_FRAMES


def firmware(exe, blocks):
    """Run the host build on blocks (times_ms, pulses, start, repeat, ranges); per block (duration_ms or
    the NAK line, offsets (F,), pulses (F, 4))."""
    lines = []
    for times_ms, pulses, start, repeat, ranges in blocks:
        lines.append(f"seq {len(times_ms)} {repeat} " + " ".join(str(int(v)) for v in start))
        lines += [f"{int(t)} " + " ".join(str(int(v)) for v in p) for t, p in zip(times_ms, pulses)]
        lines += [f"frames {a} {b}" for a, b in ranges] + ["end"]
    r = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out, rows, head = [], [], None
    for ln in r.stdout.splitlines():
        w = ln.split()
        if w[0] == "end":
            a = np.array(rows, dtype=np.int64).reshape(-1, 5)
            out.append((head, a[:, 0], a[:, 1:]))
            rows, head = [], None
        elif w[0] in ("ack", "nak"):
            head = ln if w[0] == "nak" else int(w[2])
        else:
            rows.append([int(v) for v in w])
    assert len(out) == len(blocks), r.stdout[-2000:]
    return out


def windows(duration_ms, repeat, far=False):
    """Ascending frame ranges: from t = 0, then around each cycle end and the end; far: up to past 2^32 ms."""
    stop = end_frame([duration_ms], repeat, period_ms=PERIOD_MS) + 4 if repeat else MAX_CONTIGUOUS
    ranges = [(0, min(stop, MAX_CONTIGUOUS))]
    marks = [c * duration_ms // PERIOD_MS for c in range(1, min(repeat or 3, 3) + 1)]
    if repeat:
        marks.append(stop - 4)
    if far:
        marks.append(WRAP_FRAME)
    for m in sorted(marks):
        while m - ranges[-1][1] > JUMP:   # the chip computes every frame: jump at most JUMP at once
            ranges.append((ranges[-1][1] + JUMP, ranges[-1][1] + JUMP + 1))
        a, b = max(m - 3, ranges[-1][1]), m + 4
        if b > a:
            ranges.append((a, b))
    return ranges


def exact(times_ms, pulses, start, repeat, n):
    """docs/frames.md evaluated with exact fractions, one frame at a time (F2)-(F6)."""
    t_k = [int(v) for v in times_ms]
    d = t_k[-1]
    if n < 0:
        return [int(v) for v in start]
    c, tc = divmod(PERIOD_MS * n, d) if d else (1, 0)
    if d == 0 or (repeat and c >= repeat):
        return [int(v) for v in pulses[-1]]
    knots = [0] + t_k
    poses = [start if c == 0 else pulses[-1]] + list(pulses)
    k = next(i for i in range(1, len(knots)) if tc <= knots[i])
    if knots[k] == knots[k - 1]:   # t0 = 0: keyframe 0 at once
        return [int(v) for v in poses[k]]
    w = Fraction(tc - knots[k - 1], knots[k] - knots[k - 1])
    return [floor(int(a) + (int(b) - int(a)) * w + Fraction(1, 2)) for a, b in zip(poses[k - 1], poses[k])]


@st.composite
def playbacks(draw, servos, capacity):
    lo, hi = servos.pulse_min.astype(int), servos.pulse_max.astype(int)
    n = draw(st.integers(1, capacity))
    step = st.one_of(st.integers(1, 150), st.integers(1, 12).map(lambda k: PERIOD_MS * k),   # off and on the grid
                     st.integers(1000, 0xFFFF))                                             # long holds
    first = st.one_of(st.just(0), step)
    times = np.cumsum([draw(first)] + [draw(step) for _ in range(n - 1)])
    pulse = st.tuples(*(st.integers(int(a), int(b)) for a, b in zip(lo, hi)))
    pulses = np.array([draw(pulse) for _ in range(n)], dtype=np.int64)
    start = np.array(draw(pulse), dtype=np.int64)
    repeat = draw(st.one_of(st.sampled_from([0, 1, 2, 3]), st.integers(4, 0xFFFF)))
    return times, pulses, start, repeat


def check_block(servos, block, result):
    times_ms, pulses, start, repeat, _ = block
    duration, offsets, got = result
    assert duration == int(times_ms[-1]), duration
    want = frame_pulses(times_ms, pulses, offsets, start, repeat, servos.pulse_min, servos.pulse_max, period_ms=PERIOD_MS)
    bad = np.argwhere(got != want)
    assert not len(bad), (f"frame {offsets[bad[0][0]]} servo {bad[0][1]}: firmware {got[bad[0][0]]}, "
                          f"frames.py {want[bad[0][0]]}")
    return offsets, want


def test_firmware_bit_for_bit(play_frames, servos, geometry):
    """Many random sequences, every frame and servo equal to the firmware's; some also checked exactly."""
    strategy = playbacks(servos, geometry.max_keyframes)

    @settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(st.lists(strategy, min_size=1, max_size=4), st.booleans())
    def run(cases, far):
        blocks = [(t, p, s, r, windows(int(t[-1]), r, far and r == 0)) for t, p, s, r in cases]
        for block, result in zip(blocks, firmware(play_frames, blocks)):
            offsets, want = check_block(servos, block, result)
            t, p, s, r, _ = block
            for i in np.linspace(0, len(offsets) - 1, 25).astype(int):   # the definition itself
                assert list(want[i]) == exact(t, p, s, r, int(offsets[i])), offsets[i]

    run()


def test_no_wrap_after_2_32_ms(play_frames, servos):
    """repeat = 0 past 2^32 ms (49.7 days): the playback clock runs on, no jump at the u32 wrap.

    Before the fix the frame at 2^32 ms jumped back to another point of the cycle (here 168 µs at once)."""
    lo, hi = servos.pulse_min.astype(int), servos.pulse_max.astype(int)
    times = np.array([1000, 2000])
    pulses = np.array([lo, hi])
    start = lo.copy()
    ranges = windows(2000, 0, far=True)
    (result,) = firmware(play_frames, [(times, pulses, start, 0, ranges)])
    offsets, want = check_block(servos, (times, pulses, start, 0, ranges), result)
    near = offsets >= WRAP_FRAME - 3
    assert near.sum() == 7 and np.all(np.diff(offsets[near]) == 1)
    assert [list(v) for v in want[near]] == [exact(times, pulses, start, 0, int(n)) for n in offsets[near]]
    step = np.abs(np.diff(result[2][near], axis=0)).max()
    assert step <= int(np.ceil((hi - lo).max() * PERIOD_MS / 1000)), f"{step} us in one frame at the 2^32 ms wrap"


def test_exact_halves_round_up(play_frames, servos):
    """A pulse exactly between two integers rounds up, on falling segments as on rising ones (F4)."""
    lo = servos.pulse_min.astype(int)
    a = lo + 100
    times = np.array([40, 80])
    pulses = np.array([a - 1, a])          # falls by 1 over 40 ms, then rises by 1 over 40 ms
    (result,) = firmware(play_frames, [(times, pulses, a, 1, [(0, 6)])])
    _, want = check_block(servos, (times, pulses, a, 1, [(0, 6)]), result)
    assert list(want[:, 0]) == [a[0], a[0], a[0] - 1, a[0], a[0], a[0]]   # 1 frame at 20 ms: a - 0.5 -> a
    assert list(want[1]) == exact(times, pulses, a, 1, 1) and list(want[3]) == exact(times, pulses, a, 1, 3)


def test_refused_like_the_firmware(play_frames, servos):
    """What the firmware refuses is not playable here either: times not increasing."""
    lo = servos.pulse_min.astype(int)
    (result,) = firmware(play_frames, [(np.array([100, 100]), np.array([lo, lo]), lo, 1, [(0, 3)])])
    assert str(result[0]).startswith("nak 2 6 1")   # UPLOAD, BAD_TIME, keyframe 1
    with pytest.raises(ValueError, match="strictly increase"):
        frame_pulses([100, 100], [lo, lo], [0], lo, period_ms=PERIOD_MS)


def test_wire_keyframes_are_the_bridges(servos, geometry):
    """The keyframe pulses and times frames.py plays are those the bridge uploads (the same rounding)."""
    rng = np.random.default_rng(11)
    for _ in range(50):
        n = int(rng.integers(1, geometry.max_keyframes + 1))
        times = np.cumsum(rng.uniform(0.0005, 0.4, n))
        seq = KeyframeSequence(times, rng.uniform(geometry.lower, geometry.upper, (n, 4)))
        try:
            wire = to_wire(seq, servos)
        except Exception:   # two times within one ms: the bridge refuses, nothing to compare
            continue
        t, p = wire_keyframes(seq, servos)
        assert np.array_equal(t, wire.times_ms) and np.array_equal(p, wire.pulses)


def test_playback_helpers(servos, geometry):
    """frames() ends where the last keyframe holds; sample(t) holds each frame's value for 20 ms."""
    rng = np.random.default_rng(3)
    seq = KeyframeSequence([0.013, 0.11, 0.3, 0.517], rng.uniform(geometry.lower, geometry.upper, (4, 4)))
    start = hold_pulses(np.zeros(4), servos)
    play = FramePlayback.from_sequence(seq, servos, repeat=2, start=start)
    f = play.frames()
    assert len(f) == end_frame(play.times_ms, 2, period_ms=PERIOD_MS) + 1 == 53 and np.array_equal(f[-1], play.pulses[-1])
    assert np.array_equal(f[0], start)
    t = np.array([-0.001, 0.0, 0.0199, 0.02, 0.04, 0.06, 0.3 - 1e-4, 10.0])
    n = np.array([-1, 0, 0, 1, 2, 3, 14, 500])
    assert np.array_equal(play.frame_at(t), n)
    assert np.array_equal(play.sample_pulses(t), play.pulses_at(n))
    assert np.allclose(play.sample(t), servos.to_angle(play.pulses_at(n)))
    assert np.allclose(play.angles(n[3:-1]), servos.to_angle(f[n[3:-1]])) and np.array_equal(play.pulses_at([500])[0], f[-1])
    # within a 20 ms frame nothing changes, whatever the sequence does in between
    assert np.array_equal(play.sample_pulses(np.linspace(0.1, 0.1199, 30)), np.repeat(f[5:6], 30, axis=0))
    # default start: keyframe 0's pulses, as KeyframeSequence.sample
    assert np.array_equal(FramePlayback.from_sequence(seq, servos).pulses_at([-1])[0], play.pulses[0])


def test_emulated_chip_pulses(chip, bridge, servos, geometry):
    """The emulated ATmega328P's measured widths equal frames.py in every frame, exactly (to the cycle)."""
    lo, hi = servos.pulse_min.astype(int), servos.pulse_max.astype(int)
    rng = np.random.default_rng(5)
    times = np.array([260, 300, 340, 357, 420, 460, 700, 740, 801, 1000])   # on and off the 20 ms grid
    pulses = rng.integers(lo, hi + 1, size=(len(times), 4))
    pulses[1] = pulses[0] - 1                      # falling by 1 over 40 ms: an exact half at 280 ms
    pulses[1] = np.maximum(pulses[1], lo)
    seq = KeyframeSequence(times / 1000.0, servos.to_angle(pulses))
    assert np.array_equal(wire_keyframes(seq, servos)[1], pulses)
    seq_id = bridge.upload(seq)
    held = np.array(bridge.status().pulses)
    ack = bridge.play(seq_id, repeat=2)
    s = wait_until_holding(bridge)
    assert s.late_frames == 0
    starts, widths = chip.frames()
    frames = np.arange(ack.start_frame - 1, ack.start_frame + end_frame(times, 2, period_ms=PERIOD_MS) + 5)
    assert len(widths) > frames[-1], "edge log shorter than the playback"
    want = FramePlayback.from_sequence(seq, servos, repeat=2, start=held).pulses_at(frames - ack.start_frame)
    got = widths[frames]
    assert np.all(got == np.rint(got))
    bad = np.argwhere(got != want)
    assert not len(bad), f"frame {frames[bad[0][0]]}: chip {got[bad[0][0]]}, frames.py {want[bad[0][0]]}"
