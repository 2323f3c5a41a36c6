"""Servo calibration: the chip's calibration mode and EEPROM record over the protocol, the wizard's
state machine, the pose check and the servos.yaml writer. Pure library (no terminal, no ROS).

    with Bridge(port, check_limits=False) as b:
        enter(b); jog(b, servo=0, pulse=1600); leave(b)
        store(b, calibration, geometry)          # CAL_STORE: the chip checks it, keeps it in EEPROM
        read(b)                                  # CAL_READ x 4: what the chip has in force, and from where

The wizard (`Wizard`) takes key names ("up", "down", "+", "-", "left", "right", "enter", "q", "y",
"n") and drives a `ChipDevice` (or anything with its five methods); the terminal (`cli.py
calibrate`) and the studio's page only turn their input into those keys and show `Wizard.prompt()`.
"""
from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from ruamel.yaml.comments import CommentedMap
from ruamel.yaml.error import YAMLError

from watschel_core import protocol as P
from watschel_core.config import ConfigError, Geometry, ServoCalibration, load_servos
from watschel_core.files import replace_checked
from watschel_keyframes.gait import DEFAULT_GAIT, load_gait
from watschel_keyframes.gaitfile import dump, keep_untouched_lines, round_trip_yaml

from .bridge import BridgeError, NakError, WireSequence

STEPS = (1, 10, 50)          # µs per jog key
TEMPLATE = "docs/img/angle_template.svg"   # the printable angle template the reference angles are read on
POSE_GAIT = DEFAULT_GAIT     # its first start keyframe is the standing pose
POSE_MOVE_S = 1.0            # the pose check moves there in 1 s
KEEPALIVE_S = 1.0            # a jog is repeated this often while waiting for keys (the chip's timeout: 5 s)
SERVO_FMT = "<5H2i"          # pulse_min, pulse_max, home, pulse_a, pulse_b (µs); angle_a, angle_b (µrad)
assert struct.calcsize(SERVO_FMT) == P.CAL_SERVO_LEN and P.SERVO_COUNT * P.CAL_SERVO_LEN == P.CAL_RECORD_LEN


class CalibrationError(ValueError):
    """A calibration the firmware (or servos.yaml's loader) would not take; the message names joint and field."""


# ---------------------------------------------------------------- the record
def home_pulses(cal: ServoCalibration, geometry: Geometry) -> np.ndarray:
    """The pulses of every joint at 0 rad (clipped to the joint range and the limits): the chip's home pose,
    computed exactly as firmware/tools/gen_config.py computes the compiled default's."""
    q = np.clip(np.zeros(len(cal.pulse_a)), geometry.lower, geometry.upper)
    return np.clip(np.rint(cal.to_pulse_float(q)), cal.pulse_min, cal.pulse_max).astype(int)


def firmware_problems(cal: ServoCalibration, geometry: Geometry) -> list[str]:
    """What the chip's CAL_STORE would refuse (docs/protocol.md, Calibration), one line per problem."""
    out = []
    home = home_pulses(cal, geometry)
    for j, name in enumerate(cal.joint_names):
        lo, hi = int(cal.pulse_min[j]), int(cal.pulse_max[j])
        pa, pb = int(cal.pulse_a[j]), int(cal.pulse_b[j])
        if lo < P.CAL_PULSE_LOW:
            out.append(f"{name}: pulse_min {lo} us is below {P.CAL_PULSE_LOW} us")
        if hi > P.CAL_PULSE_HIGH or hi <= lo:
            out.append(f"{name}: pulse_max {hi} us must be above pulse_min and at most {P.CAL_PULSE_HIGH} us")
        elif hi - lo > P.CAL_RANGE_MAX:
            out.append(f"{name}: pulse_max - pulse_min = {hi - lo} us is over {P.CAL_RANGE_MAX} us")
        if not lo <= home[j] <= hi:
            out.append(f"{name}: the pulse at 0 rad, {home[j]} us, is outside [{lo}, {hi}] us")
        for key, p in (("pulse_a", pa), ("pulse_b", pb)):
            if not P.CAL_PULSE_LOW <= p <= P.CAL_PULSE_HIGH:
                out.append(f"{name}: {key} {p} us is outside [{P.CAL_PULSE_LOW}, {P.CAL_PULSE_HIGH}] us")
        for key in ("angle_a", "angle_b"):
            if abs(round(getattr(cal, key)[j] * 1e6)) > P.CAL_ANGLE_MAX:
                out.append(f"{name}: {key} {getattr(cal, key)[j]} rad is beyond +-pi")
        if pa == pb or round(cal.angle_a[j] * 1e6) == round(cal.angle_b[j] * 1e6):
            out.append(f"{name}: pulse_a/pulse_b and angle_a/angle_b must both differ (the slope)")
    return out


