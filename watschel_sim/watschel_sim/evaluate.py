"""The paper's evaluation (section III-A): the twin's gCoM against the 3D-LIP walking pattern.

The reference is planned independently of the twin (docs/walk.md): the plan of
config/lip_paper.yaml (`watschel_lip.config.load_config().plan()`, Kajita's modified foot
placement, docs/lip.md), mapped to Watschel by the file's `mapping` section through
watschel_lip.mapping (`to_task_keyframes`, the code that turns the plan into keyframes):

- time: robot t = t_lean + time_scale * plan t, time_scale = mapping.time_scale or the dynamic
  similarity sqrt(hip_z g / (z_c g_robot)); t_lean = the time the played sequence starts its
  segment towards the first lean keyframe (the gait's `lean_right_first`, known from the keyframe
  times, not fitted): the plan's phase 0 is its right-foot support, the gait leans right first;
- lengths: y by lateral_scale = l3 / mean|s_y| (feet at the hip bar's ends), x by mapping.x_scale
  (or hip_z / z_c), heights by hip_z / z_c (z_c -> mapping.hip_z);
- origin: the plan's CoM starts at (0, 0); it is put at the twin's gCoM at t_lean (standing
  before the lean: an initial condition, not a fit).

Nothing of the walk (its period, advance or sway) enters the plan. compare_with_lip then measures
what the paper states in words: y amplitude and period of both, the lag of the twin's sway behind
the plan's (measured, reported, not used to align), the y RMS difference as laid out, the x
deviation and the z variation. `result` is a walk.WalkResult (this module imports nothing of walk:
walk calls it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from watschel_core.config import load_geometry
from watschel_lip import lip
from watschel_lip.config import LipConfig, load_config

LEAN_PREFIX = "lean"  # the gait's lean keyframes: lean_right_first, lean_left, lean_right


@dataclass
class LipReference:
    """The mapped plan: plan units -> metres and robot seconds (see the module doc)."""

    plan: lip.LipPlan
    mapping: dict        # what was used and where it came from (summary.json lip_comparison.mapping)
    t_offset: float      # s, run time of the plan's t = 0 (t_lean)
    time_scale: float    # robot s per plan s
    scale: np.ndarray    # (x, y) m per plan unit
    origin: np.ndarray   # (x, y) m, robot position of the plan's (0, 0)
    z_c: float           # m, the mapped CoM height (mapping.hip_z)

    @property
    def t_sup(self) -> float:
        """Robot seconds of one support phase: T_sup (config) times the mapping's time scale."""
        return self.plan.t_sup * self.time_scale

    @property
    def t_end(self) -> float:
        """Run time at which the plan ends (its last phase brings the CoM to rest)."""
        return self.t_offset + self.plan.duration * self.time_scale

    @property
    def window(self) -> tuple:
        """(t0, t1) s of run time compared: the plan's support phases 0..N-1, without its last phase N,
        in which the plan stops the walk (stop_at_end; the twin walks on)."""
        return (self.t_offset, self.t_offset + float(self.plan.switch_times[self.plan.n_steps]) * self.time_scale)

    def at(self, t) -> np.ndarray:
        """(n, 3) LIP CoM (x, y, z_c) in metres at run times t; NaN outside the plan."""
        t = np.asarray(t, float)
        tau = (t - self.t_offset) / self.time_scale
        ok = (tau >= 0) & (tau <= self.plan.duration)
        out = np.full(t.shape + (3,), np.nan)
        if ok.any():
            pos, _, _ = self.plan.state(tau[ok])
            out[ok, :2] = self.origin + pos * self.scale
            out[ok, 2] = self.z_c
        return out

    def footsteps(self) -> np.ndarray:
        """Modified placements p*^(n) (N+1, 2) in metres."""
        return self.origin + self.plan.modified * self.scale

    def as_dict(self) -> dict:
        return dict(self.mapping, t_offset_s=self.t_offset, t_sup_s=self.t_sup, window_s=list(self.window),
                    steps=int(self.plan.n_steps), origin_m=[float(v) for v in self.origin])


