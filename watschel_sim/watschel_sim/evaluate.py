"""The paper's evaluation (section III-A): the twin's gCoM against the 3D-LIP walking pattern.

The reference is a real `watschel_lip.lip.plan` (Kajita's modified foot placement, docs/lip.md),
with its parameters matched to the gait that was played (docs/walk.md):

- T_sup = half the gait cycle: one support phase per "lean + slide back" pair of the cycle
  (lean_left + slide_back_left on the left foot, lean_right + slide_back_right on the right one).
- z_c = the twin's CoM height standing, settled at the end of the first segment (stand_up), before
  it starts to lean: a model property, not fitted to the walk.
- s_y = l3 (config/watschel.yaml): Watschel's feet sit at the ends of its hip bar and cannot move
  sideways, so every step is l3 wide.
- s_x = the twin's mean gCoM advance per support phase over the full cycles of the episode: the
  reference walks at the twin's speed, so the comparison is about the sway, not about the speed.
- a, b = 1, 1 (the paper's weights). Phase 0 is a right-foot support starting T_sup before the
  first cycle (the gait's start keyframes lean right first), so LIP phase n >= 1 coincides with
  half cycle n of the twin; the CoM starts midway between the feet on the walk primitive
  (eq. L4), with the primitive's velocity, at the twin's gCoM x at that time. The whole plan is
  then delayed by the twin's measured response lag (compare_with_lip), reported as y_lag_s.

`compare_with_lip` fills result.reference and result.comparison with what the paper states in
words: y amplitude and period of both, the x deviation, the z variation. `result` is a
walk.WalkResult (this module imports nothing of walk: walk calls it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from watschel_core.config import load_geometry
from watschel_lip import lip

A_WEIGHT, B_WEIGHT = 1.0, 1.0  # the paper's a = b = 1 (II-C)


@dataclass
class LipReference:
    plan: lip.LipPlan
    t_offset: float      # s, run time of the plan's t = 0
    t_sup: float
    z_c: float
    s_x: float
    s_y: float
    window: tuple        # (t0, t1) s of run time: the full cycles compared
    t_end: float = math.inf  # s of run time after which the twin stops walking (its end keyframes)

    def at(self, t) -> np.ndarray:
        """(n, 3) LIP CoM (x, y, z_c) at run times t; NaN outside the plan."""
        t = np.asarray(t, float)
        tau = t - self.t_offset
        ok = (tau >= 0) & (tau <= self.plan.duration) & (t <= self.t_end + 1e-9)
        out = np.full(t.shape + (3,), np.nan)
        if ok.any():
            pos, _, _ = self.plan.state(tau[ok])
            out[ok, 0], out[ok, 1], out[ok, 2] = pos[:, 0], pos[:, 1], self.z_c
        return out

    def footsteps(self) -> np.ndarray:
        """Modified placements p*^(n) (N+1, 2) whose support phase overlaps the plotted run."""
        return self.plan.modified

    def as_dict(self) -> dict:
        return {"t_sup_s": self.t_sup, "z_c_m": self.z_c, "step_x_m": self.s_x, "step_y_m": self.s_y,
                "a": A_WEIGHT, "b": B_WEIGHT, "t_offset_s": self.t_offset, "steps": int(self.plan.n_steps),
                "window_s": list(self.window)}


def gcom_at(run, t: float) -> np.ndarray:
    """gCoM (x, y) at time t (s) of the run, linearly interpolated; the run starts at (0-th step) t = dt."""
    tt = np.concatenate([[0.0], run.time])
    g0 = run.gcom[:1]
    gx = np.interp(t, tt, np.concatenate([g0[:, 0], run.gcom[:, 0]]))
    gy = np.interp(t, tt, np.concatenate([g0[:, 1], run.gcom[:, 1]]))
    return np.array([gx, gy])


def lip_reference(result, delay: float = 0.0) -> LipReference | None:
    """The LIP plan matched to `result`'s gait (see the module doc); None without a gait or a full cycle."""
    run, g = result.run, result.gait
    cs = result.cycle_starts[result.cycle_starts <= run.duration + 1e-9]
    if g is None or len(cs) < 2:
        return None
    geometry = load_geometry()
    t_sup = g.cycle_duration(result.profile) / 2.0
    z_c = result.standing_com_z
    s_y = geometry.l3
    t0 = max(0.0, float(cs[0]) - t_sup) + delay  # LIP phase 0: right support ending at the first cycle
    window = (float(cs[0]) + delay, float(cs[-1]))
    x_adv = float(gcom_at(run, window[1])[0] - gcom_at(run, window[0])[0])
    n_phases = 2 * (len(cs) - 1)
    s_x = x_adv / n_phases
    t_c = lip.time_constant(z_c)
    bar, v_bar = lip.walk_primitive((s_x, s_y), 0, t_sup, t_c)  # eq. L4 of phase 0 (support right)
    foot0 = np.array([float(gcom_at(run, t0)[0]) + bar[0], -s_y / 2.0])
    com0 = foot0 + np.array([-bar[0], bar[1]])                   # start of the primitive: (-x̄, ȳ)
    vel0 = np.array([v_bar[0], -v_bar[1]])                       # towards the support (right) foot
    n_steps = int(math.ceil((run.duration - t0) / t_sup)) + 2    # past the run: no stop inside it
    p = lip.plan([s_x] * n_steps, [s_y] * n_steps, t_sup, z_c, a=A_WEIGHT, b=B_WEIGHT,
                 com=com0, com_velocity=vel0, foot=foot0)
    ends = bool(g.end) and list(result.names[-len(g.end):]) == list(g.end)
    t_end = float(cs[-1]) + delay if ends else math.inf  # the twin stands down: the reference stops too
    return LipReference(plan=p, t_offset=t0, t_sup=t_sup, z_c=z_c, s_x=s_x, s_y=s_y, window=window, t_end=t_end)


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
    """Delay (s) in [0, max_lag) of a behind b that best matches them: a(t) ~ b(t - lag)."""
    dt = float(np.median(np.diff(t)))
    a, b = _detrend(a), _detrend(b)
    best, best_s = -np.inf, 0
    for s in range(0, max(1, int(max_lag / dt))):
        c = float(np.dot(a[s:], b[:len(b) - s])) / (len(a) - s)
        if c > best:
            best, best_s = c, s
    return best_s * dt