def check_for_firmware(cal: ServoCalibration, geometry: Geometry) -> None:
    problems = firmware_problems(cal, geometry)
    if problems:
        raise CalibrationError(f"{cal.source or 'calibration'}: " + "; ".join(problems))


def encode_record(cal: ServoCalibration, geometry: Geometry) -> bytes:
    """The 72-byte calibration record of CAL_STORE (checked first: CalibrationError)."""
    check_for_firmware(cal, geometry)
    home = home_pulses(cal, geometry)
    return b"".join(struct.pack(SERVO_FMT, int(cal.pulse_min[j]), int(cal.pulse_max[j]), int(home[j]),
                                int(cal.pulse_a[j]), int(cal.pulse_b[j]), round(cal.angle_a[j] * 1e6),
                                round(cal.angle_b[j] * 1e6)) for j in range(P.SERVO_COUNT))


@dataclass(frozen=True)
class ChipServo:
    """One servo's part of the calibration in force on the chip (CAL_REPLY)."""

    servo: int
    source: int
    pulse_min: int
    pulse_max: int
    home: int
    pulse_a: int
    pulse_b: int
    angle_a: float     # rad (stored as µrad)
    angle_b: float

    @classmethod
    def decode(cls, p: bytes) -> "ChipServo":
        if len(p) != P.CAL_REPLY_LEN:
            raise ValueError(f"CAL_REPLY payload must be {P.CAL_REPLY_LEN} bytes, got {len(p)}")
        lo, hi, home, pa, pb, aa, ab = struct.unpack_from(SERVO_FMT, p, 2)
        return cls(p[0], p[1], lo, hi, home, pa, pb, aa * 1e-6, ab * 1e-6)


@dataclass(frozen=True)
class ChipCalibration:
    source: int
    servos: tuple      # ChipServo x 4

    @property
    def source_text(self) -> str:
        return P.CAL_SOURCE_NAMES.get(self.source, f"unknown ({self.source})")

    def as_servos(self, frame_period: float, source: str = "chip") -> ServoCalibration:
        col = {k: np.array([getattr(s, k) for s in self.servos], dtype=float)
               for k in ("angle_a", "pulse_a", "angle_b", "pulse_b", "pulse_min", "pulse_max")}
        return ServoCalibration(**col, frame_period=frame_period, source=source)


# ---------------------------------------------------------------- over the protocol
def _ack(frame: P.Frame, req: int, n: int) -> bytes:
    if frame.type != P.Msg.ACK or len(frame.payload) != n or frame.payload[0] != req:
        raise BridgeError(f"{P.Msg(req).name} answered with message 0x{frame.type:02x} {frame.payload.hex()}")
    return frame.payload


def enter(bridge) -> int:
    """CAL_ENTER (again: the chip's 5 s timeout starts over); returns the first frame in calibration mode."""
    p = _ack(bridge.request(P.Msg.CAL_ENTER), P.Msg.CAL_ENTER, P.ACK_CAL_LEN)
    return int.from_bytes(p[2:6], "little")


