"""Servo identification: fit the twin's servo model to a recorded step response (docs/sim.md, issue 11).

A maker films a loaded servo horn while the firmware plays a staircase of pulses (`staircase()`),
tracks the horn angle and writes a CSV, one row per video frame:

    time_s,pulse_us,angle_deg          (or angle_rad: the column's name says the unit)
    0.0000,1350,12.4

time_s: s since the PLAY's first servo frame (latency is fitted only if this clock is the
firmware's); pulse_us: the pulse commanded at that time (integer µs, FramePlayback of the uploaded
sequence); angle: the horn angle as measured (any zero, either sign). The fit simulates the same
servo model the twin runs (watschel_sim.model.ServoModel and servo_setpoints, a MuJoCo hinge with
the twin's armature and gearbox damping plus the load, no gravity: the horn turns horizontally) and
least-squares its speed, gain and damping, together with the horn's angle = offset + slope * pulse,
for every latency in the plausible range; the deadband is then the value that explains which small
pulse changes moved the horn. Torque is not identifiable from a horn that nothing resists and is left
nominal.

    python -m watschel_sim.identify STEP.csv [--load-inertia KG_M2] [--out FILE] [--dry-run] [--json]

writes config/servo_identified.yaml (IDENTIFIED_FILE), which the twin then loads (model.load_servo).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout
from scipy.optimize import least_squares

from watschel_core.cli import Parser
from watschel_core.config import ConfigError, ServoCalibration, config_dir, load_geometry, load_servos
from watschel_core.numbers import number
from watschel_core.sequence import KeyframeSequence

from .model import (
    IDENTIFIED_FILE,
    INTEGRATORS,
    ServoModel,
    TwinConfig,
    apply_servo,
    load_twin_config,
    nominal_servo,
    read_identified,
    servo_setpoints,
)

TIME, PULSE = "time_s", "pulse_us"
ANGLES = {"angle_deg": math.pi / 180.0, "angle_rad": 1.0}   # column name -> rad per unit
MIN_ROWS = 20
HORN = "horn"
FITTED = ("speed", "kp", "kv")          # least squares; latency_frames and deadband by search
BOUNDS = {"speed": (0.1, 50.0), "kp": (0.1, 100.0), "kv": (1e-4, 1.0)}   # physical, wider than the ranges


# ----------------------------------------------------------------------------- the recording
@dataclass(frozen=True)
class StepResponse:
    """A recorded response: times (s, increasing), commanded pulses (µs), measured horn angles (rad)."""

    time: np.ndarray
    pulse: np.ndarray
    angle: np.ndarray
    source: str = ""


def _cell(path, line: int, column: str, raw: str) -> float:
    try:
        v = float(raw)
    except ValueError:
        raise ValueError(f"{path}: line {line}, column '{column}': '{raw}' is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{path}: line {line}, column '{column}': '{raw}' is not a finite number")
    return v


def _columns(path, header: list) -> tuple:
    names = [h.strip() for h in header]
    angle = [n for n in names if n in ANGLES]
    missing = [n for n in (TIME, PULSE) if n not in names]
    if missing or len(angle) != 1:
        raise ValueError(f"{path}: line 1: the header must name '{TIME}', '{PULSE}' and one of {sorted(ANGLES)}; "
                         f"got {names}")
    return names, names.index(TIME), names.index(PULSE), names.index(angle[0]), angle[0]


def read_step_response(path: str | os.PathLike) -> StepResponse:
    """Read a step-response CSV; ValueError naming the line and column of the first bad cell."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()   # spreadsheet exports may start with a BOM
    except OSError as e:
        raise ValueError(f"{path}: cannot read: {e.strerror or e}") from None
    rows = [(k + 1, r) for k, r in enumerate(csv.reader(lines)) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise ValueError(f"{path}: empty file")
    names, it, ip, ia, angle = _columns(path, rows[0][1])
    t, p, a = [], [], []
    for line, r in rows[1:]:
        if len(r) != len(names):
            raise ValueError(f"{path}: line {line}: {len(r)} columns, the header has {len(names)}")
        t.append(_cell(path, line, TIME, r[it]))
        p.append(_cell(path, line, PULSE, r[ip]))
        a.append(_cell(path, line, angle, r[ia]) * ANGLES[angle])
        if p[-1] != round(p[-1]) or p[-1] <= 0:
            raise ValueError(f"{path}: line {line}, column '{PULSE}': '{r[ip]}' is not a positive whole µs")
        if len(t) > 1 and not t[-1] > t[-2]:
            raise ValueError(f"{path}: line {line}, column '{TIME}': {t[-1]} s does not follow {t[-2]} s "
                             "(times must increase)")
    if len(t) < MIN_ROWS:
        raise ValueError(f"{path}: {len(t)} data rows; a step response needs at least {MIN_ROWS}")
    if len(set(p)) < 2:
        raise ValueError(f"{path}: column '{PULSE}' never changes: no step to fit")
    return StepResponse(np.array(t), np.array(p), np.array(a), str(path))


def write_step_response(path: str | os.PathLike, step: StepResponse, unit: str = "angle_deg") -> Path:
    """Write a step response in the CSV format read_step_response reads (angles in `unit`)."""
    path = Path(path)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([TIME, PULSE, unit])
        for t, p, a in zip(step.time, step.pulse, step.angle):
            w.writerow([f"{t:.6f}", int(p), f"{a / ANGLES[unit]:.6f}"])
    return path


def staircase(joint: int = 0, calibration: ServoCalibration | None = None, big: float = 0.4,
              small=(2, 4, 6, 8, 12), hold: float = 0.6, rest: float = 1.0) -> KeyframeSequence:
    """The recommended command: rest at mid-range, a big step up and back (`big` of the joint's pulse range),
    then small steps of `small` µs up and back, each pulse held `hold` s. Other joints hold mid-range.

    Every keyframe is a whole µs and on the 20 ms frame grid, so the pulses are exactly these steps
    (FramePlayback.from_sequence(seq, cal).sample_pulses(t)[:, joint] is the CSV's pulse column).
    """
    cal = calibration or load_servos()
    number(big, "big (fraction of the pulse range)", low=0, high=0.5, low_open=True)
    lo, hi = cal.pulse_min.astype(float), cal.pulse_max.astype(float)
    mid = np.rint((lo + hi) / 2)
    step = round(big * (hi[joint] - lo[joint]))
    levels = [0, step, 0] + [v for s in small for v in (s, 0)]
    times, pulses, t = [], [], rest
    for k, dp in enumerate(levels):
        p = mid.copy()
        p[joint] += dp
        if k:
            times.append(t)
            pulses.append(pulses[-1])
            t += cal.frame_period   # the step: within one frame
        times.append(t)
        pulses.append(p)
        t += hold if k else rest
    times.append(t)
    pulses.append(pulses[-1])
    return KeyframeSequence(np.round(np.array(times), 3), cal.to_angle(np.array(pulses)))


# ----------------------------------------------------------------------------- the rig
class HornRig:
    """One servo on the bench, simulated: the twin's servo model driving a horn of inertia
    armature (twin.yaml) + load_inertia, with the twin's gearbox damping and timestep, no gravity."""

    def __init__(self, config: TwinConfig | None = None, load_inertia: float = 0.0,
                 frame_period: float | None = None):
        self.config = cfg = config or load_twin_config()
        self.load_inertia = number(load_inertia, "load inertia (kg m^2)", low=0)
        self.frame_period = frame_period or load_servos().frame_period
        spec = mujoco.MjSpec()
        spec.option.timestep = cfg.timestep
        spec.option.integrator = INTEGRATORS[cfg.integrator]
        spec.option.gravity = [0, 0, 0]
        j = max(self.load_inertia, 1e-12)   # about the shaft (z); the other axes carry no dof
        body = spec.worldbody.add_body(name="horn_body", mass=1e-6, inertia=[j, j, j])
        body.add_joint(name=HORN, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], armature=cfg.servo_armature,
                       damping=cfg.servo_damping, actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                       actfrcrange=[-1, 1])
        act = spec.add_actuator(name=f"{HORN}_act", target=HORN, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=cfg.kp, kv=cfg.kv)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-1, 1]
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._nstate = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)

    def simulate(self, servo: ServoModel, time, pulse, offset: float, slope: float, at=None) -> np.ndarray:
        """Horn angles (rad) at times `at` (default `time`) for the commanded pulses (zero-order hold
        of `pulse` at `time`), the horn at rest on the first pulse's angle: angle = offset + slope (p - p0)."""
        time, pulse = np.asarray(time, float), np.asarray(pulse, float)
        at = time if at is None else np.asarray(at, float)
        m, d = self.model, self.data
        dt = m.opt.timestep
        n = int(math.ceil((at[-1] - time[0]) / dt)) + 1
        steps = time[0] + dt * np.arange(n)
        late = steps - servo.latency_frames * self.frame_period
        received = pulse[np.clip(np.searchsorted(time, late + 1e-9, side="right") - 1, 0, None)]

        def to_angle(p):
            return offset + slope * (np.asarray(p, float) - pulse[0])

        ctrl, _, _ = servo_setpoints(received[:, None], servo, dt, to_angle, pulse[:1], [offset])
        apply_servo(m, servo, [HORN])
        mujoco.mj_resetData(m, d)
        d.qpos[0] = offset
        state0 = np.empty(self._nstate)
        mujoco.mj_getState(m, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        states, _ = rollout.rollout(m, d, state0[None], ctrl[None])
        q = np.concatenate([[offset], states[0, :, 1]])     # angle at steps[0] and after every step
        return np.interp(at, np.concatenate([steps[:1], steps + dt]), q)


# ----------------------------------------------------------------------------- the fit
@dataclass
class Identification:
    """The fitted servo, the horn's static map and how well it explains the recording."""

    servo: ServoModel            # fitted values, nominal ones where not identifiable
    identified: tuple            # the parameters the recording determined
    offset: float                # rad: horn angle at the first pulse
    slope: float                 # rad/µs: horn angle per µs (its sign: the horn's direction)
    rms: float                   # rad, residual
    deadband_interval: tuple     # (lo, hi] µs: every deadband in it explains the recording equally
    costs: dict = field(default_factory=dict)   # latency_frames -> RMS (rad) of its best fit
    notes: list = field(default_factory=list)
    source: str = ""

    def as_dict(self) -> dict:
        return {"servo": self.servo.as_dict(), "identified": list(self.identified), "offset_rad": self.offset,
                "slope_rad_per_us": self.slope, "us_per_deg": abs(math.radians(1) / self.slope),
                "rms_rad": self.rms, "rms_deg": math.degrees(self.rms), "deadband_interval_us": list(self.deadband_interval),
                "rms_by_latency_frames": self.costs, "notes": self.notes, "csv": self.source}


def _static_map(step: StepResponse) -> tuple:
    """(offset, slope) from the settled end of every constant-pulse stretch: angle against pulse, a line."""
    change = np.flatnonzero(np.diff(step.pulse)) + 1
    edges = np.concatenate([[0], change, [len(step.pulse)]])
    p, a = [], []
    for s, e in zip(edges[:-1], edges[1:]):
        tail = slice(s + (e - s) * 2 // 3, e)
        p.append(step.pulse[tail])
        a.append(step.angle[tail])
    slope, intercept = np.polyfit(np.concatenate(p) - step.pulse[0], np.concatenate(a), 1)
    return float(intercept), float(slope)


def _fit_continuous(rig: HornRig, step: StepResponse, base: ServoModel, x0: np.ndarray) -> tuple:
    """Least squares over [offset, slope, ln speed, ln kp, ln kv]: (x, rms)."""
    lo = [-np.inf, -np.inf] + [math.log(BOUNDS[k][0]) for k in FITTED]
    hi = [np.inf, np.inf] + [math.log(BOUNDS[k][1]) for k in FITTED]

    def residual(x):
        servo = base.replace(**{k: math.exp(v) for k, v in zip(FITTED, x[2:])})
        return rig.simulate(servo, step.time, step.pulse, x[0], x[1]) - step.angle

    x0 = np.clip(x0, np.array(lo) + 1e-9, np.array(hi) - 1e-9)
    r = least_squares(residual, x0, bounds=(lo, hi), x_scale=np.abs(x0) + [1e-3, 1e-5, 0.1, 0.1, 0.1],
                      diff_step=1e-4, max_nfev=200)
    return r.x, float(np.sqrt(np.mean(r.fun ** 2)))


def _deadband_search(rig: HornRig, step: StepResponse, servo: ServoModel, x: np.ndarray, high: float) -> tuple:
    """The smallest-RMS deadband over the integers 0..high, and the interval (lo, hi] of equal RMS."""
    rms = {}
    for db in range(int(math.floor(high)) + 1):
        sim = rig.simulate(servo.replace(deadband=db), step.time, step.pulse, x[0], x[1])
        rms[db] = float(np.sqrt(np.mean((sim - step.angle) ** 2)))
    best = min(rms, key=rms.get)
    same = [db for db in rms if abs(rms[db] - rms[best]) <= 1e-12 * max(rms[best], 1e-30)]
    return best, (min(same) - 1 if min(same) > 0 else 0, max(same))   # every real value in it acts alike


def _fit_deadband(rig: HornRig, step: StepResponse, servo: ServoModel, x: np.ndarray, nominal: ServoModel,
                  high: float) -> tuple:
    """(servo, x, interval, identified): the deadband searched, the dynamics refitted with it; the
    interval's midpoint where the recording bounds it, else the nominal deadband and a note."""
    best, interval = _deadband_search(rig, step, servo, x, high)
    if best > 0:
        x, _ = _fit_continuous(rig, step, servo.replace(deadband=best), x)
        servo = servo.replace(**{k: math.exp(v) for k, v in zip(FITTED, x[2:])})
    if interval[1] < high:
        return servo.replace(deadband=(interval[0] + interval[1]) / 2), x, interval, None
    note = (f"deadband not identified: every value from {interval[0]:g} to {high:g} us explains the recording "
            f"(record {'larger' if interval[0] > 0 else 'smaller'} small steps); kept {nominal.deadband:g} us")
    return servo.replace(deadband=nominal.deadband), x, interval, note


def identify(step: StepResponse, config: TwinConfig | None = None, load_inertia: float = 0.0,
             latency_frames: int | None = None, deadband: float | None = None,
             base: ServoModel | None = None) -> Identification:
    """Fit speed, kp, kv (least squares) and latency_frames, deadband (search over their plausible
    ranges; fixed where given) to a step response. Torque stays that of `base` (default nominal)."""
    cfg = config or load_twin_config()
    ranges = cfg.servo_ranges
    nominal = base or nominal_servo(cfg, load_geometry())
    base = nominal.replace(deadband=0)
    rig = HornRig(cfg, load_inertia)
    offset, slope = _static_map(step)
    speed0 = _speed_guess(step, slope, ranges["speed"])
    x0 = np.array([offset, slope, math.log(speed0), math.log(base.kp), math.log(base.kv)])
    lat_lo, lat_hi = ranges["latency_frames"]
    lats = [latency_frames] if latency_frames is not None else range(int(lat_lo), int(lat_hi) + 1)
    fits = {L: _fit_continuous(rig, step, base.replace(latency_frames=L), x0) for L in lats}
    latency = min(fits, key=lambda L: fits[L][1])
    x = fits[latency][0]
    servo = base.replace(latency_frames=latency, **{k: math.exp(v) for k, v in zip(FITTED, x[2:])})
    notes = [f"torque not identifiable from a free horn: kept {servo.torque:g} N m"]
    identified = [*FITTED] + (["latency_frames"] if latency_frames is None else [])
    if deadband is None:
        servo, x, interval, note = _fit_deadband(rig, step, servo, x, nominal, ranges["deadband"][1])
        identified += ["deadband"] if note is None else []
        notes += [note] if note else []
    else:
        servo, interval = servo.replace(deadband=deadband), (deadband, deadband)
    rms = float(np.sqrt(np.mean((rig.simulate(servo, step.time, step.pulse, x[0], x[1]) - step.angle) ** 2)))
    return Identification(servo.replace(source=f"identified from {step.source}"), tuple(identified), float(x[0]),
                          float(x[1]), rms, interval, {int(L): f[1] for L, f in fits.items()}, notes, step.source)


def _speed_guess(step: StepResponse, slope: float, bounds: tuple) -> float:
    """The horn's largest speed over 5 samples, as a set-point speed guess, within the plausible range."""
    if len(step.time) < 6:
        return bounds[0]
    v = np.abs(step.angle[5:] - step.angle[:-5]) / (step.time[5:] - step.time[:-5])
    return float(np.clip(v.max(), *bounds))


# ----------------------------------------------------------------------------- where the twin reads it
def write_identified(result: Identification, path: str | os.PathLike | None = None,
                     config: TwinConfig | None = None) -> Path:
    """Write the identified parameters to `path` (default config/servo_identified.yaml), read back and
    range-checked (model.read_identified) before it replaces the file; ConfigError leaves any old file as it was."""
    cfg = config or load_twin_config()
    path = Path(path) if path is not None else config_dir() / IDENTIFIED_FILE
    s = result.servo
    values = {k: (int(getattr(s, k)) if k == "latency_frames" else float(getattr(s, k))) for k in result.identified}
    lines = [f"# Servo parameters identified by watschel_sim.identify from {result.source}.",
             "# The twin uses them instead of config/twin.yaml's nominal values (watschel_sim.model.load_servo);",
             "# delete this file to go back to the nominal servo. Units: rad/s, N m/rad, N m s/rad, us, frames.",
             f"# Fit: RMS {math.degrees(result.rms):.3f} deg; horn {abs(math.radians(1) / result.slope):.2f} us/deg; "
             f"deadband interval ({result.deadband_interval[0]:g}, {result.deadband_interval[1]:g}] us.",
             *(f"# Note: {n}" for n in result.notes), "servo:"]
    lines += [f"  {k}: {v!r}" for k, v in values.items()]
    text = "\n".join(lines) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".servo_identified.", suffix=".yaml", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        if read_identified(tmp, cfg.servo_ranges) != values:
            raise ConfigError(f"{path}: the written values do not read back as {values}")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


# ----------------------------------------------------------------------------- command line
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("csv", help=f"step response: columns {TIME}, {PULSE} and angle_deg or angle_rad")
    p.add_argument("--load-inertia", type=float, default=0.0,
                   help="kg m^2 of the horn and its load about the shaft (added to twin.yaml's armature)")
    p.add_argument("--latency-frames", type=int, default=None, help="fix the latency (frames) instead of fitting it")
    p.add_argument("--deadband", type=float, default=None, help="fix the deadband (us) instead of fitting it")
    p.add_argument("--out", default=None, help=f"where to write (default config/{IDENTIFIED_FILE})")
    p.add_argument("--dry-run", action="store_true", help="fit and print, write nothing")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args) -> int:
    """The `identify` command: ValueError (ConfigError) for bad input, which the caller prints in one line."""
    number(args.load_inertia, "--load-inertia", low=0)
    cfg = load_twin_config()
    names = {"latency_frames": "--latency-frames", "deadband": "--deadband"}
    cfg.servo_ranges.pick(nominal_servo(cfg, load_geometry()), names, latency_frames=args.latency_frames,
                          deadband=args.deadband)
    result = identify(read_step_response(args.csv), cfg, args.load_inertia, args.latency_frames, args.deadband)
    written = None if args.dry_run else write_identified(result, args.out, cfg)
    out = {**result.as_dict(), "written": str(written) if written else None}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        s = result.servo
        print(f"speed {math.degrees(s.speed):.1f} deg/s, kp {s.kp:.3g} N m/rad, kv {s.kv:.3g} N m s/rad, "
              f"latency {s.latency_frames} frames, deadband {s.deadband:g} us; RMS {math.degrees(result.rms):.3f} deg")
        for n in result.notes:
            print(f"note: {n}")
        print(f"written: {written}" if written else "not written (--dry-run)")
    return 0


def main(argv=None, prog: str = "python -m watschel_sim.identify") -> int:
    ap = Parser(prog=prog, description="fit the twin's servo model to a recorded step response")
    add_arguments(ap)
    args = ap.parse_args(argv)
    try:
        return run(args)
    except BrokenPipeError:   # watschel-sim's pipe_safe ends quietly, status 141
        raise
    except (ValueError, OSError) as e:   # ConfigError is a ValueError
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