def gcom_at(run, t: float) -> np.ndarray:
    """gCoM (x, y) at time t (s) of the run, linearly interpolated; the run starts at (0-th step) t = dt."""
    tt = np.concatenate([[0.0], run.time])
    g0 = run.gcom[:1]
    gx = np.interp(t, tt, np.concatenate([g0[:, 0], run.gcom[:, 0]]))
    gy = np.interp(t, tt, np.concatenate([g0[:, 1], run.gcom[:, 1]]))
    return np.array([gx, gy])


def lean_time(result) -> float | None:
    """Run time (s) at which the sequence starts its segment towards its first lean keyframe; None without one."""
    for i, name in enumerate(result.names):
        if str(name).startswith(LEAN_PREFIX):
            return float(result.key_times[i - 1]) if i > 0 else 0.0
    return None


def lip_mapping(cfg: LipConfig, geometry=None) -> dict:
    """The mapping of `cfg`'s plan to Watschel, from watschel_lip.mapping (fixed before any run)."""
    tk = cfg.task_keyframes(geometry)  # the plan -> keyframes mapping: its scales are the ones used here
    return {"source": f"{Path(cfg.source).name} 'mapping' via watschel_lip.mapping.to_task_keyframes",
            "config_file": str(cfg.source), "time_scale": float(tk.time_scale),
            "x_scale_m_per_unit": float(tk.length_scale), "y_scale_m_per_unit": float(tk.lateral_scale),
            "z_c_m": float(cfg.hip_z), "z_c_plan": float(cfg.z_c),
            "t_sup_plan_s": float(cfg.t_sup), "phase_zero": "the first lean keyframe's segment starts (t_lean)"}


def lip_reference(result, cfg: LipConfig | None = None) -> LipReference | None:
    """The independent LIP plan (config/lip_paper.yaml unless `cfg`) laid on `result`'s run; None
    without a gait or without a lean keyframe in the played sequence."""
    t0 = lean_time(result) if result.gait is not None else None
    if t0 is None or not len(result.run.time):
        return None
    cfg = cfg or load_config()
    m = lip_mapping(cfg, load_geometry())
    return LipReference(plan=cfg.plan(), mapping=m, t_offset=t0, time_scale=m["time_scale"],
                        scale=np.array([m["x_scale_m_per_unit"], m["y_scale_m_per_unit"]]),
                        origin=gcom_at(result.run, t0), z_c=m["z_c_m"])


def amplitude(y: np.ndarray) -> float:
    """Half the peak-to-peak of the detrended signal (2nd/98th percentiles: robust to impact spikes)."""
    y = _detrend(y)
    return float((np.percentile(y, 98) - np.percentile(y, 2)) / 2.0)


def period(t: np.ndarray, y: np.ndarray) -> float:
    """Dominant period (s) of y(t): peak of the zero-padded spectrum of the detrended signal."""
    y = _detrend(y) * np.hanning(len(y))
    dt = float(np.median(np.diff(t)))
    n = 1 << int(math.ceil(math.log2(len(y) * 16)))
    spec = np.abs(np.fft.rfft(y, n))
    f = np.fft.rfftfreq(n, dt)
    spec[f < 0.5 / (t[-1] - t[0])] = 0.0  # below half a cycle in the window: trend, not sway
    return float(1.0 / f[int(np.argmax(spec))])


def _detrend(y):
    y = np.asarray(y, float)
    x = np.arange(len(y))
    return y - np.polyval(np.polyfit(x, y, 1), x)


def lag(t, a, b, max_lag: float) -> float:
    """Delay (s) in [-max_lag, max_lag] of a behind b that best correlates them: a(t) ~ b(t - lag)."""
    dt = float(np.median(np.diff(t)))
    a, b = _detrend(a), _detrend(b)
    n = max(1, int(max_lag / dt))
    best, best_s = -np.inf, 0
    for s in range(-n, n + 1):
        x, y = (a[s:], b[:len(b) - s]) if s >= 0 else (a[:s], b[-s:])
        if len(x) < len(a) // 2:
            continue
        c = float(np.dot(x, y)) / len(x)
        if c > best:
            best, best_s = c, s
    return best_s * dt


