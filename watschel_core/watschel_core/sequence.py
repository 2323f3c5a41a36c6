"""The joint-space keyframe sequence: the contract every Watschel consumer shares.

A sequence is N keyframes, each a time (s, strictly increasing, >= 0, no step longer than
sequence.max_dt) and joint angles (rad) in JOINT_NAMES order [δ11, δ12, δ21, δ22]. Playback
semantics (docs/sequence.md), shared with the twin and the firmware: from the pose held at start to
keyframe 0 over [0, t0], then linear from keyframe to keyframe, holding the last keyframe after its time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import Geometry, load_geometry
from .names import JOINT_NAMES

LIMIT_TOL = 1e-9  # rad, slack on joint-limit checks (float round trips)


class SequenceError(ValueError):
    """An invalid keyframe sequence; the message names what is wrong."""


@dataclass(frozen=True)
class KeyframeSequence:
    times: np.ndarray       # (N,) s
    positions: np.ndarray   # (N, 4) rad, JOINT_NAMES order
    names: tuple = ()       # optional keyframe names, for tables and messages

    def __init__(self, times, positions, joint_names=JOINT_NAMES, names=()):
        joint_names = tuple(joint_names)
        try:
            t = np.array(times, dtype=float).reshape(-1)
            q = np.array(positions, dtype=float)
        except (TypeError, ValueError) as e:
            raise SequenceError(f"times and positions must be numbers: {e}") from None
        unknown = [n for n in joint_names if n not in JOINT_NAMES]
        if unknown:
            raise SequenceError(f"unknown joint name(s) {unknown}; expected {list(JOINT_NAMES)}")
        if len(set(joint_names)) != len(joint_names) or len(joint_names) != len(JOINT_NAMES):
            raise SequenceError(f"joint_names must name each of {list(JOINT_NAMES)} once, got {list(joint_names)}")
        if q.ndim != 2 or q.shape != (len(t), len(JOINT_NAMES)):
            raise SequenceError(f"positions must have shape ({len(t)}, 4) for {len(t)} times, got {q.shape}")
        order = [joint_names.index(n) for n in JOINT_NAMES]
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", q[:, order])
        if names and len(names) != len(t):
            raise SequenceError(f"{len(names)} keyframe names for {len(t)} keyframes")
        object.__setattr__(self, "names", tuple(names))
        self.times.setflags(write=False)
        self.positions.setflags(write=False)

    def __len__(self) -> int:
        return len(self.times)

    def __eq__(self, other) -> bool:
        return (isinstance(other, KeyframeSequence) and np.array_equal(self.times, other.times)
                and np.array_equal(self.positions, other.positions))

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self) else 0.0

    def validate(self, geometry: Geometry | None = None, max_keyframes: int | None = None) -> "KeyframeSequence":
        """Raise SequenceError naming the first problem; return self when valid."""
        g = geometry or load_geometry()
        check_count(len(self), g.max_keyframes if max_keyframes is None else max_keyframes)
        for k in range(len(self)):
            for j, name in enumerate(JOINT_NAMES):
                if not math.isfinite(self.positions[k, j]):
                    raise SequenceError(f"keyframe {k}: {name} is not finite ({self.positions[k, j]})")
        check_times(self.times, g.max_dt)
        low = self.positions < g.lower - LIMIT_TOL
        high = self.positions > g.upper + LIMIT_TOL
        if low.any() or high.any():
            k, j = (int(v) for v in np.argwhere(low | high)[0])
            raise SequenceError(
                f"keyframe {k}: {JOINT_NAMES[j]} = {self.positions[k, j]:.6f} rad is outside its limits "
                f"[{g.lower[j]:.6f}, {g.upper[j]:.6f}]")
        return self

    def sample(self, t, start=None) -> np.ndarray:
        """Joint targets (..., 4) at times t (s): start -> keyframe 0 over [0, t0], linear between keyframes, hold last.

        start: the pose held when playback begins (default: keyframe 0, so nothing moves before t0).
        """
        t = np.asarray(t, dtype=float)
        start = self.positions[0] if start is None else np.asarray(start, dtype=float).reshape(4)
        if self.times[0] > 0:
            times = np.concatenate([[0.0], self.times])
            pos = np.vstack([start, self.positions])
        else:
            times, pos = self.times, self.positions
        if len(times) == 1:
            return np.broadcast_to(pos[0], t.shape + (4,)).copy()
        return np.stack([np.interp(t, times, pos[:, j]) for j in range(4)], axis=-1)

    # --- trajectory_msgs/JointTrajectory (watschel_core.messages, imported lazily: the library needs no ROS) ---
    def to_msg(self, frame_id: str = ""):
        from .messages import trajectory_msg
        return trajectory_msg(self.times, self.positions, JOINT_NAMES, frame_id)

    @classmethod
    def from_msg(cls, msg) -> "KeyframeSequence":
        """Build from a JointTrajectory (joints in any order). Raises SequenceError on malformed messages."""
        names, times, rows = trajectory_arrays(msg)
        return cls(times, rows, joint_names=names)


def check_count(n: int, max_keyframes: int, what: str = "sequence") -> None:
    """SequenceError unless 1 <= n <= max_keyframes: call it before building n keyframes."""
    if n < 1:
        raise SequenceError(f"{what} has no keyframes")
    if n > max_keyframes:
        raise SequenceError(f"{what} has {n} keyframes, more than the {max_keyframes} the firmware can store "
                            f"(sequence.max_keyframes)")


def check_times(times, max_dt: float) -> None:
    """SequenceError naming the keyframe unless the times are finite, t0 >= 0, strictly increasing and no
    step (t0 itself, then t_k - t_k-1) is longer than max_dt s (sequence.max_dt: the firmware's u16 ms)."""
    t = np.asarray(times, dtype=float).reshape(-1)
    prev = 0.0
    for k, tk in enumerate(t):
        if not math.isfinite(tk):
            raise SequenceError(f"keyframe {k}: time is not finite ({tk})")
        if k == 0 and tk < 0:
            raise SequenceError(f"keyframe 0: time {tk} s is negative")
        if k > 0 and tk <= prev:
            raise SequenceError(f"keyframe {k}: times must strictly increase, got {tk} s after {prev} s")
        if tk - prev > max_dt:
            what = "its time" if k == 0 else f"the step from keyframe {k - 1}"
            raise SequenceError(f"keyframe {k}: time {tk:g} s: {what} is {tk - prev:g} s, more than the "
                                f"{max_dt:g} s the firmware stores (sequence.max_dt)")
        prev = tk


def trajectory_arrays(msg) -> tuple[list, np.ndarray, np.ndarray]:
    """(joint_names, times (N,), positions (N, len(names))) of a JointTrajectory; SequenceError if malformed."""
    names = list(msg.joint_names)
    times, rows = [], []
    for k, p in enumerate(msg.points):
        if len(p.positions) != len(names):
            raise SequenceError(f"keyframe {k}: {len(p.positions)} positions for {len(names)} joint names")
        d = p.time_from_start
        if not 0 <= d.nanosec < 10**9:
            raise SequenceError(f"keyframe {k}: time_from_start.nanosec = {d.nanosec} must be in [0, 10^9)")
        times.append(d.sec + d.nanosec * 1e-9)
        rows.append(list(p.positions))
    return names, np.array(times, dtype=float), np.array(rows, dtype=float).reshape(len(times), len(names))
