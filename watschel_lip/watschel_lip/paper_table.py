"""The paper's table of modified steps (section II-C) against Kajita's algorithm: how close it gets.

The paper reports s_x*, s_y* of its walk (config/lip_paper.yaml, `reported.*`) but not T_sup.
`grid()` plans the walk over support times T_sup and weight ratios a/b and compares the modified
steps with the reported ones step by step; `fit()` picks the best T_sup (and a/b). `VARIANTS` are
readings of Fig. 4.25 that differ from the textbook (a missing phase, an index shift, a sign, an
integrator, a weighting, a formula), planned with the closed-form pieces of `watschel_lip.lip`, to
see which reproduces the paper's x column; `initial_state_fit()` bounds what any other initial CoM x
state could do. `report()` prints it all (`watschel-lip CONFIG --fit`; docs/lip.md discusses it).
Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import LipConfig
from .lip import lip_state, modified_placement, next_step, time_constant, walk_primitive

COLUMNS = ("x", "y", "xy")     # fit s_x* alone, s_y* alone, or both (sum of the squared residuals)
TAU_GRID = (0.2, 5.0, 0.01)     # T_sup / T_c: from, to, step
RATIO_GRID = (-3.0, 3.0, 0.05)  # log10(a/b): from, to, step


@dataclass(frozen=True)
class Variant:
    """One reading of Fig. 4.25; the defaults are the textbook's (watschel_lip.lip.plan)."""

    name: str
    why: str = ""
    first_phase: bool = True        # False: no support phase on p^(0), p*^(1) from the initial state
    primitive: str = "next"         # "same": the primitive of phase n from s^(n), not s^(n+1)
    euler_substeps: int = 0         # > 0: explicit Euler, this many steps per phase (0: closed form)
    g: float | None = None          # gravity of the variant (None: the file's)
    velocity_sign: tuple = (1.0, 1.0)  # factors on the initial CoM velocity (x, y)
    x_speed_c_minus_1: bool = False  # the x primitive speed with y's factor (C-1)/(T_c S)
    unit_free_weights: bool = False  # cost a (Δx/z_c)^2 + b (T_c Δẋ/z_c)^2: a/b acts as a/(b T_c^2)


TEXTBOOK = Variant("textbook (Fig. 4.25)", "watschel_lip.lip.plan")
VARIANTS = (
    TEXTBOOK,
    Variant("no phase on p^(0)", "p*^(1) computed from the initial state at t = 0 (no Step 3 first); "
            "the initial y velocity then points at p^(1), as the paper's 1.33 read in the textbook's "
            "sign convention", first_phase=False, velocity_sign=(1.0, -1.0)),
    Variant("explicit Euler, 100 substeps, g = 9.8", "as public Python planners integrate",
            euler_substeps=100, g=9.8),
    Variant("primitive from s^(n)", "index shift: x̄^(n) = s_x^(n)/2, ȳ^(n) = (-1)^n s_y^(n)/2",
            primitive="same"),
    Variant("initial x velocity -0.04", "sign of the paper's 0.04", velocity_sign=(-1.0, 1.0)),
    Variant("x speed (C-1)/(T_c S)", "the y primitive's speed factor used for x",
            x_speed_c_minus_1=True),
    Variant("unit-free weights", "errors in z_c and T_c: a (Δx/z_c)^2 + b (T_c Δẋ/z_c)^2",
            unit_free_weights=True),
)


def _integrate(x, v, p, t_sup, t_c, substeps):
    """The LIP for T_sup on p: closed form (eq. L2) or explicit Euler with `substeps` steps."""
    if not substeps:
        return lip_state(t_sup, x, v, p, t_c)
    h, w2 = t_sup / substeps, 1.0 / t_c ** 2
    for _ in range(substeps):
        x, v = x + v * h, v + w2 * (x - p) * h
    return x, v


