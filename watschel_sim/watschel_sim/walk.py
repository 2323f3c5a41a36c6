"""Walking episodes of the twin: play a gait's timing profile, measure the walk, write the report.

    from watschel_sim.walk import walk, write_report
    result = walk("paper", profile="sim", foot="tpu_mat", duration=5.0)   # the paper's 5 s episode
    result.metrics["distance_m"], result.metrics["fell"]
    write_report(result, "out/walk")    # gcom.csv, summary.json, fig14/15/16 PNGs, walk.mp4

An episode plays the gait's start keyframes, then repeats its cycle (paper, II-E: "the walking gait
can be repeated"); with `cycles` it also plays the end keyframes and `settle` seconds after them.
A sequence longer than `sequence.max_keyframes` (config/watschel.yaml) is played as consecutive
chunks, each starting exactly at the previous chunk's last keyframe, so the servo targets are the
same as for one long KeyframeSequence. Deterministic: fixed 1 ms timestep, no randomness.
"""
from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from watschel_core.sequence import KeyframeSequence
from watschel_keyframes.gait import Gait, gait_path, load_gait

from .twin import Run, Twin

EPISODE_S = 5.0            # s, the paper's episode (III-B: 8.5 s to 13.5 s of its run)
PAPER_DISTANCE_M = 0.035   # m travelled by the paper's twin in that episode (0.35 units / 100)
PAPER_SPEED_M_S = 0.007    # m/s, the paper's walking speed (0.7 cm/s)


@dataclass(frozen=True)
class Perturbation:
    """Scale factors applied to one twin (tuning robustness, II-E.1 sim-to-real gap)."""

    friction: float = 1.0     # foot sliding friction
    mass: float = 1.0         # every body's mass and inertia
    servo_speed: float = 1.0  # the servo's 50 deg/s limit

    def __post_init__(self):
        for k in ("friction", "mass", "servo_speed"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"perturbation '{k}' must be a factor > 0, got {v!r}")

    @property
    def label(self) -> str:
        parts = [f"{k} x{getattr(self, k):g}" for k in ("friction", "mass", "servo_speed") if getattr(self, k) != 1.0]
        return ", ".join(parts) or "nominal"


def perturbed_twin(foot: str | None = None, perturbation: Perturbation | None = None) -> Twin:
    """A fresh Twin of `foot` with the perturbation applied to its compiled model."""
    twin = Twin(foot)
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
    if p.mass != 1.0:
        twin.reset()  # re-stand with the new masses
    return twin


# ---------------------------------------------------------------------- sequences
def cycle_duration(gait: Gait, profile: str) -> float:
    d = gait.profiles[profile]
    return float(sum(d[n] for n in gait.cycle))


def start_duration(gait: Gait, profile: str) -> float:
    d = gait.profiles[profile]
    return float(sum(d[n] for n in gait.start))


def cycles_for(gait: Gait, profile: str, duration: float) -> int:
    """Gait cycles needed so that start + cycles cover `duration` seconds."""
    c = cycle_duration(gait, profile)
    if not c > 0:
        raise ValueError(f"{gait.source}: profile '{profile}' has an empty cycle")
    return max(0, int(math.ceil((duration - start_duration(gait, profile)) / c - 1e-9)))


def keyframe_names(gait: Gait, cycles: int, end: bool = True) -> list[str]:
    names = gait.order(cycles)
    return names if end else names[:len(names) - len(gait.end)]


def chunked_sequences(gait: Gait, profile: str, names: list[str], poses: dict,
                      max_keyframes: int) -> list[KeyframeSequence]:
    """Split the keyframes `names` into KeyframeSequences of at most max_keyframes each."""
    if profile not in gait.profiles:
        raise ValueError(f"{gait.source}: no timing profile '{profile}'; have {sorted(gait.profiles)}")
    if max_keyframes < 1:
        raise ValueError(f"max_keyframes must be >= 1, got {max_keyframes}")
    d = gait.profiles[profile]
    out = []
    for i in range(0, len(names), max_keyframes):
        part = names[i:i + max_keyframes]
        times = np.cumsum([d[n] for n in part])
        out.append(KeyframeSequence(times, np.array([poses[n] for n in part]), names=part))
    return out


# ---------------------------------------------------------------------- episodes
@dataclass
class WalkResult:
    run: Run
    gait: Gait
    profile: str
    foot: str
    names: list              # keyframe names in playback order
    key_times: np.ndarray    # (K,) s, time each keyframe is reached (run.time axis)
    cycle_starts: np.ndarray  # (C+1,) s, start of every cycle and end of the last one
    standing_com_z: float    # m, CoM height standing (settled) before the walk
    perturbation: Perturbation = field(default_factory=Perturbation)
    metrics: dict = field(default_factory=dict)
    comparison: dict = field(default_factory=dict)
    reference: object = None  # evaluate.LipReference once compared