def jog(bridge, servo: int, pulse: int) -> int:
    """Servo `servo` to the raw pulse (500-2500 µs; the others hold); returns the first frame showing it.
    The chip left calibration mode meanwhile (its timeout): entered again, once."""
    if not 0 <= servo < P.SERVO_COUNT:
        raise ValueError(f"servo must be 0..{P.SERVO_COUNT - 1}, got {servo}")
    if not P.CAL_PULSE_LOW <= pulse <= P.CAL_PULSE_HIGH:
        raise ValueError(f"pulse must be in [{P.CAL_PULSE_LOW}, {P.CAL_PULSE_HIGH}] us, got {pulse}")
    payload = struct.pack("<BH", servo, pulse)
    try:
        f = bridge.request(P.Msg.CAL_JOG, payload)
    except NakError as e:
        if e.code != P.Err.NOT_CALIBRATING:
            raise
        enter(bridge)
        f = bridge.request(P.Msg.CAL_JOG, payload)
    return int.from_bytes(_ack(f, P.Msg.CAL_JOG, P.ACK_CAL_LEN)[2:6], "little")


def leave(bridge) -> int:
    """CAL_EXIT: the normal limits from the returned frame on."""
    p = _ack(bridge.request(P.Msg.CAL_EXIT), P.Msg.CAL_EXIT, P.ACK_CAL_LEN)
    return int.from_bytes(p[2:6], "little")


def store(bridge, cal: ServoCalibration | None, geometry: Geometry) -> int:
    """CAL_STORE `cal` into the chip's EEPROM (None: erase it, the compiled default again); in force at once.
    Returns the calibration source now in force; bridge.info is read again (its limits changed)."""
    if cal is None:
        payload = bytes([P.CAL_STORE_DEFAULT]) + bytes(P.CAL_RECORD_LEN)
    else:
        payload = bytes([0]) + encode_record(cal, geometry)
    f = bridge.request(P.Msg.CAL_STORE, payload, timeout=max(2.0, bridge.timeout))
    source = _ack(f, P.Msg.CAL_STORE, P.ACK_CAL_STORE_LEN)[1]
    bridge.info = bridge.hello()
    return source


def read(bridge) -> ChipCalibration:
    """The calibration in force on the chip (CAL_READ per servo) and where it comes from."""
    servos = []
    for j in range(P.SERVO_COUNT):
        f = bridge.request(P.Msg.CAL_READ, bytes([j]))
        if f.type != P.Msg.CAL_REPLY:
            raise BridgeError(f"CAL_READ answered with message 0x{f.type:02x}")
        servos.append(ChipServo.decode(f.payload))
    return ChipCalibration(servos[0].source, tuple(servos))


# ---------------------------------------------------------------- pose check
def standing_pulses(cal: ServoCalibration, geometry: Geometry, gait: str = POSE_GAIT) -> np.ndarray:
    """The standing keyframe (the first start keyframe of the default gait) through the IK and `cal` (µs)."""
    g = load_gait(gait)
    q = g.joint_poses(geometry, "grid", servos=cal)[g.start[0]]
    return cal.to_pulse(q)


# ---------------------------------------------------------------- servos.yaml
def calibration_from_points(start: ServoCalibration, geometry: Geometry, pulse_a, pulse_b) -> ServoCalibration:
    """`start` with the pulses measured at its reference angles; the limits become the pulses of each
    joint's range in config/watschel.yaml (lower, upper) on the new line, rounded to the nearest µs."""
    new = replace(start, pulse_a=np.asarray(pulse_a, dtype=float), pulse_b=np.asarray(pulse_b, dtype=float),
                  source="the recorded calibration")
    ends = np.rint(np.stack([new.to_pulse_float(geometry.lower), new.to_pulse_float(geometry.upper)]))
    return replace(new, pulse_min=ends.min(axis=0), pulse_max=ends.max(axis=0))


def _int(x) -> int:
    return int(round(float(x)))


