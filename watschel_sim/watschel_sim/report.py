"""The walk report (docs/walk.md): the files `watschel-sim walk` and twin_node write for one walk.

    from watschel_sim.report import write_report
    files = write_report(walk("paper", "sim", duration=5.0), "out/walk")
    # gcom.csv, summary.json, fig14_gcom_xy.png, fig15_gcom_y.png, fig16_com_z.png, walk.mp4

twin_node records each sequence it plays in a `Recording` (bounded: at most `max_s` s of 1 ms
steps) and reports it with `report_recording`: the sequence is matched back to the gait it was
made from (its keyframe times are the gait's for some number of cycles, `match_gait`), so the
report has the gait's cycles and the LIP reference; a sequence of no known gait is reported
without them. A fall after the recorded window is added to that run's summary (`add_late_fall`).
"""
from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from watschel_core.files import write_table
from watschel_core.sequence import KeyframeSequence
from watschel_keyframes.gait import Gait

from .evaluate import compare_with_lip
from .plots import write_figures
from .render import select_gl, write_video
from .twin import Run, Twin
from .walk import SWEEP_COLUMNS, WalkResult, cycle_start_times, standing_height, walk_metrics

CSV_COLUMNS = ["t_s", "gcom_x_m", "gcom_y_m", "com_z_m", "hip_x_m", "hip_y_m", "hip_z_m", "tilt_rad",
               "right_contact", "left_contact", "lip_x_m", "lip_y_m", "lip_z_m"]
SUMMARY = "summary.json"


def write_csv(result: WalkResult, path) -> Path:
    """Every step of the run: gCoM, CoM z, hip position, tilt, foot contacts, the LIP reference (CSV_COLUMNS)."""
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
    """The metrics and the LIP comparison: what summary.json holds (besides its file list)."""
    out = dict(result.metrics)
    out["lip_comparison"] = result.comparison
    return out


def write_summary(s: dict, out) -> str:
    path = Path(out) / SUMMARY
    with open(path, "w") as f:
        json.dump(s, f, indent=2)
    return str(path)


def write_report(result: WalkResult, out, plots: bool = True, video: bool = True, twin: Twin | None = None,
                 video_size=(512, 384), fps: float = 20.0, extra: dict | None = None) -> dict:
    """Write gcom.csv, summary.json (+ `extra` keys), Figs. 14-16 and walk.mp4 to `out`; {kind: path}.

    video needs offscreen GL: RuntimeError from render.select_gl when it cannot be had in this process.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"gcom_csv": str(write_csv(result, out / "gcom.csv"))}
    if plots:
        files.update(write_figures(result, out))
    if video:
        select_gl()
        info = write_video(twin or Twin(result.foot), result.run, out / "walk.mp4", None, fps=fps,
                           width=video_size[0], height=video_size[1])
        files["mp4"] = info["mp4"]
    s = dict(summary(result), **(extra or {}))
    s["files"] = {k: os.path.basename(v) for k, v in files.items()}
    files["summary_json"] = write_summary(s, out)
    return files


def write_sweep_csv(rows: list[dict], path) -> Path:
    """The servo-speed sweep (walk.sweep_episode rows), one row per profile and speed (SWEEP_COLUMNS)."""
    return write_table(path, SWEEP_COLUMNS, rows)


# ---------------------------------------------------------------------- twin_node: a played sequence
def match_gait(seq: KeyframeSequence, gait: Gait, profile: str) -> list[str] | None:
    """The gait's keyframe names if `seq`'s times are the gait's (profile) for some cycle count, else None."""
    n = len(seq) - len(gait.start) - len(gait.end)
    per = len(gait.cycle)
    if n < 0 or (n % per if per else n):
        return None
    names = gait.order(n // per if per else 0)
    return names if np.allclose(gait.times(profile, names=names), seq.times, atol=1e-6) else None


@dataclass
class Recording:
    """One played sequence's run, recorded for its report from its start to `settle` s after its end,
    but at most `max_s` s: the memory bound (about 0.4 MB per recorded second)."""

    number: int                  # the node's count of sequences played
    seq: KeyframeSequence
    t0: float                    # s, twin time at which the sequence started
    com_z: float                 # m, CoM height at the start (the standing height of a one-keyframe sequence)
    settle: float
    max_s: float
    label: str = ""              # who sent it, for messages and the summary
    runs: list = field(default_factory=list)

    @property
    def seconds(self) -> float:
        """Seconds recorded in all."""
        return min(self.seq.duration + self.settle, self.max_s)

    @property
    def truncated(self) -> bool:
        return self.seq.duration + self.settle > self.max_s + 1e-9

    def steps_left(self, now: float, dt: float) -> int:
        return int(round((self.t0 + self.seconds - now) / dt))

    def add(self, run: Run, now: float) -> bool:
        """Record `run`; True once the recording is complete (its time is up, or the twin blew up)."""
        self.runs.append(run)
        return run.blew_up or now >= self.t0 + self.seconds - 1e-9

    def result(self, foot: str, gait: Gait | None = None, profile: str = "") -> WalkResult:
        """The WalkResult of what was recorded (metrics, and the LIP comparison when the gait matches)."""
        run = Run.concat(self.runs)
        names = match_gait(self.seq, gait, profile) if gait is not None else None
        if names is None:
            gait, profile, names, starts = None, "", [f"k{i}" for i in range(len(self.seq))], np.array([])
        else:
            starts = cycle_start_times(gait, profile, names)
        z0 = standing_height(run, float(self.seq.times[0])) if len(self.seq) > 1 else self.com_z
        result = WalkResult(run=run, gait=gait, profile=profile, foot=foot, names=names, key_times=self.seq.times,
                            key_angles=np.asarray(self.seq.positions, float),
                            cycle_starts=starts, standing_com_z=z0)
        result.metrics = walk_metrics(result)
        compare_with_lip(result)
        return result


def report_recording(rec: Recording, out, foot: str, gait: Gait | None = None, profile: str = "",
                     video: bool = True, replaced_by: str = "") -> tuple[dict, list[str]]:
    """Write the report of a recording to `out`: (the summary as written + report_dir, notes to log)."""
    result = rec.result(foot, gait, profile)
    notes = []
    if gait is not None and result.gait is None:
        notes.append(f"the sequence is not gait '{gait.name}' profile '{profile}': report without cycles or LIP "
                     "reference")
    extra = {"run": rec.number, "sequence": rec.label, "recorded_s": rec.seconds, "truncated": rec.truncated,
             "replaced_by": replaced_by or None}
    try:
        files = write_report(result, out, video=video, extra=extra)
    except RuntimeError as e:  # no offscreen GL in this process
        notes.append(f"report without MP4: {e}")
        files = write_report(result, out, video=False, extra=extra)
    s = dict(summary(result), **extra)
    s["files"] = {k: os.path.basename(v) for k, v in files.items()}
    s["report_dir"] = os.path.abspath(out)
    return s, notes


def add_late_fall(s: dict, fall_time: float, message: str) -> dict:
    """The summary `s` (of report_recording) with a fall after its recorded window; summary.json rewritten."""
    s = dict(s, fell=True, fall_time_s=fall_time, fell_after_window=True, message=message)
    write_summary({k: v for k, v in s.items() if k != "report_dir"}, s["report_dir"])
    return s