def variant_steps(cfg: LipConfig, variant: Variant, t_sup: float, ratios, com=None,
                  com_velocity=None) -> np.ndarray:
    """Modified steps s* (R, N, 2) of cfg's walk as `variant` plans it at support time t_sup, for every
    weight ratio a/b in `ratios` (R,); com, com_velocity replace the file's initial state. Steps where
    the variant overflows are NaN or inf. The textbook variant gives lip.plan's modified_steps()."""
    t_c = time_constant(cfg.z_c, variant.g or cfg.g)
    ratio = np.asarray(ratios, dtype=float)[:, None]
    if variant.unit_free_weights:
        ratio = ratio / t_c ** 2
    w = np.maximum(ratio, 1.0)  # as lip.plan: the weights scaled to max(a, b) = 1
    a, b = ratio / w, 1.0 / w
    steps = np.column_stack([cfg.step_x, cfg.step_y])
    s_ext = next_step(steps, cfg.stop_at_end)
    shape = (len(ratio), 2)
    x = np.broadcast_to(np.asarray(cfg.com if com is None else com, float), shape)
    v = np.broadcast_to(np.asarray(cfg.com_velocity if com_velocity is None else com_velocity, float)
                        * np.asarray(variant.velocity_sign), shape)
    ref = np.asarray(cfg.foot, dtype=float)
    placed = [np.broadcast_to(ref, shape)]
    c = np.cosh(t_sup / t_c)
    with np.errstate(over="ignore", invalid="ignore"):
        for n in range(1, len(steps) + 1):
            if variant.first_phase or n > 1:
                x, v = _integrate(x, v, placed[-1], t_sup, t_c, variant.euler_substeps)
            ref = ref + (s_ext[n - 1, 0], -((-1) ** n) * s_ext[n - 1, 1])          # eq. L3
            bar, v_bar = walk_primitive(s_ext[n if variant.primitive == "next" else n - 1], n,
                                        t_sup, t_c)                                 # eq. L4
            if variant.x_speed_c_minus_1:
                v_bar = v_bar * ((c - 1.0) / (c + 1.0), 1.0)
            placed.append(modified_placement(ref + bar, v_bar, x, v, t_sup, t_c, a, b))  # L5, L6
        diff = np.diff(np.stack(placed, axis=1), axis=1)
    sign = -((-1.0) ** np.arange(1, len(steps) + 1))  # y signed like s_y, as LipPlan.modified_steps
    return np.stack([diff[..., 0], diff[..., 1] / sign], axis=-1)


@dataclass(frozen=True)
class Fit:
    """A plan's modified steps against the reported ones."""

    variant: str
    t_sup: float          # s
    ratio: float          # a/b
    steps: np.ndarray     # (N, 2) s_x*, s_y*
    residual: np.ndarray  # (N, 2) steps - reported

    @property
    def rms(self):
        """(RMS of the s_x* residuals, RMS of the s_y* residuals)."""
        return tuple(float(np.sqrt(np.mean(self.residual[:, k] ** 2))) for k in (0, 1))


def reported(cfg: LipConfig) -> np.ndarray:
    """The publication's modified steps (N, 2) of the file; ValueError when it has none."""
    if not (cfg.reported_step_x and cfg.reported_step_y):
        raise ValueError(f"{cfg.source or 'parameters'}: no reported modified steps to compare "
                         "(reported.step_x_modified, reported.step_y_modified)")
    return np.column_stack([cfg.reported_step_x, cfg.reported_step_y])


def default_grid(cfg: LipConfig):
    """(T_sup values, a/b values): T_sup / T_c over TAU_GRID, a/b the file's first, then RATIO_GRID."""
    t_c = time_constant(cfg.z_c, cfg.g)
    t_sups = t_c * np.arange(TAU_GRID[0], TAU_GRID[1] + TAU_GRID[2] / 2, TAU_GRID[2])
    logs = np.arange(RATIO_GRID[0], RATIO_GRID[1] + RATIO_GRID[2] / 2, RATIO_GRID[2])
    ratio = cfg.a / cfg.b if cfg.b else np.inf
    return t_sups, np.concatenate([[ratio], 10.0 ** logs])


def grid(cfg: LipConfig, variant: Variant = TEXTBOOK, t_sups=None, ratios=None):
    """Modified steps (T, R, N, 2) over t_sups x ratios (default_grid) and the RMS residuals (T, R, 2)
    of s_x* and s_y* against the reported steps (inf where the plan overflows)."""
    default_t, default_r = default_grid(cfg)
    t_sups = default_t if t_sups is None else np.asarray(t_sups, float)
    ratios = default_r if ratios is None else np.asarray(ratios, float)
    steps = np.stack([variant_steps(cfg, variant, t, ratios) for t in t_sups])
    with np.errstate(over="ignore", invalid="ignore"):
        rms = np.sqrt(np.mean((steps - reported(cfg)) ** 2, axis=2))
    return t_sups, ratios, steps, np.where(np.isfinite(rms), rms, np.inf)


def fit(cfg: LipConfig, variant: Variant = TEXTBOOK, column: str = "xy", free_ratio: bool = False,
        t_sups=None, ratios=None) -> Fit:
    """The T_sup (and with free_ratio the a/b; else the file's a/b) whose plan fits the reported
    `column` (COLUMNS) best."""
    if column not in COLUMNS:
        raise ValueError(f"column must be one of {', '.join(COLUMNS)}, got {column!r}")
    t_sups, ratios, steps, rms = grid(cfg, variant, t_sups, ratios)
    cost = {"x": rms[..., 0] ** 2, "y": rms[..., 1] ** 2, "xy": (rms ** 2).sum(axis=-1)}[column]
    if not free_ratio:
        cost = cost[:, :1]
    i, j = np.unravel_index(np.argmin(cost), cost.shape)
    return Fit(variant.name, float(t_sups[i]), float(ratios[j]), steps[i, j],
               steps[i, j] - reported(cfg))