def play_gait(twin: Twin, gait: Gait, profile: str = "sim", cycles: int | None = None,
              duration: float | None = None, settle: float = 0.0, poses: dict | None = None,
              stop_on_fall: bool = True, chunk: float = 0.25):
    """Play one episode on `twin` (reset to standing first). Returns (Run, names, key_times).

    duration: play start + repeated cycles for exactly this many seconds (no end keyframes);
    else `cycles` (default: the gait file's) with the end keyframes and `settle` s after them.
    """
    if duration is not None:
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be > 0 s, got {duration}")
        n_cycles = cycles_for(gait, profile, duration) if cycles is None else cycles
        names = keyframe_names(gait, n_cycles + 1, end=False)  # one spare cycle past the window
        total = duration
    else:
        n_cycles = gait.cycles if cycles is None else cycles
        names = keyframe_names(gait, n_cycles, end=True)
        total = None
    if settle < 0:
        raise ValueError(f"settle must be >= 0 s, got {settle}")
    poses = poses or gait.joint_poses(twin.geometry)
    seqs = chunked_sequences(gait, profile, names, poses, twin.geometry.max_keyframes)
    d = gait.profiles[profile]
    key_times = np.cumsum([d[n] for n in names])
    if total is None:
        total = float(key_times[-1]) + settle
    dt = twin.model.opt.timestep
    n_total = int(round(total / dt))
    twin.reset()
    prev = twin.standing.copy()
    runs, done, t_begin = [], 0, twin.time
    for c, seq in enumerate(seqs):
        last = c == len(seqs) - 1
        n_seq = n_total - done if last else min(int(round(seq.duration / dt)), n_total - done)
        if n_seq <= 0:
            break
        twin.start(seq, start=prev)
        offset = twin.time - t_begin
        k = 0
        while k < n_seq:
            n = min(int(round(chunk / dt)), n_seq - k)
            r = twin.advance(n * dt)
            r.time = r.time + offset
            runs.append(r)
            k += n
            if r.blew_up or (r.fell and stop_on_fall):
                break
        done += k
        prev = seq.positions[-1].copy()
        if runs and (runs[-1].blew_up or (runs[-1].fell and stop_on_fall)):
            break
    return Run.concat(runs), names, key_times


def walk(gait="paper", profile: str = "sim", foot: str | None = None, cycles: int | None = None,
         duration: float | None = None, settle: float = 0.5, twin: Twin | None = None,
         perturbation: Perturbation | None = None, compare: bool = True) -> WalkResult:
    """One walking episode and its metrics (and, with compare, the LIP reference and comparison)."""
    g = gait if isinstance(gait, Gait) else load_gait(gait_path(gait))
    if profile not in g.profiles:
        raise ValueError(f"{g.source}: no timing profile '{profile}'; have {sorted(g.profiles)}")
    if cycles is not None and (isinstance(cycles, bool) or not isinstance(cycles, int) or cycles < 0):
        raise ValueError(f"cycles must be an integer >= 0, got {cycles!r}")
    if twin is None:
        twin = perturbed_twin(foot, perturbation)
    run, names, key_times = play_gait(twin, g, profile, cycles=cycles, duration=duration,
                                      settle=settle if duration is None else 0.0)
    z0 = standing_height(run, float(key_times[0]))
    result = WalkResult(run=run, gait=g, profile=profile, foot=twin.foot, names=names, key_times=key_times,
                        cycle_starts=cycle_start_times(g, profile, names), standing_com_z=z0,
                        perturbation=perturbation or Perturbation())
    result.metrics = walk_metrics(result)
    if compare:
        from .evaluate import compare_with_lip

        compare_with_lip(result)
    return result


def standing_height(run: Run, t_first: float) -> float:
    """CoM height (m) at the end of the first segment (stand_up: the twin stands still, settled on its feet)."""
    k = int(np.searchsorted(run.time, t_first - 1e-9))
    return float(run.com_z[min(max(k, 0), len(run.com_z) - 1)])


def cycle_start_times(gait: Gait, profile: str, names: list[str]) -> np.ndarray:
    """Start times of each played cycle, plus the end of the last full one."""
    d = gait.profiles[profile]
    t = np.concatenate([[0.0], np.cumsum([d[n] for n in names])])  # t[i] = start of segment i
    first = gait.cycle[0]
    n_start = len(gait.start)
    starts = [t[i] for i in range(n_start, len(names), len(gait.cycle))
              if names[i] == first and i + len(gait.cycle) <= len(names)
              and names[i:i + len(gait.cycle)] == list(gait.cycle)]
    if starts:
        starts.append(starts[-1] + cycle_duration(gait, profile))
    return np.array(starts)


def gcom_at(run: Run, t: float) -> np.ndarray:
    """gCoM (x, y) at time t (s) of the run, linearly interpolated; the run starts at (0-th step) t = dt."""
    tt = np.concatenate([[0.0], run.time])
    g0 = run.gcom[:1]
    gx = np.interp(t, tt, np.concatenate([g0[:, 0], run.gcom[:, 0]]))
    gy = np.interp(t, tt, np.concatenate([g0[:, 1], run.gcom[:, 1]]))
    return np.array([gx, gy])


