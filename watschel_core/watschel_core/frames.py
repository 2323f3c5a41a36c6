"""What the robot gets: the firmware player's frame arithmetic (firmware/core/ws_player.c), bit for bit.

A sequence reaches the servos as integer-µs keyframe pulses at whole-ms times (what the bridge
uploads). Every servo frame (20 ms, `frame_period` in config/servos.yaml) the firmware computes
each servo's pulse by integer linear interpolation between them and holds it for the whole frame.
This module is the one Python copy of that arithmetic, numbered as in docs/frames.md (F1)-(F6);
tests/test_frames.py checks it against the firmware's own code frame by frame, and against the
pulse widths measured on the emulated chip. numpy only, no ROS.

    play = FramePlayback.from_sequence(seq, load_servos(), repeat=2)
    play.frames()          # (F, 4) int µs: every frame until the last keyframe holds
    play.sample(t)         # (..., 4) rad: the servo targets at times t (s), held over each frame
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import ServoCalibration

MAX_REPEAT = 0xFFFF   # PLAY's repeat is a u16 (docs/protocol.md); 0 plays until STOP


def frame_ms(calibration: ServoCalibration) -> int:
    """The servo frame period in whole ms (firmware/tools/gen_config.py refuses any other)."""
    ms = round(calibration.frame_period * 1000)
    if ms <= 0 or abs(ms - calibration.frame_period * 1000) > 1e-9:
        raise ValueError(f"{calibration.source}: frame_period must be a whole number of ms, got {calibration.frame_period} s")
    return ms


def wire_keyframes(seq, calibration: ServoCalibration) -> tuple[np.ndarray, np.ndarray]:
    """(times_ms (N,), pulses (N, 4)) int64: the keyframes a sequence becomes on the wire (F1).

    The same rounding as the bridge's upload: times to the nearest ms, angles to the nearest µs by
    calibration.to_pulse (ValueError past a hard limit).
    """
    return wire_times(seq.times), calibration.to_pulse(np.asarray(seq.positions, dtype=float))   # (F1)


def wire_times(times) -> np.ndarray:
    """Keyframe times (s) as the whole ms the firmware stores, int64 (F1)."""
    return np.rint(np.asarray(times, dtype=float) * 1000.0).astype(np.int64)   # (F1)


def hold_pulses(angles, calibration: ServoCalibration) -> np.ndarray:
    """The integer pulses (4,) the firmware holds for a pose in rad: nearest µs, within the hard limits."""
    p = np.rint(calibration.to_pulse_float(np.asarray(angles, dtype=float).reshape(4))).astype(np.int64)
    return np.clip(p, calibration.pulse_min.astype(np.int64), calibration.pulse_max.astype(np.int64))


def lerp(a, b, num, den) -> np.ndarray:
    """ws_lerp: a + (b - a) num / den to the nearest integer, exact halves up (F4); b once num >= den."""
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    num, den = np.asarray(num, dtype=np.int64), np.asarray(den, dtype=np.int64)
    q = ((b - a) * num + den // 2) // np.maximum(den, 1)   # floor division: halves round up     (F4)
    return np.where(num >= den, b, a + q)


def _checked(times_ms, pulses, start, repeat):
    t = np.asarray(times_ms)
    p = np.asarray(pulses)
    s = np.asarray(start)
    if t.ndim != 1 or len(t) == 0 or p.shape != (len(t), 4) or s.shape != (4,):
        raise ValueError(f"need times_ms (N,) with N >= 1, pulses (N, 4) and start (4,); got {t.shape}, {p.shape}, "
                         f"{s.shape}")
    for name, v in (("times_ms", t), ("pulses", p), ("start", s)):
        if not np.issubdtype(v.dtype, np.integer):
            raise ValueError(f"{name} must be integers (ms, µs), got dtype {v.dtype}")
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        raise ValueError(f"times_ms must start at >= 0 and strictly increase, got {t.tolist()[:8]}...")
    if not 0 <= int(repeat) <= MAX_REPEAT:
        raise ValueError(f"repeat must be in [0, {MAX_REPEAT}] (0: forever), got {repeat}")
    return t.astype(np.int64), p.astype(np.int64), s.astype(np.int64), int(repeat)


def frame_pulses(times_ms, pulses, frames, start, repeat: int = 1, pulse_min=None, pulse_max=None, *,
                 period_ms: int) -> np.ndarray:
    """The pulses (F, 4) int64 µs the firmware puts out in servo frames `frames` (F,) of a playback.

    times_ms (N,) and pulses (N, 4): the keyframes as uploaded; frame 0 is PLAY's start_frame (t = 0),
    negative frames show `start` (4,), the pose held when PLAY came. repeat: cycles to play, 0 forever.
    The result is that of a firmware computing every frame (STATUS: 0 late frames), clamped to
    [pulse_min, pulse_max] where given, as the firmware clamps every frame. period_ms: T_f, frame_ms().
    """
    tk, pk, start, repeat = _checked(times_ms, pulses, start, repeat)
    n = np.asarray(frames, dtype=np.int64).reshape(-1)
    d = int(tk[-1])                                      # duration of one cycle, ms
    t = n * period_ms                                    # (F2) time of frame n since t = 0
    c = t // max(d, 1)                                   # (F3) cycle
    tc = t - c * d                                       # (F3) time within the cycle
    first = tc <= tk[0]                                  # (F5) from the held pose to keyframe 0
    k = np.minimum(np.maximum(np.searchsorted(tk, tc, side="left"), 1), len(tk) - 1)   # tk[k-1] < tc <= tk[k]
    held = np.where((c == 0)[:, None], start, pk[-1])   # (F5) a repeat starts from the last keyframe
    a = np.where(first[:, None], held, pk[k - 1])
    b = np.where(first[:, None], pk[0], pk[k])
    num = np.where(first, tc, tc - tk[k - 1])[:, None]
    den = np.where(first, tk[0], tk[k] - tk[k - 1])[:, None]
    out = lerp(a, b, num, den)                           # (F4)
    done = (d == 0) | ((repeat > 0) & (c >= repeat))     # (F6) past the last cycle: hold the last keyframe
    out = np.where(done[:, None], pk[-1], out)
    out = np.where((n < 0)[:, None], start, out)
    if pulse_min is not None:
        out = np.maximum(out, np.asarray(pulse_min).astype(np.int64))
    if pulse_max is not None:
        out = np.minimum(out, np.asarray(pulse_max).astype(np.int64))
    return out


def end_frame(times_ms, repeat: int, *, period_ms: int) -> int:
    """The first frame that holds the last keyframe for good: ceil(repeat D / T_f) (F6); repeat >= 1."""
    if repeat < 1:
        raise ValueError("repeat 0 plays until STOP: it has no last frame")
    return -(-int(repeat) * int(np.asarray(times_ms)[-1]) // period_ms)


@dataclass(frozen=True)
class FramePlayback:
    """One PLAY of a sequence as the firmware performs it: wire keyframes, the pose held at PLAY, repeat."""

    times_ms: np.ndarray   # (N,) int64, ms since t = 0
    pulses: np.ndarray     # (N, 4) int64, µs, JOINT_NAMES order
    start: np.ndarray      # (4,) int64, µs: the pose held when PLAY came
    calibration: ServoCalibration
    repeat: int = 1        # cycles; 0 plays until STOP

    def __post_init__(self):
        t, p, s, r = _checked(self.times_ms, self.pulses, self.start, self.repeat)
        for name, v in (("times_ms", t), ("pulses", p), ("start", s), ("repeat", r)):
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
            object.__setattr__(self, name, v)

    @classmethod
    def from_sequence(cls, seq, calibration: ServoCalibration, repeat: int = 1, start=None) -> "FramePlayback":
        """start: the held pulses (4,) µs (hold_pulses() converts a pose in rad); default keyframe 0's,
        so that nothing moves before t0 (as KeyframeSequence.sample)."""
        times_ms, pulses = wire_keyframes(seq, calibration)
        start = pulses[0] if start is None else np.asarray(start)
        return cls(times_ms, pulses, start, calibration, repeat)

    @property
    def period_ms(self) -> int:
        return frame_ms(self.calibration)

    @property
    def duration_ms(self) -> int:
        return int(self.times_ms[-1])

    def pulses_at(self, frames) -> np.ndarray:
        """Pulses (F, 4) int64 µs of frames (F,), frame 0 at t = 0 (negative: the held start pose)."""
        c = self.calibration
        return frame_pulses(self.times_ms, self.pulses, frames, self.start, self.repeat,
                            c.pulse_min.astype(np.int64), c.pulse_max.astype(np.int64), period_ms=self.period_ms)

    def frames(self) -> np.ndarray:
        """Pulses (F, 4) of frames 0 .. end_frame: the whole playback, its last row held from then on."""
        return self.pulses_at(np.arange(end_frame(self.times_ms, self.repeat, period_ms=self.period_ms) + 1))

    def angles(self, frames) -> np.ndarray:
        """Servo target angles (F, 4) rad of frames (F,): their pulses through the calibration."""
        return self.calibration.to_angle(self.pulses_at(frames))

    def frame_at(self, t) -> np.ndarray:
        """The frame index (int64, shape of t) playing at times t (s): floor(t / T_f) (F2)."""
        t_us = np.rint(np.asarray(t, dtype=float) * 1e6)   # whole µs, so that k T_f in float is frame k
        return (t_us // (self.period_ms * 1000)).astype(np.int64)

    def sample_pulses(self, t) -> np.ndarray:
        """Pulses (..., 4) int64 at times t (s): each frame's value held over its 20 ms."""
        n = self.frame_at(t)
        return self.pulses_at(n.reshape(-1)).reshape(n.shape + (4,))

    def sample(self, t) -> np.ndarray:
        """Servo targets (..., 4) rad at times t (s), held over each frame: what the twin's servos get."""
        return self.calibration.to_angle(self.sample_pulses(t))
