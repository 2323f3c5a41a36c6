"""Walking episodes of the twin: play a gait's timing profile, measure the walk.

    from watschel_sim.walk import sweep_servo, walk
    from watschel_sim.report import write_report
    result = walk("waddle", profile="speed_400", foot="tpu_mat", duration=5.0,  # the paper's 5 s episode
                  servo=sweep_servo(400))                                      # a 400 deg/s servo
    result.metrics["distance_m"], result.metrics["fell"]
    write_report(result, "out/walk")    # gcom.csv, summary.json, fig14/15/16 PNGs, walk.mp4

An episode plays the gait's start keyframes, then repeats its cycle (paper, II-E: "the walking gait
can be repeated"); with `cycles` it also plays the end keyframes and `settle` seconds after them.
Episodes last at most MAX_EPISODE_S, checked before anything is built. A sequence longer than
`sequence.max_keyframes` (config/watschel.yaml) is played as consecutive chunks, each starting
exactly at the previous chunk's last keyframe, so the servo targets are the same as for one long
KeyframeSequence. Deterministic: fixed 1 ms timestep, no randomness.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from watschel_core.config import load_servos
from watschel_core.names import LEG_NAMES
from watschel_core.numbers import number
from watschel_core.sequence import KeyframeSequence
from watschel_keyframes.gait import DEFAULT_GAIT, Gait, gait_path, load_gait

from .evaluate import compare_with_lip, gcom_at
from .model import ServoModel, load_servo, load_twin_config
from .twin import Run, Twin

EPISODE_S = 5.0            # s, the paper's episode (III-B: 8.5 s to 13.5 s of its run)
MAX_EPISODE_S = 600.0      # s, the longest episode: its 1 ms recording takes about 0.4 MB per second
PAPER_DISTANCE_M = 0.035   # m travelled by the paper's twin in that episode (0.35 units / 100)
PAPER_SPEED_M_S = 0.007    # m/s, the paper's walking speed (0.7 cm/s)
FACTORS = ("friction", "mass", "servo_speed")
PAPER_WINDOW_S = (8.5, 13.5)  # s of the paper's run whose distance it reports (III-B)
MIN_TRAVEL_RAD = 1e-3      # rad, a segment commanding less joint travel than this has no keyframe reach
MAX_LATENCY_FRAMES = 50    # frames (1 s): a perturbation's latency bound; twin.yaml's plausible range is tighter


@dataclass(frozen=True)
class Perturbation:
    """Scale factors applied to one twin (tuning robustness, II-E.1 sim-to-real gap)."""

    friction: float = 1.0     # foot sliding friction
    mass: float = 1.0         # every body's mass and inertia
    servo_speed: float = 1.0  # the servo's speed limit (50 deg/s nominal, or the twin's servo)
    latency_frames: int | None = None  # servo latency in 20 ms frames, replacing the servo's (None: keep it)

    def __post_init__(self):
        for k in FACTORS:
            number(getattr(self, k), f"perturbation '{k}'", low=0, low_open=True)
        if self.latency_frames is not None:
            object.__setattr__(self, "latency_frames", int(number(self.latency_frames, "perturbation 'latency_frames'",
                                                                  low=0, high=MAX_LATENCY_FRAMES, integer=True)))

    @property
    def label(self) -> str:
        parts = [f"{k} x{getattr(self, k):g}" for k in FACTORS if getattr(self, k) != 1.0]
        if self.latency_frames is not None:
            parts.append(f"latency {self.latency_frames} frames")
        return ", ".join(parts) or "nominal"


def perturbed_twin(foot: str | None = None, perturbation: Perturbation | None = None, targets: str = "frames",
                   servo: ServoModel | None = None) -> Twin:
    """A fresh Twin of `foot` (servo targets from the firmware's frames, or "continuous"; `servo`, default
    load_servo()) with the perturbation applied to its compiled model."""
    twin = Twin(foot, targets=targets, servo=servo)
    p = perturbation or Perturbation()
    m = twin.model
    if p.friction != 1.0:
        feet = [g for g in range(m.ngeom) if m.geom_priority[g] > 0 and m.geom_contype[g] > 0]  # the soles
        if not feet:
            raise RuntimeError("no foot collision geoms found (priority > 0)")
        for g in feet:
            m.geom_friction[g, 0] *= p.friction
    if p.mass != 1.0:
        m.body_mass[:] *= p.mass
        m.body_inertia[:] *= p.mass
    if p.servo_speed != 1.0:
        twin.max_step *= p.servo_speed
    if p.latency_frames is not None and p.latency_frames != twin.servo.latency_frames:
        twin.servo = twin.servo.replace(latency_frames=p.latency_frames)
    if p.mass != 1.0:
        twin.reset()  # re-stand with the new masses
    return twin


# ---------------------------------------------------------------------- sequences
@dataclass(frozen=True)
class EpisodePlan:
    """What one episode plays: keyframe names in order, the time each is reached (s), its length (s)."""

    names: list
    key_times: np.ndarray
    seconds: float


def plan_episode(gait: Gait, profile: str, cycles: int | None = None, duration: float | None = None,
                 settle: float = 0.0) -> EpisodePlan:
    """The episode of `gait`: `duration` s of start + repeated cycles (one spare cycle past the window,
    no end keyframes), else start, `cycles` cycles (default: the file's) and end, then `settle` s.

    The length is checked against MAX_EPISODE_S before any list is built (ValueError naming it).
    """
    gait.durations(profile)
    settle = number(settle, "settle", low=0, high=MAX_EPISODE_S)
    if duration is not None:
        duration = number(duration, "duration", low=0, low_open=True, high=MAX_EPISODE_S)
        n = gait.cycles_for(duration, profile) if cycles is None else cycles
        names = gait.order(n + 1, end=False)
        return EpisodePlan(names, gait.times(profile, names=names), duration)
    n = gait.cycles if cycles is None else cycles
    gait.count(n)  # GaitError unless an integer >= 0
    base, c = gait.duration(profile, 0) + settle, gait.cycle_duration(profile)
    room = (MAX_EPISODE_S - base) / c if c > 0 else (math.inf if base <= MAX_EPISODE_S else -1.0)
    if base > MAX_EPISODE_S or n > room:  # an int against a float: exact, even for 10**400 cycles
        bound = f"cycles must be <= {math.floor(room)}" if room >= 0 else "its start and end alone are longer"
        count = str(n) if n < 10**15 else f"about 1e{len(str(n)) - 1}"
        raise ValueError(f"{gait.source or gait.name}: {count} cycles of profile '{profile}' (settle {settle:g} s) play "
                         f"{gait.duration(profile, n) + settle:.6g} s, more than the {MAX_EPISODE_S:g} s an episode "
                         f"may last: {bound}")
    names = gait.order(n)
    key_times = gait.times(profile, names=names)
    return EpisodePlan(names, key_times, float(key_times[-1]) + settle)


def chunked_sequences(gait: Gait, profile: str, names: list[str], poses: dict,
                      max_keyframes: int) -> list[KeyframeSequence]:
    """Split the keyframes `names` into KeyframeSequences of at most max_keyframes each."""
    gait.durations(profile)
    number(max_keyframes, "max_keyframes", low=1, integer=True)
    out = []
    for i in range(0, len(names), max_keyframes):
        part = names[i:i + max_keyframes]
        out.append(KeyframeSequence(gait.times(profile, names=part), np.array([poses[n] for n in part]), names=part))
    return out


# ---------------------------------------------------------------------- episodes
@dataclass
class WalkResult:
    run: Run
    gait: Gait | None        # None: a sequence of no known gait (twin_node), reported without cycles
    profile: str
    foot: str
    names: list              # keyframe names in playback order
    key_times: np.ndarray    # (K,) s, time each keyframe is reached (run.time axis)
    cycle_starts: np.ndarray  # (C+1,) s, start of every cycle and end of the last one
    standing_com_z: float    # m, CoM height standing (settled) before the walk
    perturbation: Perturbation = field(default_factory=Perturbation)
    key_angles: np.ndarray | None = None  # (K, 4) rad, the commanded keyframe joint angles (names order)
    metrics: dict = field(default_factory=dict)
    comparison: dict = field(default_factory=dict)
    reference: object = None  # evaluate.LipReference once compared


def gait_sequences(twin: Twin, gait: Gait, profile: str = "sim", cycles: int | None = None,
                   duration: float | None = None, settle: float = 0.0, poses: dict | None = None):
    """What play_gait plays on `twin`: (the KeyframeSequences, in chunks of the firmware's capacity, EpisodePlan)."""
    plan = plan_episode(gait, profile, cycles, duration, settle)
    poses = poses or gait.joint_poses(twin.geometry)
    return chunked_sequences(gait, profile, plan.names, poses, twin.geometry.max_keyframes), plan


def play_gait(twin: Twin, gait: Gait, profile: str = "sim", cycles: int | None = None,
              duration: float | None = None, settle: float = 0.0, poses: dict | None = None,
              stop_on_fall: bool = True, chunk: float = 0.25):
    """Play one episode (plan_episode) on `twin` (reset to standing first). Returns (Run, names, key_times)."""
    seqs, plan = gait_sequences(twin, gait, profile, cycles, duration, settle, poses)
    return play_chunks(twin, seqs, plan.seconds, stop_on_fall, chunk), plan.names, plan.key_times


def episode_chunks(twin: Twin, seqs: list[KeyframeSequence], seconds: float, chunk: float = 0.25):
    """The schedule of play_chunks: resets `twin`, starts each sequence on it when due (Twin.start) and yields
    (offset s, steps) for every chunk; the caller advances the twin by that many steps before the next one
    (the twin's clock decides where the next sequence starts). Run.time of a chunk + offset = episode time.
    """
    dt = twin.model.opt.timestep
    n_total = int(round(seconds / dt))
    twin.reset()
    prev = twin.standing.copy()
    done, t_begin = 0, twin.time
    for c, seq in enumerate(seqs):
        last = c == len(seqs) - 1
        lead = int(round((twin.next_frame() - twin.time) / dt))
        n_seq = n_total - done if last else min(lead + int(round(seq.duration / dt)), n_total - done)
        if n_seq <= 0:
            return
        twin.start(seq, start=prev)
        offset = twin.time - t_begin
        k = 0
        while k < n_seq:
            n = min(int(round(chunk / dt)), n_seq - k)
            yield offset, n
            k += n
        done += k
        prev = seq.positions[-1].copy()


def play_chunks(twin: Twin, seqs: list[KeyframeSequence], seconds: float, stop_on_fall: bool = True,
                chunk: float = 0.25) -> Run:
    """Play consecutive sequences for `seconds` in all, each from the previous one's last keyframe.

    With the firmware's frames each sequence is a new PLAY: it starts at the next servo frame
    (Twin.next_frame, up to one frame later) and runs until its last keyframe from there.
    watschel_sim.batch plays the same schedule (episode_chunks) for many episodes at once.
    """
    dt = twin.model.opt.timestep
    runs = []
    for offset, n in episode_chunks(twin, seqs, seconds, chunk):
        r = twin.advance(n * dt)
        r.time = r.time + offset
        runs.append(r)
        if r.blew_up or (r.fell and stop_on_fall):
            break
    return Run.concat(runs)


def walk(gait=DEFAULT_GAIT, profile: str | None = None, foot: str | None = None, cycles: int | None = None,
         duration: float | None = None, settle: float = 0.5, twin: Twin | None = None,
         perturbation: Perturbation | None = None, compare: bool = True, servo: ServoModel | None = None,
         targets: str = "frames", gyro_adapt: bool = False) -> WalkResult:
    """One walking episode and its metrics (and, with compare, the LIP reference and comparison).

    profile: None picks as `watschel-sim walk` does (episodes.pick_profile): the gait's speed_<S> profile for
    the twin's servo speed S, or the nearest tuned one; sim for a gait without speed_<S> profiles.
    servo: the servo model of the twin built here (default load_servo(); ignored with `twin`).
    targets: where that twin's servo targets come from (Twin's `targets`: "firmware" runs the chip).
    gyro_adapt: the firmware plays with its gyro-adaptive clock (docs/adapt.md; needs targets="firmware"
    or a firmware twin), hand-over "edge" (the chip at the physics' time); metrics then hold the clock's
    correction (STATUS) as `clock_correction_ms`.
    """
    g = gait if isinstance(gait, Gait) else load_gait(gait_path(gait))
    if profile is None:   # picked for the servo before any perturbation
        from .episodes import pick_profile  # episodes imports this module

        nominal = twin.servo if twin is not None else servo or load_servo()
        profile = pick_profile(g, None, None, twin_speed_deg_s=math.degrees(nominal.speed))[0]
    g.durations(profile)
    plan_episode(g, profile, cycles, duration, settle if duration is None else 0.0)  # bad input fails before a twin
    if twin is None:
        twin = perturbed_twin(foot, perturbation, targets=targets, servo=servo)
    if gyro_adapt:
        if twin.firmware is None:
            raise ValueError("gyro_adapt needs the firmware in the loop (targets='firmware')")
        twin.firmware.handover = "edge"   # the IMU read when it is sampled (a "frame" lead reads it 20 ms late)
        twin.gyro_adapt = True
    poses = g.joint_poses(twin.geometry)
    run, names, key_times = play_gait(twin, g, profile, cycles=cycles, duration=duration,
                                      settle=settle if duration is None else 0.0, poses=poses)
    correction = None
    if twin.firmware is not None and twin.gyro_adapt:
        twin.firmware.ask()
        twin.advance(0.05)   # STATUS's reply (after the recorded run)
        correction = int(twin.firmware.last_status.correction_ms)
    z0 = standing_height(run, float(key_times[0]))
    result = WalkResult(run=run, gait=g, profile=profile, foot=twin.foot, names=names, key_times=key_times,
                        cycle_starts=cycle_start_times(g, profile, names), standing_com_z=z0,
                        perturbation=perturbation or Perturbation(), key_angles=np.array([poses[n] for n in names]))
    result.metrics = walk_metrics(result)
    result.metrics["gyro_adapt"] = bool(twin.gyro_adapt)
    if correction is not None:
        result.metrics["clock_correction_ms"] = correction
    if compare:
        compare_with_lip(result)
    return result


def standing_height(run: Run, t_first: float) -> float:
    """CoM height (m) at the end of the first segment (stand_up: the twin stands still, settled on its feet)."""
    k = int(np.searchsorted(run.time, t_first - 1e-9))
    return float(run.com_z[min(max(k, 0), len(run.com_z) - 1)])


def cycle_start_times(gait: Gait, profile: str, names: list[str]) -> np.ndarray:
    """Start times of each played cycle, plus the end of the last full one."""
    t = np.concatenate([[0.0], gait.times(profile, names=names)])  # t[i] = start of segment i
    first = gait.cycle[0]
    n_start = len(gait.start)
    starts = [t[i] for i in range(n_start, len(names), len(gait.cycle))
              if names[i] == first and i + len(gait.cycle) <= len(names)
              and names[i:i + len(gait.cycle)] == list(gait.cycle)]
    if starts:
        starts.append(starts[-1] + gait.cycle_duration(profile))
    return np.array(starts)


def _at(run: Run, t: float) -> int:
    """Index of the recorded step at time t (clipped to the run)."""
    return min(max(int(np.searchsorted(run.time, t - 1e-9)), 0), len(run.time) - 1)


def keyframe_reach(result: WalkResult) -> dict:
    """Per commanded segment, the fraction of its commanded joint travel the joints reached.

    Segment k commands the joints from keyframe k-1's angles a (segment 0: the recorded start) to
    keyframe k's angles b by its end time t_k. Its reach is the projection of the recorded joint
    angles q at t_k + the servo's latency onto the commanded travel: (q - a) . (b - a) / |b - a|^2
    (1: arrived, 0: still at a, > 1: past b). Segments commanding less than MIN_TRAVEL_RAD, or ending
    after the run, are left out.
    """
    run, q_key = result.run, result.key_angles
    if q_key is None or not len(run.time):
        return {"segments": [], "min": None}
    delay = _delay(run)
    segments = []
    for k, (name, t) in enumerate(zip(result.names, result.key_times)):
        a = run.joints[0] if k == 0 else q_key[k - 1]
        travel = q_key[k] - a
        if float(np.linalg.norm(travel)) < MIN_TRAVEL_RAD or t + delay > run.duration + 1e-9:
            continue
        q = run.joints[_at(run, t + delay)]
        segments.append({"segment": k, "keyframe": name, "t_end_s": float(t),
                         "commanded_rad": float(np.linalg.norm(travel)),
                         "reach": float((q - a) @ travel / (travel @ travel))})
    return {"segments": segments, "min": min((x["reach"] for x in segments), default=None),
            "measured_at": "end of segment + servo latency"}


def lean_steps(gait: Gait, names: list[str], key_times: np.ndarray, delay: float = 0.0) -> list[dict]:
    """The steps of a played keyframe list: each maximal run of consecutive segments moving into keyframes
    whose commanded alpha has one sign (alpha > 0 leans right, over the right foot: the left foot is the
    swing foot; alpha < 0 the right one). A step's window runs from the start of its first segment to the
    end of its last one, both shifted by `delay` (the servo latency); segments into alpha = 0 end a step."""
    t = np.concatenate([[0.0], np.asarray(key_times, float)])   # t[i]: start of segment i (into names[i])
    steps, cur = [], None
    for i, n in enumerate(names):
        a = float(gait.keyframes[n][1])
        sign = (a > 0) - (a < 0)
        if cur is not None and sign == cur["sign"]:
            cur["t1_s"], cur["keyframes"] = float(t[i + 1]) + delay, cur["keyframes"] + [n]
            continue
        if cur is not None:
            steps.append(cur)
        cur = None if sign == 0 else {"sign": sign, "foot": LEG_NAMES[1] if sign > 0 else LEG_NAMES[0],
                                      "t0_s": float(t[i]) + delay, "t1_s": float(t[i + 1]) + delay, "keyframes": [n]}
    if cur is not None:
        steps.append(cur)
    for k, st in enumerate(steps):
        st["step"] = k
        st["lean"] = "right" if st.pop("sign") > 0 else "left"
    return steps


def _delay(run: Run) -> float:
    """s the servo acts late (its latency in servo frames)."""
    return run.servo.latency_frames * load_servos().frame_period if run.servo is not None else 0.0


def foot_clearance(result: WalkResult) -> dict:
    """Per step (lean_steps: each single-support interval of the commanded lean, both feet alternately) the
    largest clearance of its swing foot's sole, the sole's lowest point above the floor (Run.clearance, m),
    over the step's window; and the minimum over steps. Steps ending after the run are left out."""
    run = result.run
    if run.clearance is None or result.gait is None:
        return {"steps": [], "min_m": None}
    steps = []
    for st in lean_steps(result.gait, result.names, result.key_times, _delay(run)):
        if st["t1_s"] > run.duration + 1e-9:
            continue
        j = LEG_NAMES.index(st["foot"])
        window = slice(_at(run, st["t0_s"]), _at(run, st["t1_s"]) + 1)
        steps.append(dict(st, max_m=float(run.clearance[window, j].max())))
    return {"steps": steps, "min_m": min((x["max_m"] for x in steps), default=None),
            "episode_max_m": [float(v) for v in run.clearance.max(axis=0)],
            "step": "one per commanded lean: the swing foot (the one not leaned over), from the lean's first segment "
                    "to its last segment's end, + servo latency"}


def window_distance(run: Run, window=PAPER_WINDOW_S) -> dict:
    """gCoM x travelled over the paper's steady window (s of the run), or null with the reason."""
    t0, t1 = window
    out = {"window_s": list(window), "distance_m": None, "reason": None}
    if run.fell and run.fall_time is not None and run.fall_time < t1:
        out["reason"] = f"the twin fell at {run.fall_time:.2f} s, before the window's end"
    elif run.duration < t1 - 1e-9:
        out["reason"] = f"the run lasts {run.duration:.2f} s, shorter than the window's end {t1:g} s"
    else:
        out["distance_m"] = float(gcom_at(run, t1)[0] - gcom_at(run, t0)[0])
    return out


def walk_metrics(result: WalkResult) -> dict:
    run, g = result.run, result.gait
    if not len(run.time):
        raise ValueError("empty run")
    duration = run.duration
    distance = float(run.gcom[-1, 0] - run.gcom[0, 0])
    cs = result.cycle_starts[result.cycle_starts <= duration + 1e-9]
    steps = [float(gcom_at(run, b)[0] - gcom_at(run, a)[0]) for a, b in zip(cs[:-1], cs[1:])]
    both = run.contacts.all(axis=1)
    return {
        "gait": g.name if g else "received", "gait_file": g.source if g else "", "profile": result.profile,
        "foot": result.foot, "perturbation": result.perturbation.label, "target_source": run.target_source,
        "distance_m": distance, "duration_s": duration,
        "speed_m_s": distance / duration if duration > 0 else 0.0,
        "fell": bool(run.fell), "fall_time_s": run.fall_time, "blew_up": bool(run.blew_up), "message": run.message,
        "real_time_factor": run.real_time_factor if math.isfinite(run.real_time_factor) else None,
        "cycles_played": len(steps), "cycle_duration_s": g.cycle_duration(result.profile) if g else None,
        "step_lengths_m": steps,
        "y_drift_m": float(run.gcom[-1, 1] - run.gcom[0, 1]),
        "max_tilt_rad": float(run.tilt.max()),
        "single_support_fraction": float(np.mean(run.contacts.any(axis=1) & ~both)),
        "double_support_fraction": float(np.mean(both)),
        "distance_from_standing_m": distance, "distance_window": window_distance(run),
        "keyframe_reach": keyframe_reach(result), "foot_clearance_m": foot_clearance(result),
        "servo": dict(run.servo.as_dict(), target_source=run.target_source) if run.servo is not None else None,
        "paper_distance_m": PAPER_DISTANCE_M, "paper_speed_m_s": PAPER_SPEED_M_S,
    }


def headline(s: dict) -> str:
    """One paragraph of the numbers that matter (from a report's summary), for the terminal."""
    c = s.get("lip_comparison") or {}
    lines = [f"foot {s['foot']}, gait '{s['gait']}' profile '{s['profile']}': "
             f"{s['distance_m'] * 100:.2f} cm in {s['duration_s']:.2f} s = {s['speed_m_s'] * 100:.2f} cm/s "
             f"(paper's twin: {PAPER_DISTANCE_M * 100:.1f} cm in 5 s, {PAPER_SPEED_M_S * 100:.1f} cm/s), "
             f"fell: {'yes' if s['fell'] else 'no'}"]
    reach, lift = (s.get("keyframe_reach") or {}).get("min"), (s.get("foot_clearance_m") or {}).get("min_m")
    servo = s.get("servo") or {}
    lines.append(f"keyframe reach min {'-' if reach is None else f'{reach * 100:.0f} %'}, "
                 f"foot clearance min {'-' if lift is None else f'{lift * 1000:.2f} mm'}, "
                 f"single support {s['single_support_fraction'] * 100:.0f} % of the time"
                 + (f"; servo {servo['speed_deg_s']:.0f} deg/s, latency {servo['latency_frames']} frames, "
                    f"targets {servo['target_source']}" if servo else ""))
    if c:
        lines.append(f"y amplitude twin {c['y_amplitude_twin_m'] * 1000:.1f} mm vs LIP {c['y_amplitude_lip_m'] * 1000:.1f} mm, "
                     f"period twin {c['y_period_twin_s']:.3f} s vs LIP {c['y_period_lip_s']:.3f} s, "
                     f"x deviation RMS {c['x_deviation_rms_m'] * 1000:.1f} mm (max {c['x_deviation_max_m'] * 1000:.1f} mm), "
                     f"z variation {c['z_variation_twin_m'] * 1000:.1f} mm peak-to-peak (LIP: 0)")
    return "\n".join(lines)


# ---------------------------------------------------------------------- servo-speed sweep
SWEEP_SPEEDS_DEG_S = (50.0, 100.0, 200.0, 400.0, 600.0)   # issue 11's nominal servo speeds
SWEEP_COLUMNS = ("profile", "foot", "servo_speed_deg_s", "distance_m", "keyframe_reach_min", "foot_clearance_min_m",
                 "single_support_fraction", "fell", "fall_time_s")


def sweep_servo(deg_s: float, name: str = "servo speed") -> ServoModel:
    """load_servo() with its speed set to deg_s, checked against twin.yaml's plausible range (`name` in errors)."""
    servo = load_servo()
    return load_twin_config().servo_ranges.pick(servo, {"speed": name}, speed=math.radians(deg_s))


def sweep_episode(job) -> dict:
    """One row of the sweep: job = (gait, profile, servo speed deg/s, foot, duration s); a pool worker."""
    gait, profile, deg_s, foot, duration = job
    m = walk(gait, profile, foot=foot, duration=duration, compare=False, servo=sweep_servo(deg_s)).metrics
    return {"profile": profile, "foot": m["foot"], "servo_speed_deg_s": float(deg_s), "distance_m": m["distance_m"],
            "keyframe_reach_min": m["keyframe_reach"]["min"], "foot_clearance_min_m": m["foot_clearance_m"]["min_m"],
            "single_support_fraction": m["single_support_fraction"], "fell": m["fell"],
            "fall_time_s": m["fall_time_s"]}
