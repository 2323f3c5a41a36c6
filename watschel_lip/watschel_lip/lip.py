"""3D Linear Inverted Pendulum (3D-LIP) and Kajita's walking pattern generation.

Pure library (no rclpy). Conventions follow Kajita et al., *Introduction to Humanoid
Robotics*, section 4.2 and the algorithm of Fig. 4.25, as used in section II-C of the
Watschel paper; ``docs/lip.md`` writes the equations out. SI units: m, s, m/s.

Every state is evaluated in closed form (no numerical integration anywhere).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from watschel_core.numbers import number

G = 9.81  # m/s^2, default gravity

# Accepted ranges of a plan (docs/lip.md, "Accepted ranges"). The LIP is scale-free: lengths count
# in CoM heights z_c, times in time constants T_c = sqrt(z_c / g), speeds in sqrt(g z_c).
RATIO_RANGE = (0.1, 10.0)  # T_sup / T_c: cosh(10) = 1.1e4 amplifies a CoM error within one step
LENGTH_MAX = 10.0          # z_c: |s_x|, |s_y| of a step and |com - foot| per axis (leg at atan(10) = 84°)
FOOT_MAX = 1000.0          # z_c: |foot| per axis, the plan frame near the walker
SPEED_MAX = 10.0           # sqrt(g z_c): |com_velocity| per axis (Froude number 100; walking ends near 0.5)
DEVIATION_MAX = 10.0       # max(largest step, z_c): |p*^(n) - p^(n)|, the correction modified placement makes


def _finite_scalar(name, value, *, positive=False, nonnegative=False):
    """A float through watschel_core.numbers.number(): 't_sup must be > 0, got -0.5'."""
    if isinstance(value, str):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if isinstance(value, np.generic):
        value = value.item()
    return number(value, name, low=0.0 if positive or nonnegative else None, low_open=positive)


def _finite_pair(name, value):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a pair of numbers (x, y), got {value!r}") from None
    if arr.shape != (2,):
        raise ValueError(f"{name} must be a pair (x, y), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def time_constant(z_c, g=G):
    """T_c = sqrt(z_c / g) of the LIP with CoM height z_c (docs/lip.md eq. L1); finite and > 0."""
    z_c = _finite_scalar("z_c", z_c, positive=True)
    g = _finite_scalar("g", g, positive=True)
    t_c = math.sqrt(z_c / g)
    if not 0.0 < t_c < math.inf:
        raise ValueError(f"z_c / g = {z_c:g} / {g:g} gives no finite time constant T_c = sqrt(z_c / g) > 0")
    return t_c


def lip_state(t, x_i, v_i, p, t_c):
    """Closed-form LIP state after time ``t`` on the support point ``p``.

    x(t) = (x_i - p) cosh(t/T_c) + T_c v_i sinh(t/T_c) + p,
    v(t) = (x_i - p)/T_c sinh(t/T_c) + v_i cosh(t/T_c)      (docs/lip.md eq. L2)

    Works per axis; all arguments broadcast (numpy). Returns (x, v).
    """
    t = np.asarray(t, dtype=float)
    ch = np.cosh(t / t_c)
    sh = np.sinh(t / t_c)
    dx = np.asarray(x_i, dtype=float) - p
    return dx * ch + t_c * v_i * sh + p, dx / t_c * sh + v_i * ch


def walk_primitive(s_next, n, t_sup, t_c):
    """Walk primitive of step n from the next target step s^(n+1) = (s_x, s_y).

    x̄ = s_x/2, ȳ = (-1)^n s_y/2; v̄x = (C+1)/(T_c S) x̄, v̄y = (C-1)/(T_c S) ȳ
    (docs/lip.md eq. L4). Returns (x̄, ȳ), (v̄x, v̄y).
    """
    c = math.cosh(t_sup / t_c)
    s = math.sinh(t_sup / t_c)
    x_bar = s_next[0] / 2.0
    y_bar = (-1) ** n * s_next[1] / 2.0
    return (np.array([x_bar, y_bar]),
            np.array([(c + 1.0) / (t_c * s) * x_bar, (c - 1.0) / (t_c * s) * y_bar]))


def modified_placement(x_d, v_d, x_i, v_i, t_sup, t_c, a, b):
    """Support point p* minimising a(x_d - x(T_sup))^2 + b(v_d - v(T_sup))^2.

    Closed form (docs/lip.md eq. L6):
    p* = -a(C-1)/D (x_d - C x_i - T_c S v_i) - b S/(T_c D) (v_d - S/T_c x_i - C v_i),
    D = a(C-1)^2 + b(S/T_c)^2. Per axis, broadcasts.
    """
    c = math.cosh(t_sup / t_c)
    s = math.sinh(t_sup / t_c)
    d = a * (c - 1.0) ** 2 + b * (s / t_c) ** 2
    return (-a * (c - 1.0) / d * (x_d - c * x_i - t_c * s * v_i)
            - b * s / (t_c * d) * (v_d - s / t_c * x_i - c * v_i))


@dataclass(frozen=True)
class LipSample:
    """A plan sampled in time. Arrays of shape (K,)."""

    t: np.ndarray        # s
    x: np.ndarray        # m, CoM
    y: np.ndarray
    z: np.ndarray        # = z_c
    vx: np.ndarray       # m/s
    vy: np.ndarray
    vz: np.ndarray       # = 0
    support: np.ndarray  # int, index n of the support placement p*^(n)


@dataclass(frozen=True)
class LipPlan:
    """Result of :func:`plan`.

    ``reference[n]`` = p^(n), ``modified[n]`` = p*^(n) for n = 0..N (shape (N+1, 2)).
    The support phase n (n = 0..N) lasts T_sup on p*^(n) and starts at
    ``switch_times[n] = n T_sup``; ``com[k]``/``com_velocity[k]`` are the CoM state at
    ``switch_times[k]`` for k = 0..N+1 (the last one ends the final phase on p*^(N)).
    ``target[n-1]``/``target_velocity[n-1]`` are the target state x_d, ẋ_d (eq. L5) the
    placement p*^(n) aims at for the end of phase n.
    """

    t_sup: float
    z_c: float
    g: float
    a: float
    b: float
    steps: np.ndarray           # (N, 2) target steps s^(1..N)
    reference: np.ndarray       # (N+1, 2)
    modified: np.ndarray        # (N+1, 2)
    target: np.ndarray          # (N, 2)
    target_velocity: np.ndarray  # (N, 2)
    switch_times: np.ndarray    # (N+2,)
    com: np.ndarray             # (N+2, 2)
    com_velocity: np.ndarray    # (N+2, 2)
    t_c: float = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "t_c", time_constant(self.z_c, self.g))

    @property
    def n_steps(self):
        return len(self.steps)

    @property
    def duration(self):
        """s, N+1 support phases."""
        return float(self.switch_times[-1])

    def state(self, t):
        """CoM (pos (...,2), vel (...,2), support index (...)) at times t in [0, duration]."""
        t = np.asarray(t, dtype=float)
        if np.any(~np.isfinite(t)) or np.any(t < 0.0) or np.any(t > self.duration + 1e-12):
            raise ValueError(f"t must lie in [0, {self.duration}] s")
        k = np.clip(np.floor(t / self.t_sup).astype(int), 0, self.n_steps)
        tau = t - self.switch_times[k]
        pos, vel = lip_state(tau[..., None], self.com[k], self.com_velocity[k],
                             self.modified[k], self.t_c)
        return pos, vel, k

    def sample(self, dt):
        """Sample the CoM every ``dt`` seconds from 0 to the end (inclusive)."""
        dt = _finite_scalar("dt", dt, positive=True)
        count = int(math.floor(self.duration / dt + 1e-9)) + 1
        t = np.arange(count) * dt
        pos, vel, k = self.state(t)
        return LipSample(t=t, x=pos[:, 0], y=pos[:, 1], z=np.full_like(t, self.z_c),
                         vx=vel[:, 0], vy=vel[:, 1], vz=np.zeros_like(t), support=k)

    def modified_steps(self):
        """Modified steps s*^(n) (N, 2) in the form of the target steps: differences of
        successive placements, with y signed like s_y (p_y^(n) = p_y^(n-1) - (-1)^n s_y^(n))."""
        diff = np.diff(self.modified, axis=0)
        sign = -((-1.0) ** np.arange(1, self.n_steps + 1))
        return np.column_stack([diff[:, 0], diff[:, 1] / sign])


def plan(step_x, step_y, t_sup, z_c, a=10.0, b=1.0, com=(0.0, 0.0), com_velocity=(0.0, 0.0),
         foot=(0.0, 0.0), g=G):
    """Kajita's walking pattern generation with modified foot placement (Fig. 4.25).

    step_x, step_y: target steps s^(1..N) (m); a scalar step_y (or step_x) is used for
    every step. t_sup: support time T_sup (s); z_c: CoM height (m); a, b: weights of the
    position and velocity error; com, com_velocity: initial CoM state; foot: the initial
    support point p^(0) = p*^(0). Returns a :class:`LipPlan`. ValueError naming the parameter and
    its accepted range (RATIO_RANGE, LENGTH_MAX, ...: docs/lip.md) for values outside them.
    """
    t_sup = _finite_scalar("t_sup", t_sup, positive=True)
    t_c = time_constant(z_c, g)
    z_c, g = float(z_c), float(g)
    a = _finite_scalar("a", a, nonnegative=True)
    b = _finite_scalar("b", b, nonnegative=True)
    if a == 0.0 and b == 0.0:
        raise ValueError("a and b are both 0: the foot placement cost would be undefined")
    steps = _steps(step_x, step_y)
    com = _finite_pair("com", com)
    com_velocity = _finite_pair("com_velocity", com_velocity)
    foot = _finite_pair("foot", foot)
    _check_ranges(t_sup, z_c, g, t_c, steps, com, com_velocity, foot)
    w = max(a, b)  # p* depends on a/b only (eq. L6): weights scaled to <= 1 cannot overflow D

    n_steps = len(steps)
    s_ext = np.vstack([steps, np.zeros((1, 2))])  # s^(N+1) = 0
    reference = np.empty((n_steps + 1, 2))
    modified = np.empty((n_steps + 1, 2))
    target = np.empty((n_steps, 2))
    target_velocity = np.empty((n_steps, 2))
    com_path = np.empty((n_steps + 2, 2))
    vel_path = np.empty((n_steps + 2, 2))
    reference[0] = modified[0] = foot            # Step 2: p^(0) = p*^(0) (initial support)
    com_path[0], vel_path[0] = com, com_velocity
    x, v = com, com_velocity
    for n in range(1, n_steps + 1):
        x, v = lip_state(t_sup, x, v, modified[n - 1], t_c)  # Steps 3-4, eq. L2
        com_path[n], vel_path[n] = x, v
        s_n = s_ext[n - 1]
        # Step 5, eq. L3: p^(n) = p^(n-1) + (s_x^(n), -(-1)^n s_y^(n))
        reference[n] = reference[n - 1] + (s_n[0], -((-1) ** n) * s_n[1])
        bar, v_bar = walk_primitive(s_ext[n], n, t_sup, t_c)  # Step 6, eq. L4
        target[n - 1] = reference[n] + bar                   # Step 7, eq. L5
        target_velocity[n - 1] = v_bar
        modified[n] = modified_placement(target[n - 1], v_bar, x, v, t_sup, t_c, a / w, b / w)  # Step 8, L6
    com_path[-1], vel_path[-1] = lip_state(t_sup, x, v, modified[-1], t_c)  # final phase
    result = LipPlan(t_sup=t_sup, z_c=z_c, g=g, a=a, b=b, steps=steps, reference=reference,
                     modified=modified, target=target, target_velocity=target_velocity,
                     switch_times=np.arange(n_steps + 2) * t_sup, com=com_path,
                     com_velocity=vel_path)
    _check_divergence(result)
    return result


def _check_ranges(t_sup, z_c, g, t_c, steps, com, com_velocity, foot):
    """The accepted ranges of docs/lip.md: ValueError naming the parameter and its range."""
    lo, hi = RATIO_RANGE
    if not lo <= t_sup / t_c <= hi:
        raise ValueError(f"t_sup must be in [{lo * t_c:.4g}, {hi * t_c:.4g}] s ({lo:g} to {hi:g} time constants "
                         f"T_c = sqrt(z_c / g) = {t_c:.4g} s for z_c = {z_c:g}, g = {g:g}), got {t_sup:g}")
    limits = (("step_x", steps[:, 0], LENGTH_MAX * z_c, "z_c"), ("step_y", steps[:, 1], LENGTH_MAX * z_c, "z_c"),
              ("com - foot", com - foot, LENGTH_MAX * z_c, "z_c"), ("foot", foot, FOOT_MAX * z_c, "z_c"),
              ("com_velocity", com_velocity, SPEED_MAX * math.sqrt(g * z_c), "sqrt(g z_c)"))
    for name, values, bound, unit in limits:
        worst = float(np.abs(values).max())
        if not worst <= bound:
            factor = bound / (z_c if unit == "z_c" else math.sqrt(g * z_c))
            raise ValueError(f"{name} must lie within +-{bound:.4g} ({factor:g} {unit}) per axis, got {worst:g}")


def _check_divergence(p: "LipPlan") -> None:
    """Modified placement corrects small deviations: a p*^(n) more than DEVIATION_MAX x max(largest
    step, z_c) from its target p^(n) means the initial CoM state does not suit T_sup (the LIP diverges)."""
    scale = max(float(np.hypot(*p.steps.T).max()), p.z_c)
    dev = np.hypot(*(p.modified - p.reference).T)
    finite = np.all(np.isfinite(p.modified)) and np.all(np.isfinite(p.com)) and np.all(np.isfinite(p.com_velocity))
    if finite and dev.max() <= DEVIATION_MAX * scale:
        return
    n = int(np.argmax(np.where(np.isfinite(dev), dev, np.inf)))
    raise ValueError(
        f"the plan diverges: p*^({n}) lies {dev[n]:.3g} from its target p^({n}), more than {DEVIATION_MAX:g} x "
        f"max(largest step, z_c) = {DEVIATION_MAX * scale:.3g}: the initial CoM state (com, com_velocity) does not "
        f"suit t_sup = {p.t_sup:g} s (T_sup/T_c = {p.t_sup / p.t_c:.3g}); choose t_sup or com_velocity closer to "
        f"a walk primitive")


def _steps(step_x, step_y):
    arrays = []
    for name, value in (("step_x", step_x), ("step_y", step_y)):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"{name} must be a list of numbers, got {value!r}") from None
        if arr.ndim > 1:
            raise ValueError(f"{name} must be a list of numbers, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {arr.tolist()}")
        arrays.append(arr)
    sx, sy = arrays
    if sx.ndim == 0 and sy.ndim == 0:
        raise ValueError("step_x and step_y are both scalars: give a list of N target steps")
    if sx.ndim == 0:
        sx = np.full(sy.shape, float(sx))
    if sy.ndim == 0:
        sy = np.full(sx.shape, float(sy))
    if sx.shape != sy.shape:
        raise ValueError(f"step_x has {sx.size} steps but step_y has {sy.size}: "
                         "the step lists must have the same length")
    if sx.size == 0:
        raise ValueError("step_x and step_y are empty: give at least one target step")
    return np.column_stack([sx, sy])