def write_servos(path: str | os.PathLike, cal: ServoCalibration, geometry: Geometry) -> str:
    """Write `cal` into the servos.yaml at `path` (ruamel round trip: comments, key order and every line not
    changed keep their bytes). The text goes to a temporary file beside it, must load with
    watschel_core.config.load_servos and pass the firmware's checks, and only then replaces the file
    (atomically). CalibrationError ("not saved, <path> unchanged: ...") leaves the file as it was."""
    target = Path(path)
    try:
        base = target.read_text()
        doc = round_trip_yaml().load(base)
    except (OSError, YAMLError) as e:
        raise CalibrationError(f"not saved: {target}: cannot read: {e}") from None
    servos = doc.get("servos") if isinstance(doc, CommentedMap) else None
    if not isinstance(servos, CommentedMap):
        raise CalibrationError(f"not saved: {target}: no 'servos' mapping")
    for j, name in enumerate(cal.joint_names):
        entry = servos.get(name)
        if not isinstance(entry, CommentedMap):
            raise CalibrationError(f"not saved: {target}: no 'servos.{name}' mapping")
        for key in ("pulse_a", "pulse_b", "pulse_min", "pulse_max"):
            if entry.get(key) != _int(getattr(cal, key)[j]):
                entry[key] = _int(getattr(cal, key)[j])
        for key in ("angle_a", "angle_b"):
            v = float(getattr(cal, key)[j])
            if not (isinstance(entry.get(key), (int, float)) and math.isclose(entry[key], v, abs_tol=1e-12)):
                entry[key] = v
    text = keep_untouched_lines(base, dump(doc))
    replace_checked(target, text, lambda tmp: check_for_firmware(load_servos(tmp), geometry), CalibrationError,
                    (ConfigError, CalibrationError))
    return text


# ---------------------------------------------------------------- the wizard
class ChipDevice:
    """What the wizard does to the robot, over a Bridge opened with check_limits=False."""

    def __init__(self, bridge, geometry: Geometry, gait: str = POSE_GAIT):
        self.b, self.geometry, self.gait = bridge, geometry, gait
        self.before = read(bridge)          # restored when the pose check is refused or the wizard quits
        self.stored = False

    def jog(self, servo: int, pulse: int) -> None:
        jog(self.b, servo, pulse)

    def leave(self) -> None:
        leave(self.b)

    def store(self, cal: ServoCalibration) -> None:
        store(self.b, cal, self.geometry)
        self.stored = True

    def pose(self, cal: ServoCalibration) -> np.ndarray:
        """Move to the standing keyframe with `cal` (in force on the chip) in POSE_MOVE_S; returns its pulses."""
        p = standing_pulses(cal, self.geometry, self.gait)
        sid = self.b.upload(WireSequence(np.array([round(POSE_MOVE_S * 1000)]), p.reshape(1, -1)))
        self.b.play(sid, 1)
        return p

    def restore(self) -> None:
        """The chip's calibration as it was before the wizard (an EEPROM record again, or the default)."""
        if not self.stored:
            return
        if self.before.source == P.CAL_EEPROM:
            store(self.b, self.before.as_servos(self.b.info.frame_period_us * 1e-6), self.geometry)
        else:
            store(self.b, None, self.geometry)
        self.stored = False


@dataclass
class _Point:
    joint: int
    which: str        # "a" or "b"