def walk_metrics(result: WalkResult) -> dict:
    run = result.run
    if not len(run.time):
        raise ValueError("empty run")
    duration = run.duration
    distance = float(run.gcom[-1, 0] - run.gcom[0, 0])
    cs = result.cycle_starts[result.cycle_starts <= duration + 1e-9]
    steps = [float(gcom_at(run, b)[0] - gcom_at(run, a)[0]) for a, b in zip(cs[:-1], cs[1:])]
    both = run.contacts.all(axis=1)
    return {
        "gait": result.gait.name, "gait_file": result.gait.source, "profile": result.profile,
        "foot": result.foot, "perturbation": result.perturbation.label,
        "distance_m": distance, "duration_s": duration,
        "speed_m_s": distance / duration if duration > 0 else 0.0,
        "fell": bool(run.fell), "fall_time_s": run.fall_time, "blew_up": bool(run.blew_up), "message": run.message,
        "real_time_factor": run.real_time_factor if math.isfinite(run.real_time_factor) else None,
        "cycles_played": len(steps), "cycle_duration_s": cycle_duration(result.gait, result.profile),
        "step_lengths_m": steps,
        "y_drift_m": float(run.gcom[-1, 1] - run.gcom[0, 1]),
        "max_tilt_rad": float(run.tilt.max()),
        "single_support_fraction": float(np.mean(run.contacts.any(axis=1) & ~both)),
        "paper_distance_m": PAPER_DISTANCE_M, "paper_speed_m_s": PAPER_SPEED_M_S,
    }


# ---------------------------------------------------------------------- report
CSV_COLUMNS = ["t_s", "gcom_x_m", "gcom_y_m", "com_z_m", "hip_x_m", "hip_y_m", "hip_z_m", "tilt_rad",
               "right_contact", "left_contact", "lip_x_m", "lip_y_m", "lip_z_m"]


def write_csv(result: WalkResult, path) -> Path:
    run, ref = result.run, result.reference
    path = Path(path)
    lip = ref.at(run.time) if ref is not None else np.full((len(run.time), 3), np.nan)
    tilt = run.tilt
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for k in range(len(run.time)):
            w.writerow([f"{run.time[k]:.4f}", f"{run.gcom[k, 0]:.6f}", f"{run.gcom[k, 1]:.6f}",
                        f"{run.com_z[k]:.6f}", *(f"{v:.6f}" for v in run.base_pos[k]), f"{tilt[k]:.5f}",
                        int(run.contacts[k, 0]), int(run.contacts[k, 1]),
                        *("" if not np.isfinite(v) else f"{v:.6f}" for v in lip[k])])
    return path


def summary(result: WalkResult) -> dict:
    out = dict(result.metrics)
    out["lip_comparison"] = result.comparison
    return out


def write_report(result: WalkResult, out, plots: bool = True, video: bool = True, twin: Twin | None = None,
                 video_size=(512, 384), fps: float = 20.0) -> dict:
    """Write gcom.csv, summary.json, fig14_gcom_xy.png, fig15_gcom_y.png, fig16_com_z.png, walk.mp4 to `out`."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"gcom_csv": str(write_csv(result, out / "gcom.csv"))}
    if plots:
        from .plots import write_figures

        files.update(write_figures(result, out))
    if video:
        from .render import select_gl

        select_gl()
        from .render import write_video

        twin = twin or Twin(result.foot)
        info = write_video(twin, result.run, out / "walk.mp4", None, fps=fps, width=video_size[0],
                           height=video_size[1])
        files["mp4"] = info["mp4"]
    s = summary(result)
    s["files"] = {k: os.path.basename(v) for k, v in files.items()}
    with open(out / "summary.json", "w") as f:
        json.dump(s, f, indent=2)
    files["summary_json"] = str(out / "summary.json")
    return files


def headline(s: dict) -> str:
    """One paragraph of the numbers that matter, for the terminal."""
    c = s.get("lip_comparison") or {}
    lines = [f"foot {s['foot']}, gait '{s['gait']}' profile '{s['profile']}': "
             f"{s['distance_m'] * 100:.2f} cm in {s['duration_s']:.2f} s = {s['speed_m_s'] * 100:.2f} cm/s "
             f"(paper's twin: {PAPER_DISTANCE_M * 100:.1f} cm in 5 s, {PAPER_SPEED_M_S * 100:.1f} cm/s), "
             f"fell: {'yes' if s['fell'] else 'no'}"]
    if c:
        lines.append(f"y amplitude twin {c['y_amplitude_twin_m'] * 1000:.1f} mm vs LIP {c['y_amplitude_lip_m'] * 1000:.1f} mm, "
                     f"period twin {c['y_period_twin_s']:.3f} s vs LIP {c['y_period_lip_s']:.3f} s, "
                     f"x deviation RMS {c['x_deviation_rms_m'] * 1000:.1f} mm (max {c['x_deviation_max_m'] * 1000:.1f} mm), "
                     f"z variation {c['z_variation_twin_m'] * 1000:.1f} mm peak-to-peak (LIP: 0)")
    return "\n".join(lines)