def initial_state_fit(cfg: LipConfig, t_sups=None, ratios=None):
    """The initial CoM x state (x0, ẋ0) that brings the textbook's s_x* closest to the reported column,
    for every T_sup and a/b of the grid: s_x* is affine in (x0, ẋ0), so least squares per grid point.
    Returns (Fit, (x0, ẋ0)) of the best grid point: the best any other initial x state can do."""
    default_t, default_r = default_grid(cfg)
    t_sups = default_t if t_sups is None else np.asarray(t_sups, float)
    ratios = default_r if ratios is None else np.asarray(ratios, float)
    target = reported(cfg)[:, 0]
    com_y, vel_y = cfg.com[1], cfg.com_velocity[1]
    best = None
    for t in t_sups:
        base, at_x, at_v = (variant_steps(cfg, TEXTBOOK, t, ratios, com=(x0, com_y), com_velocity=(v0, vel_y))
                            [..., 0] for x0, v0 in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)))
        design = np.stack([at_x - base, at_v - base], axis=-1)                      # (R, N, 2)
        if not np.all(np.isfinite(design)) or not np.all(np.isfinite(base)):
            continue
        state = np.einsum("rij,rj->ri", np.linalg.pinv(design), target - base)     # (R, 2)
        res = base + np.einsum("rij,rj->ri", design, state) - target
        k = int(np.argmin((res ** 2).sum(axis=1)))
        if best is None or (res[k] ** 2).sum() < best[0]:
            best = ((res[k] ** 2).sum(), t, ratios[k], state[k], res[k])
    _, t, ratio, state, res = best
    steps = variant_steps(cfg, TEXTBOOK, t, [ratio], com=(state[0], com_y),
                          com_velocity=(state[1], vel_y))[0]
    fitted = Fit("textbook, free initial x state", float(t), float(ratio), steps, steps - reported(cfg))
    return fitted, (float(state[0]), float(state[1]))


def _values(values) -> str:
    return " ".join(f"{v:+7.3f}" for v in values)


def _fit_line(label: str, f: Fit) -> str:
    rx, ry = f.rms
    return (f"  {label:<48} {f.t_sup:7.4f} {f.ratio:7.3g} {rx:7.4f} {ry:7.4f}   "
            f"{_values(f.residual[:, 0])}   {_values(f.residual[:, 1])}")


def report(cfg: LipConfig, variants=VARIANTS) -> str:
    """The comparison as text: residuals at the file's T_sup, the best T_sup per column (a/b the file's
    and free), every variant's best fit of the x column, and the free-initial-state bound."""
    rep = reported(cfg)
    t_sups, ratios = default_grid(cfg)
    head = (f"{'':50} {'T_sup':>7} {'a/b':>7} {'rms x':>7} {'rms y':>7}   "
            f"{'s_x* - paper, n = 1..' + str(len(rep)):<{8 * len(rep)}}   s_y* - paper")
    at_file = Fit("file", cfg.t_sup, cfg.a / cfg.b if cfg.b else np.inf,
                  cfg.plan().modified_steps(), cfg.plan().modified_steps() - rep)
    lines = [f"The paper's modified steps against the plan of {cfg.source or 'the parameters'} "
             f"(last step: {'stop' if cfg.stop_at_end else 'walk on'})",
             f"  paper s_x* {_values(rep[:, 0])}", f"  paper s_y* {_values(rep[:, 1])}",
             f"  plan  s_x* {_values(at_file.steps[:, 0])}   (the file's T_sup)",
             f"  plan  s_y* {_values(at_file.steps[:, 1])}",
             f"T_sup over {t_sups[0]:.4f}..{t_sups[-1]:.4f} s (T_sup/T_c {TAU_GRID[0]:g}..{TAU_GRID[1]:g} "
             f"step {TAU_GRID[2]:g}), a/b the file's or free over 10^{RATIO_GRID[0]:g}..10^{RATIO_GRID[1]:g}; "
             "residuals = plan - paper", head, _fit_line("the file's T_sup", at_file)]
    for free in (False, True):
        for column in COLUMNS:
            label = f"textbook, best for {column}{', a/b free' if free else ''}"
            lines.append(_fit_line(label, fit(cfg, TEXTBOOK, column, free, t_sups, ratios)))
    lines.append("Readings of Fig. 4.25, each at its T_sup (and a/b) fitting the x column best:")
    for variant in variants:
        t, r, steps, rms = grid(cfg, variant, t_sups, ratios)
        for free in (False, True):
            cost = rms[..., 0] if free else rms[:, :1, 0]
            i, j = np.unravel_index(np.argmin(cost), cost.shape)
            f = Fit(variant.name, float(t[i]), float(r[j]), steps[i, j], steps[i, j] - rep)
            lines.append(_fit_line(variant.name + (", a/b free" if free else ""), f))
    bound, (x0, v0) = initial_state_fit(cfg, t_sups, ratios)
    lines.append(f"Any initial CoM x state (textbook; x0 = {x0:.3f}, ẋ0 = {v0:.3f} fit best):")
    lines.append(_fit_line("free (x0, ẋ0), T_sup, a/b", bound))
    return "\n".join(lines)