class Wizard:
    """The calibration steps as a state machine: keys in, device calls and a prompt out.

    Phases: "jog" (8 points: per joint its two reference angles of servos.yaml, angle_a then angle_b;
    up/down or +/- move the servo by the step, left/right choose 1/10/50 µs, enter records), "pose" (the
    recorded calibration is stored on the chip and the robot moves to the standing keyframe: y writes
    servos.yaml, n restores the chip's calibration and starts over), "done", "quit" (q anywhere before
    "done": nothing written, the chip's calibration as before). A recorded calibration the firmware or
    the loader refuses is reported (`message`) and that joint is recorded again.
    """

    def __init__(self, start: ServoCalibration, geometry: Geometry, device, servos_path: str | os.PathLike,
                 template: str = TEMPLATE):
        self.start, self.geometry, self.device = start, geometry, device
        self.servos_path = Path(servos_path)
        self.template = template
        self.pulse_a = [_int(v) for v in start.pulse_a]
        self.pulse_b = [_int(v) for v in start.pulse_b]
        self.step = 1                     # index into STEPS
        self.phase = "jog"
        self.point = _Point(0, "a")
        self.pulse = self.pulse_a[0]
        self.result: ServoCalibration | None = None
        self.message = ""
        self._send()

    # --- state
    @property
    def points(self) -> list:
        return [_Point(j, w) for j in range(len(self.start.joint_names)) for w in ("a", "b")]

    def _angle(self, p: _Point) -> float:
        return float((self.start.angle_a if p.which == "a" else self.start.angle_b)[p.joint])

    def _send(self) -> None:
        self.device.jog(self.point.joint, self.pulse)

    def _goto(self, p: _Point) -> None:
        self.point = p
        self.pulse = (self.pulse_a if p.which == "a" else self.pulse_b)[p.joint]
        self._send()

    def keepalive(self) -> None:
        """Call every KEEPALIVE_S while waiting for a key: the chip stays in calibration mode."""
        if self.phase == "jog":
            self._send()

    # --- keys
    def key(self, k: str) -> None:
        if self.phase in ("done", "quit"):
            return
        if k == "q":
            self._quit()
        elif self.phase == "jog":
            self._jog_key(k)
        elif self.phase == "pose":
            if k in ("y", "enter"):
                self._accept()
            elif k == "n":
                self.device.restore()
                self.message = "pose refused: the chip's calibration is as before; record again"
                self.phase = "jog"
                self._goto(self.points[0])

    def _jog_key(self, k: str) -> None:
        step = STEPS[self.step]
        if k in ("up", "+"):
            self.pulse = min(P.CAL_PULSE_HIGH, self.pulse + step)
        elif k in ("down", "-"):
            self.pulse = max(P.CAL_PULSE_LOW, self.pulse - step)
        elif k == "right":
            self.step = min(len(STEPS) - 1, self.step + 1)
            return
        elif k == "left":
            self.step = max(0, self.step - 1)
            return
        elif k == "enter":
            self._record()
            return
        else:
            return
        self.message = ""
        self._send()

    def _record(self) -> None:
        p = self.point
        (self.pulse_a if p.which == "a" else self.pulse_b)[p.joint] = self.pulse
        pts = self.points
        i = next(n for n, q in enumerate(pts) if (q.joint, q.which) == (p.joint, p.which))
        if i + 1 < len(pts):
            self.message = ""
            self._goto(pts[i + 1])
            return
        cal = calibration_from_points(self.start, self.geometry, self.pulse_a, self.pulse_b)
        bad = firmware_problems(cal, self.geometry)
        if bad:
            j = next(n for n, name in enumerate(cal.joint_names) if any(b.startswith(name + ":") for b in bad))
            self.message = "not taken: " + "; ".join(bad) + f"; record {cal.joint_names[j]} again"
            self._goto(_Point(j, "a"))
            return
        self.device.leave()
        self.device.store(cal)
        try:
            self.pose_pulses = self.device.pose(cal)
        except ValueError as e:   # GaitError / UnreachableError: the standing keyframe out of reach
            self.device.restore()
            self.message = f"not taken: the standing keyframe with this calibration: {e}; record again"
            self._goto(self.points[0])
            return
        self.result = cal
        self.phase = "pose"
        self.message = ""

    def _accept(self) -> None:
        try:
            write_servos(self.servos_path, self.result, self.geometry)
        except CalibrationError as e:
            self.message = str(e)
            return
        self.phase = "done"
        self.message = f"wrote {self.servos_path}; the chip keeps this calibration in its EEPROM"

    def _quit(self) -> None:
        try:
            if self.phase == "jog":
                self.device.leave()
            self.device.restore()
        finally:
            self.phase = "quit"
            self.message = f"quit: {self.servos_path} not written, the chip's calibration as before"

    # --- what to show
    def prompt(self) -> str:
        if self.phase == "jog":
            p = self.point
            name = self.start.joint_names[p.joint]
            n = 2 * p.joint + (p.which == "b") + 1
            return (f"[{n}/{2 * len(self.start.joint_names)}] {name}: set the joint to "
                    f"{math.degrees(self._angle(p)):+.1f} deg on the angle template ({self.template}); "
                    f"pulse {self.pulse} us, step {STEPS[self.step]} us  "
                    f"(up/+ down/- jog, left/right step, enter record, q quit)")
        if self.phase == "pose":
            return (f"standing keyframe at {' '.join(str(int(v)) for v in self.pose_pulses)} us with the new "
                    f"calibration: does the robot stand straight? y = write {self.servos_path}, n = record again, "
                    f"q = quit")
        return self.message