def _window(result, ref):
    run = result.run
    w = (run.time >= ref.window[0]) & (run.time <= ref.window[1])
    t = run.time[w]
    lipxyz = ref.at(t)
    ok = np.all(np.isfinite(lipxyz), axis=1)
    return w, ok, t[ok], lipxyz[ok]


def compare_with_lip(result) -> dict:
    """Fill result.reference and result.comparison (numbers in SI units).

    The twin's sway lags its servo targets (the servos are rate-limited and the body is a pendulum),
    so the plan is first laid out on the keyframe times, then delayed by the twin's measured response
    lag (the delay in [0, one cycle) that best correlates the two y(t)); the lag is reported.
    """
    ref = lip_reference(result)
    result.reference = ref
    if ref is None:
        result.comparison = {}
        return {}
    run = result.run
    w, ok, t, lipxyz = _window(result, ref)
    delay = lag(t, run.gcom[w][ok, 1], lipxyz[:, 1], 2 * ref.t_sup)
    ref = lip_reference(result, delay=delay)
    result.reference = ref
    w, ok, t, lipxyz = _window(result, ref)
    gx, gy, z = run.gcom[w][ok, 0], run.gcom[w][ok, 1], run.com_z[w][ok]
    dx = gx - lipxyz[:, 0]
    c = {
        "reference": ref.as_dict(),
        "y_amplitude_twin_m": amplitude(gy), "y_amplitude_lip_m": amplitude(lipxyz[:, 1]),
        "y_period_twin_s": period(t, gy), "y_period_lip_s": period(t, lipxyz[:, 1]),
        "y_lag_s": delay,
        "y_rms_difference_m": float(np.sqrt(np.mean((gy - lipxyz[:, 1]) ** 2))),
        "x_deviation_rms_m": float(np.sqrt(np.mean(dx ** 2))), "x_deviation_max_m": float(np.max(np.abs(dx))),
        "z_variation_twin_m": float(np.ptp(z)), "z_std_twin_m": float(np.std(z)),
        "z_mean_twin_m": float(np.mean(z)), "z_lip_m": ref.z_c,
    }
    c["y_amplitude_ratio"] = c["y_amplitude_twin_m"] / c["y_amplitude_lip_m"] if c["y_amplitude_lip_m"] > 0 else None
    c["y_period_ratio"] = c["y_period_twin_s"] / c["y_period_lip_s"] if c["y_period_lip_s"] > 0 else None
    result.comparison = c
    return c
