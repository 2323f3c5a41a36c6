"""Watschel's kinematics: forward (paper eqs. 1-5) and inverse (eqs. 6-11).

Conventions (REP 103: x forward, y left, z up):
  deltas = [δ11, δ12, δ21, δ22]: absolute link angles from the hip frame's vertical, positive
  moves the foot toward -x (the authors' convention: their plots draw hip = foot + Σ l sin δ).
  With upper joints in [-45°, 0] and lower ones in [0, 45°] the knees point to +x (forward, the
  side the authors' robot walked to). Leg i hangs from its hip end; hip end - foot = (stepp_diff_i, 0, l_i).
  pose = [hip_z, alpha, stepp_diff_1, stepp_diff_2]: hip-centre height, roll of the hip bar
  (alpha > 0: left end up, the body leans right over the right foot), hip-end x minus foot x
  (> 0: the foot is behind its hip end). docs/sequence.md, "The authors' poses", gives the evidence.
"""
from __future__ import annotations

import numpy as np

from watschel_core.config import Geometry, ServoCalibration, load_geometry, load_servos
from watschel_core.names import LEG_NAMES, POSE_NAMES

_TOL = 1e-12  # rad / m, numerical slack on limit checks
# At the stretched leg (gamma -> 0) a 1e-16 length error is a sqrt(1e-16) angle error: there the joint-limit
# checks allow the angle uncertainty sqrt(2 (1 - cos gamma)) <= 1.5e-6 rad, and the result is clipped.
_STRETCHED = 1e-12  # 1 - cos(gamma) below which the leg counts as stretched
METHODS = ("grid", "lattice", "analytic")  # inverse()'s methods for users ("grid-exhaustive": grid's slow twin)


class UnreachableError(ValueError):
    """A pose no joint configuration inside the joint limits can reach."""

    def __init__(self, message: str, index: tuple = (), leg: int | None = None):
        super().__init__(message)
        self.index = index
        self.leg = leg


def _where(index: tuple) -> str:
    """'pose (3,)' inside a batch, 'pose' for a single one."""
    return f"pose {index}" if index else "pose"


def forward(deltas, geometry: Geometry | None = None) -> np.ndarray:
    """Pose (..., 4) = [hip_z, alpha, stepp_diff_1, stepp_diff_2] for joint angles (..., 4)."""
    g = geometry or load_geometry()
    d = np.asarray(deltas, dtype=float)
    d11, d12, d21, d22 = np.moveaxis(d, -1, 0)
    l1 = g.l11 * np.cos(d11) + g.l12 * np.cos(d12)  # eq. (1), i = 1
    l2 = g.l21 * np.cos(d21) + g.l22 * np.cos(d22)  # eq. (1), i = 2
    s1 = g.l11 * np.sin(d11) + g.l12 * np.sin(d12)  # eq. (2)
    s2 = g.l21 * np.sin(d21) + g.l22 * np.sin(d22)  # eq. (3)
    alpha = np.arctan((l2 - l1) / g.l3)  # eq. (4)
    hip_z = l1 * np.cos(alpha) + g.l3 / 2 * np.sin(alpha)  # eq. (5)
    return np.stack([hip_z, alpha, s1, s2], axis=-1)


