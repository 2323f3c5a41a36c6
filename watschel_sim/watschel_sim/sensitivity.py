"""`watschel-sim sensitivity`: does a profile still meet the constraints when one unmeasured thing changes?

    from watschel_sim.sensitivity import default_changes, run_changes
    changes = default_changes(gait, servo)            # servo kp/kv/deadband/torque, the other feet, +-5 ms timing
    rows = run_changes(gait_file, "speed_400", 400, changes)   # one 5 s episode on the nominal twin per change

The robustness set (config/robustness.yaml) varies friction, mass, servo speed and latency; what else the twin
guesses is the servo's position gain kp and damping kv ("no datasheet gives it", config/twin.yaml), its
deadband and torque limit, the contact of the foot on the floor (config/feet.yaml, literature values) and,
on a real robot, how exactly each segment's time is kept. One change at a time from the nominal twin:

- servo: each given value of kp, kv, deadband, torque, checked against twin.yaml's plausible range;
- foot: each other design of config/feet.yaml (another sole and contact);
- timing: each tuned keyframe's segment (watschel_sim.tune.tuned_keys) longer or shorter by each shift, one
  keyframe at a time, never below the constraints' min_segment_frames (a shorter one is left out, said so).

Each change is one episode of `seconds` (5 s, the paper's) with `walk.walk(..., servo=...)` at the nominal
servo speed S, measured as the tuner does (walk.keyframe_reach, walk.foot_clearance) and judged by
config/robustness.yaml's constraints (Constraints.met: reach, clearance in every step, forward without a
fall). The first row is the unchanged nominal twin. Deterministic: the twin's fixed timestep.
"""
from __future__ import annotations

from dataclasses import dataclass

from watschel_keyframes.gait import load_gait

from .episodes import load_robustness, outcome
from .executor import LocalExecutor
from .model import SERVO_UNITS, load_servo, load_twin_config
from .walk import EPISODE_S, sweep_servo, walk

SERVO_FACTORS = {"kp": (2 / 3, 5 / 6, 7 / 6, 4 / 3, 2.0), "kv": (0.6, 1.6)}   # x the twin's nominal
DEADBANDS_US = (5.0, 10.0)   # SG90-class datasheets: 5-10 us dead band
TORQUE_FACTORS = (0.75, 1.25)
SHIFTS_S = (-0.005, 0.005)   # s: a segment 5 ms shorter or longer
MAX_CHANGES = 500            # episodes per call (about 0.2 s of wall time each here)
COLUMNS = ("change", "kind", "distance_m", "fell", "reach_min", "reach_worst_keyframe", "clearance_min_m",
           "clearance_worst_step", "met", "skipped")


@dataclass(frozen=True)
class Change:
    """One change from the nominal twin: servo parameters replaced, another foot, or one segment shifted."""

    label: str
    kind: str                      # "nominal", "servo", "foot", "timing"
    servo: tuple = ()              # ((param, value), ...) for ServoModel.replace
    foot: str | None = None
    shift: tuple = ()              # ((keyframe, seconds added), ...)
    skipped: str = ""              # why it is not played (a segment shorter than the constraints allow)


def servo_changes(servo, kp=(), kv=(), deadband=(), torque=()) -> list[Change]:
    """One Change per value, each checked against twin.yaml's plausible range (ValueError naming it)."""
    ranges = load_twin_config().servo_ranges
    out = []
    for param, values in (("kp", kp), ("kv", kv), ("deadband", deadband), ("torque", torque)):
        for v in values:
            ranges.pick(servo, {param: f"{param}"}, **{param: float(v)})
            out.append(Change(f"servo {param} {float(v):g} {SERVO_UNITS[param]} (nominal {getattr(servo, param):g})",
                              "servo", servo=((param, float(v)),)))
    return out


def timing_changes(gait, profile: str, shifts=SHIFTS_S) -> list[Change]:
    """Each tuned keyframe's segment shifted by each shift (s), one at a time; below min_segment_s: skipped."""
    from .tune import tuned_keys

    c = load_robustness().constraints
    d = gait.durations(profile)
    out = []
    for k in tuned_keys(gait):
        for s in shifts:
            label = f"{k} {s * 1000:+g} ms ({d[k] * 1000:g} ms)"
            new = round(d[k] + s, 6)
            skip = (f"{new * 1000:g} ms is shorter than {c.min_segment_frames} servo frames"
                    if new < c.min_segment_s - 1e-9 else "")
            out.append(Change(label, "timing", shift=((k, float(s)),), skipped=skip))
    return out