def _twin_period(result, ref) -> tuple[float, list]:
    """The twin's sway period (s), FFT of its gCoM y over its full cycles (the compared window when
    it played fewer than two), and that window."""
    run, cs = result.run, result.cycle_starts[result.cycle_starts <= result.run.duration + 1e-9]
    t0, t1 = (float(cs[0]), float(cs[-1])) if len(cs) >= 2 else (ref.window[0], min(ref.window[1], run.duration))
    w = (run.time >= t0) & (run.time <= t1)
    return (period(run.time[w], run.gcom[w, 1]) if w.sum() > 8 else math.nan), [t0, t1]


def compare_with_lip(result, cfg: LipConfig | None = None) -> dict:
    """Fill result.reference (the independent plan, lip_reference) and result.comparison (SI units).

    Amplitudes, RMS, x deviation and z variation are taken over the compared window (LipReference.window:
    the plan's walking phases from t_lean on, without the phase that stops it). The twin's period is measured over its own full cycles; the
    LIP's is two support phases, 2 T_sup x time_scale. The lag is the delay in +-half a LIP period
    that best correlates the twin's y with the plan's: measured and reported, never applied.
    """
    ref = lip_reference(result, cfg)
    result.reference = ref
    if ref is None:
        result.comparison = {}
        return {}
    run = result.run
    t_all = run.time
    lipxyz = ref.at(t_all)
    ok = np.all(np.isfinite(lipxyz), axis=1) & (t_all >= ref.window[0]) & (t_all <= ref.window[1])
    if ok.sum() < 8:
        result.comparison = {}
        return {}
    t, lipxyz = t_all[ok], lipxyz[ok]
    gx, gy, z = run.gcom[ok, 0], run.gcom[ok, 1], run.com_z[ok]
    dx, dy = gx - lipxyz[:, 0], gy - lipxyz[:, 1]
    p_lip = 2.0 * ref.t_sup
    p_twin, p_window = _twin_period(result, ref)
    c = {
        "method": "independent plan (config/lip_paper.yaml + its mapping), phase 0 at the commanded first lean",
        "mapping": ref.as_dict(), "window_s": [float(t[0]), float(t[-1])],
        "y_amplitude_twin_m": amplitude(gy), "y_amplitude_lip_m": amplitude(lipxyz[:, 1]),
        "y_period_twin_s": p_twin, "y_period_twin_window_s": p_window, "y_period_lip_s": p_lip,
        "y_lag_s": lag(t, gy, lipxyz[:, 1], p_lip / 2.0),
        "y_rms_difference_m": float(np.sqrt(np.mean(dy ** 2))),
        "x_deviation_rms_m": float(np.sqrt(np.mean(dx ** 2))), "x_deviation_max_m": float(np.max(np.abs(dx))),
        "x_advance_twin_m": float(gx[-1] - gx[0]), "x_advance_lip_m": float(lipxyz[-1, 0] - lipxyz[0, 0]),
        "z_variation_twin_m": float(np.ptp(z)), "z_std_twin_m": float(np.std(z)),
        "z_mean_twin_m": float(np.mean(z)), "z_lip_m": ref.z_c,
    }
    c["y_lag_fraction_of_lip_period"] = c["y_lag_s"] / p_lip
    c["y_lag_at_search_bound"] = abs(c["y_lag_s"]) >= p_lip / 2.0 - 2 * float(np.median(np.diff(t)))
    c["y_amplitude_ratio"] = c["y_amplitude_twin_m"] / c["y_amplitude_lip_m"] if c["y_amplitude_lip_m"] > 0 else None
    c["y_period_ratio"] = p_twin / p_lip if p_lip > 0 and math.isfinite(p_twin) else None
    result.comparison = c
    return c