def leg_lengths(pose, geometry: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Leg lengths l_1, l_2 (foot to hip end, along the hip frame's vertical) for poses (..., 4)."""
    hip_z, alpha = pose[..., 0], pose[..., 1]
    l1 = (hip_z - geometry.l3 / 2 * np.sin(alpha)) / np.cos(alpha)  # eq. (6)
    l2 = geometry.l3 * np.tan(alpha) + l1  # eq. (9)
    return l1, l2


def _leg_analytic(length, step, a, b):
    """Closed form of a planar two-link chain: a cos δ1 + b cos δ2 = length, a sin δ1 + b sin δ2 = step.

    The branch with δ2 >= δ1 (the knee bends one way). Returns (δ1, δ2, cos_gamma).
    A foot far beyond reach (|step| ~ 1e200 m) squares to inf: cos_gamma = inf, reported unreachable.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        r2 = length**2 + step**2
        cos_gamma = (r2 - a**2 - b**2) / (2 * a * b)  # law of cosines, gamma = δ2 - δ1
    gamma = np.arccos(np.clip(cos_gamma, -1.0, 1.0))
    phi = np.arctan2(step, length)  # direction of the foot from the hip end
    d1 = phi - np.arctan2(b * np.sin(gamma), a + b * np.cos(gamma))
    return d1, d1 + gamma, cos_gamma


def _check(pose, g: Geometry):
    """Analytic solution with reachability checks; raises UnreachableError naming index, leg, constraint."""
    pose = np.asarray(pose, dtype=float)
    if pose.shape[-1:] != (4,):
        raise ValueError(f"pose must have shape (..., 4) = {list(POSE_NAMES)}, got {pose.shape}")
    bad = ~np.isfinite(pose)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise ValueError(f"{_where(tuple(int(i) for i in idx[:-1]))}: {POSE_NAMES[idx[-1]]} is not finite")
    alpha = pose[..., 1]
    bad = np.abs(alpha) >= np.pi / 2
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise UnreachableError(f"{_where(idx)}: |alpha| = {abs(alpha[idx]):.4f} rad must be < pi/2", idx)
    lengths = leg_lengths(pose, g)
    out = np.empty(pose.shape)
    links = ((g.l11, g.l12), (g.l21, g.l22))
    for leg in (0, 1):
        a, b = links[leg]
        length, step = lengths[leg], pose[..., 2 + leg]
        d1, d2, cos_gamma = _leg_analytic(length, step, a, b)
        with np.errstate(invalid="ignore"):
            stretched = 1 - cos_gamma < _STRETCHED
            slack = _TOL + np.where(stretched, np.sqrt(2 * np.clip(1 - cos_gamma, 0, None)) + 1e-9, 0.0)
        i, name = leg + 1, LEG_NAMES[leg]
        j1, j2 = 2 * leg, 2 * leg + 1
        checks = [
            (length <= 0, lambda ix: f"leg length l_{i} = {length[ix]:.5f} m must be > 0"),
            (cos_gamma > 1 + _TOL, lambda ix: (
                f"foot {i} is {np.hypot(length[ix], step[ix]):.5f} m from its hip end, more than the stretched leg "
                f"l_{i}1 + l_{i}2 = {a + b:.5f} m (l_{i} = {length[ix]:.5f} m, stepp_diff_{i} = {step[ix]:.5f} m)")),
            ((d1 < g.lower[j1] - slack) | (d1 > g.upper[j1] + slack), lambda ix: (
                f"l_{i} = {length[ix]:.5f} m with stepp_diff_{i} = {step[ix]:.5f} m needs delta{i}1 = {d1[ix]:.4f} rad, "
                f"outside its limits [{g.lower[j1]:.4f}, {g.upper[j1]:.4f}]")),
            ((d2 < g.lower[j2] - slack) | (d2 > g.upper[j2] + slack), lambda ix: (
                f"l_{i} = {length[ix]:.5f} m with stepp_diff_{i} = {step[ix]:.5f} m needs delta{i}2 = {d2[ix]:.4f} rad, "
                f"outside its limits [{g.lower[j2]:.4f}, {g.upper[j2]:.4f}]")),
        ]
        for mask, message in checks:
            mask = np.asarray(mask)
            if mask.any():
                ix = tuple(int(k) for k in np.argwhere(mask)[0]) if mask.ndim else ()
                raise UnreachableError(f"{_where(ix)}, leg {i} ({name}): {message(ix)}", ix, i)
        out[..., j1] = np.clip(d1, g.lower[j1], g.upper[j1])  # clip only the slack
        out[..., j2] = np.clip(d2, g.lower[j2], g.upper[j2])
    return out, lengths


def _eq7(length, step, cand, a, b, lo2, hi2):
    """For candidate δ_i1 (P, K): δ_i2 from eq. (7)/(10) and eq. (8)/(11)'s residual, inf where infeasible."""
    arg = (length[:, None] - a * np.cos(cand)) / b  # eq. (7) / (10), arccos argument
    d2 = np.arccos(np.clip(arg, -1.0, 1.0))
    feasible = (np.abs(arg) <= 1.0 + 1e-9) & (d2 >= lo2 - _TOL) & (d2 <= hi2 + _TOL)  # 1e-9: stretched leg
    residual = np.abs(a * np.sin(cand) + b * np.sin(d2) - step[:, None])  # eq. (8) / (11)
    return d2, np.where(feasible, residual, np.inf)


def _pick(cand, d2, residual, lo2, hi2):
    best = np.argmin(residual, axis=1)
    rows = np.arange(len(best))
    return cand[rows, best], np.clip(d2[rows, best], lo2, hi2), np.isfinite(residual[rows, best])


def _leg_grid(length, step, grid, a, b, lo2, hi2):
    """Paper's grid search for one leg, batched: δ_i1 over every servo pulse, δ_i2 from eq. (7)/(10).

    length, step: (P,); grid: (G,) candidate δ_i1. Returns δ_i1, δ_i2 (P,) and a feasibility mask.
    """
    cand = np.broadcast_to(grid, (len(length), len(grid)))
    return _pick(cand, *_eq7(length, step, cand, a, b, lo2, hi2), lo2, hi2)


def _leg_grid_bracketed(length, step, grid, a, b, lo2, hi2, d1_exact):
    """The same global optimum as _leg_grid, from two grid points per pose.

    Along the feasible set (δ_i2 from eq. 7), d stepp_diff / d δ_i1 = l_i1 sin(δ_i2 - δ_i1) / sin δ_i2 > 0,
    so eq. (8)'s residual is unimodal in δ_i1 and its grid minimum is one of the two pulses that
    bracket the exact solution.
    """
    hi = np.clip(np.searchsorted(grid, d1_exact), 1, len(grid) - 1)
    cand = np.stack([grid[hi - 1], grid[hi]], axis=1)  # (P, 2)
    return _pick(cand, *_eq7(length, step, cand, a, b, lo2, hi2), lo2, hi2)


def _leg_lattice(length, step, grid1, grid2, a, b, d1_exact, d2_exact, width=2):
    """Both joints on their servo pulse grids: the pair among the (2 width)^2 pulses around the
    closed-form solution whose foot lands nearest the target (in metres, eqs. 1-3)."""
    def near(grid, d):
        hi = np.clip(np.searchsorted(grid, d), width, len(grid) - width)
        return grid[hi[:, None] + np.arange(-width, width)[None, :]]  # (P, 2 width)
    c1, c2 = near(grid1, d1_exact)[:, :, None], near(grid2, d2_exact)[:, None, :]
    err = np.hypot(a * np.cos(c1) + b * np.cos(c2) - length[:, None, None],  # eq. (1)
                   a * np.sin(c1) + b * np.sin(c2) - step[:, None, None])    # eq. (2) / (3)
    k = np.argmin(err.reshape(len(length), -1), axis=1)
    i, j = np.unravel_index(k, err.shape[1:])
    rows = np.arange(len(length))
    return c1[rows, i, 0], c2[rows, 0, j]


def inverse(pose, geometry: Geometry | None = None, method: str = "grid",
            servos: ServoCalibration | None = None) -> np.ndarray:
    """Joint angles (..., 4) [δ11, δ12, δ21, δ22] for poses (..., 4) [hip_z, alpha, stepp_diff_1, stepp_diff_2].

    method="grid": the paper's search (eqs. 6-11) of δ_i1 over every integer-µs pulse of the servo,
    δ_i2 from eq. (7)/(10): l_i (hence hip_z, alpha) is met exactly, stepp_diff_i to within the
    grid's quantization (δ_i1 within one pulse step of the analytic solution).
    method="grid-exhaustive": the same search evaluating every pulse for every pose (P x G arrays);
    "grid" gets the identical optimum from the two pulses bracketing the closed-form solution.
    method="lattice" (beyond the paper): both joints on their pulse grids, the pulse pair around the
    closed-form solution that puts the foot nearest its target: what the servos can actually do.
    method="analytic": the closed-form solution of the same equations.
    Raises UnreachableError (a ValueError) naming the pose index, leg and violated constraint.
    """
    g = geometry or load_geometry()
    exact, (l1, l2) = _check(pose, g)
    if method == "analytic":
        return exact
    if method not in ("grid", "grid-exhaustive", "lattice"):
        raise ValueError(f"method must be 'grid', 'grid-exhaustive', 'lattice' or 'analytic', got {method!r}")
    cal = servos or load_servos()
    pose = np.asarray(pose, dtype=float)
    flat = pose.reshape(-1, 4)
    ex = exact.reshape(-1, 4)
    out = np.empty(flat.shape)
    links = ((g.l11, g.l12), (g.l21, g.l22))
    for leg, length in enumerate((l1.reshape(-1), l2.reshape(-1))):
        j1, j2 = 2 * leg, 2 * leg + 1
        grid = cal.grid(j1)
        grid = grid[(grid >= g.lower[j1] - _TOL) & (grid <= g.upper[j1] + _TOL)]
        a, b = links[leg]
        if method == "lattice":
            grid2 = cal.grid(j2)
            grid2 = grid2[(grid2 >= g.lower[j2] - _TOL) & (grid2 <= g.upper[j2] + _TOL)]
            out[:, j1], out[:, j2] = _leg_lattice(length, flat[:, 2 + leg], grid, grid2, a, b, ex[:, j1], ex[:, j2])
            continue
        if method == "grid":
            d1, d2, ok = _leg_grid_bracketed(length, flat[:, 2 + leg], grid, a, b, g.lower[j2], g.upper[j2],
                                             ex[:, j1])
        else:
            d1, d2, ok = _leg_grid(length, flat[:, 2 + leg], grid, a, b, g.lower[j2], g.upper[j2])
        if not ok.all():
            k = int(np.argmin(ok))
            ix = tuple(int(v) for v in np.unravel_index(k, pose.shape[:-1]))
            raise UnreachableError(
                f"{_where(ix)}, leg {leg + 1} ({LEG_NAMES[leg]}): no servo pulse of delta{leg + 1}1 gives a "
                f"delta{leg + 1}2 inside its limits (l_{leg + 1} = {length[k]:.5f} m)", ix, leg + 1)
        out[:, j1], out[:, j2] = d1, d2
    return out.reshape(pose.shape)


def grid_step(servos: ServoCalibration | None = None) -> np.ndarray:
    """Angle of one pulse step (rad) per joint: the grid's quantization."""
    cal = servos or load_servos()
    return 1.0 / np.abs(cal.us_per_rad)