def foot_changes(feet, nominal_foot: str) -> list[Change]:
    return [Change(f"foot {f}", "foot", foot=f) for f in feet if f != nominal_foot]


def default_servo_values(servo) -> dict:
    """The default servo values to try: kp x 0.67-2, kv x 0.6 and 1.6, deadband 5 and 10 us, torque x 0.75, 1.25."""
    return {"kp": [round(servo.kp * f, 4) for f in SERVO_FACTORS["kp"]],
            "kv": [round(servo.kv * f, 4) for f in SERVO_FACTORS["kv"]], "deadband": list(DEADBANDS_US),
            "torque": [round(servo.torque * f, 4) for f in TORQUE_FACTORS]}


def default_changes(gait, profile: str, servo=None, feet=None, nominal_foot: str | None = None) -> list[Change]:
    """The default set: default_servo_values, every other foot design, and every tuned segment +-5 ms."""
    servo = servo or load_servo()
    out = servo_changes(servo, **default_servo_values(servo))
    if feet:
        out += foot_changes(feet, nominal_foot)
    return out + timing_changes(gait, profile)


def run_change(job) -> dict:
    """One row: job = (gait file, profile, the nominal servo (ServoModel), Change, seconds, foot, Constraints);
    a worker. The servo and the constraints come with the job: nothing is read from config/ per episode."""
    gait_file, profile, servo, change, seconds, foot, constraints = job
    row = {"change": change.label, "kind": change.kind, "distance_m": None, "fell": None, "reach_min": None,
           "reach_worst_keyframe": None, "clearance_min_m": None, "clearance_worst_step": None, "met": None,
           "skipped": change.skipped}
    if change.skipped:
        return row
    g = load_gait(gait_file)
    d = dict(g.durations(profile))
    for k, s in change.shift:
        d[k] = round(d[k] + s, 6)
    g = g.with_profile("_changed", d)
    if change.servo:
        servo = servo.replace(**dict(change.servo))
    o = outcome(walk(g, "_changed", foot=change.foot or foot, duration=seconds, compare=False, servo=servo))
    row.update({k: o[k] for k in COLUMNS if k in o})
    row["met"] = constraints.met(row)
    return row


def run_changes(gait_file, profile: str, speed: float, changes: list[Change], seconds: float = EPISODE_S,
                foot: str | None = None, executor=None, on_row=None) -> list[dict]:
    """The nominal row, then one row per change (in order). executor: anything with map(fn, jobs, on_result)
    (watschel_sim.executor); None: here, one after the other."""
    if len(changes) + 1 > MAX_CHANGES:
        raise ValueError(f"{len(changes) + 1} episodes: at most {MAX_CHANGES} per call")
    servo, constraints = sweep_servo(speed), load_robustness().constraints
    jobs = [(str(gait_file), profile, servo, c, float(seconds), foot, constraints)
            for c in [Change("none (the nominal twin)", "nominal")] + list(changes)]
    ex = executor if executor is not None else LocalExecutor(1, in_process=True)
    return ex.map(run_change, jobs, on_result=(lambda i, r: on_row(r)) if on_row else None)


def summarize(rows: list[dict]) -> dict:
    """How many played changes keep every constraint, and which do not."""
    played = [r for r in rows[1:] if not r["skipped"]]
    kept = [r["change"] for r in played if r["met"]]
    lost = [r["change"] for r in played if not r["met"]]
    nominal = rows[0]["met"]
    verdict = (f"nominal: {'meets' if nominal else 'does NOT meet'} every constraint; {len(kept)} of {len(played)} "
               f"changes keep every constraint, {len(lost)} do not"
               + (f" ({sum(1 for r in played if r['fell'])} fall)" if any(r["fell"] for r in played) else ""))
    return {"nominal_met": nominal, "played": len(played), "kept": kept, "lost": lost,
            "skipped": [r["change"] for r in rows if r["skipped"]], "verdict": verdict}
