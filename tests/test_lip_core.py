"""watschel_lip.lip: closed-form 3D-LIP and Kajita's walking pattern generation."""
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from conftest import ROOT
from watschel_lip.config import load_config
from watschel_lip.lip import lip_state, modified_placement, plan, time_constant, walk_primitive

KAJITA = dict(step_x=[0.0, 0.3, 0.3, 0.3, 0.0], step_y=0.2, t_sup=0.8, z_c=0.8, a=10.0, b=1.0)


def _ode_end(x0, v0, p, z_c, t, g=9.81):
    """Independent reference: integrate ẍ = g/z_c (x - p) numerically."""
    sol = solve_ivp(lambda _, s: [s[1], g / z_c * (s[0] - p)], (0.0, t), [x0, v0],
                    method="DOP853", rtol=1e-13, atol=1e-13)
    return sol.y[0, -1], sol.y[1, -1]


@pytest.mark.parametrize("x0, v0, p, z_c, t", [
    (0.0, 0.5, 0.1, 0.8, 0.8),
    (-0.15, 0.593, 0.0, 0.8, 0.4),
    (0.3, -1.2, 0.25, 1.0, 0.53),
    (0.02, 0.0, -0.01, 0.08, 0.2),
])
def test_closed_form_matches_numerical_integration(x0, v0, p, z_c, t):
    t_c = time_constant(z_c)
    x, v = lip_state(t, x0, v0, p, t_c)
    x_ref, v_ref = _ode_end(x0, v0, p, z_c, t)
    assert x == pytest.approx(x_ref, abs=1e-9)
    assert v == pytest.approx(v_ref, abs=1e-9)


def test_plan_phases_match_numerical_integration():
    """Every support phase of a full plan against solve_ivp from the previous switch state."""
    res = plan(**KAJITA)
    for n in range(res.n_steps + 1):
        for axis in (0, 1):
            x, v = _ode_end(res.com[n, axis], res.com_velocity[n, axis], res.modified[n, axis],
                            res.z_c, res.t_sup)
            assert res.com[n + 1, axis] == pytest.approx(x, abs=1e-9)
            assert res.com_velocity[n + 1, axis] == pytest.approx(v, abs=1e-9)


def test_walk_primitive_is_symmetric():
    """Starting at (-x̄, ȳ) with (v̄x, -v̄y) ends at (x̄, ȳ) with (v̄x, v̄y) after T_sup."""
    t_c = time_constant(0.8)
    bar, vbar = walk_primitive((0.3, 0.2), 1, 0.8, t_c)
    assert bar == pytest.approx([0.15, -0.1])
    x, vx = lip_state(0.8, -bar[0], vbar[0], 0.0, t_c)
    y, vy = lip_state(0.8, bar[1], -vbar[1], 0.0, t_c)
    assert (x, vx) == pytest.approx((bar[0], vbar[0]), abs=1e-12)
    assert (y, vy) == pytest.approx((bar[1], vbar[1]), abs=1e-12)
    assert walk_primitive((0.3, 0.2), 2, 0.8, t_c)[0][1] == pytest.approx(0.1)


def test_modified_placement_minimises_the_cost():
    t_c, t_sup, a, b = time_constant(0.8), 0.8, 10.0, 1.0
    x_d, v_d, x_i, v_i = 0.2, 0.25, 0.0, 0.5
    p = modified_placement(x_d, v_d, x_i, v_i, t_sup, t_c, a, b)

    def cost(q):
        x, v = lip_state(t_sup, x_i, v_i, q, t_c)
        return a * (x_d - x) ** 2 + b * (v_d - v) ** 2

    grid = np.linspace(p - 0.05, p + 0.05, 20001)
    assert grid[np.argmin(cost(grid))] == pytest.approx(p, abs=1e-5)
    assert cost(p) <= cost(p + 1e-6) and cost(p) <= cost(p - 1e-6)


def test_reference_placements_follow_kajita_convention():
    res = plan(**KAJITA)
    expected = [[0, 0], [0, 0.2], [0.3, 0], [0.6, 0.2], [0.9, 0], [0.9, 0.2]]
    np.testing.assert_allclose(res.reference, expected, atol=1e-15)
    assert res.reference.shape == res.modified.shape == (6, 2)
    np.testing.assert_array_equal(res.modified[0], res.reference[0])


def test_walk_on_a_primitive_with_constant_steps_keeps_the_reference():
    """Start exactly on the walk primitive of s^(1): every placement but the stopping one
    (s^(N+1) = 0 changes its target) equals the reference."""
    t_sup, z_c, sx, sy = 0.7, 0.9, 0.25, 0.18
    t_c = time_constant(z_c)
    bar, vbar = walk_primitive((sx, sy), 0, t_sup, t_c)
    res = plan([sx] * 6, [sy] * 6, t_sup, z_c, a=10.0, b=1.0, com=(-bar[0], bar[1]),
               com_velocity=(vbar[0], -vbar[1]), foot=(0.0, 0.0))
    np.testing.assert_allclose(res.modified[:-1], res.reference[:-1], atol=1e-12)
    assert np.abs(res.modified[-1] - res.reference[-1]).max() > 1e-3
    np.testing.assert_allclose(res.modified_steps()[:-1], [[sx, sy]] * 5, atol=1e-12)


def test_large_a_tracks_target_position_and_large_b_target_velocity():
    res_a = plan(**{**KAJITA, "a": 1e12, "b": 1.0})
    res_b = plan(**{**KAJITA, "a": 1.0, "b": 1e12})
    # target[n-1] is the aim of p*^(n) for the end of phase n, i.e. the state com[n+1].
    np.testing.assert_allclose(res_a.com[2:], res_a.target, atol=1e-9)
    np.testing.assert_allclose(res_b.com_velocity[2:], res_b.target_velocity, atol=1e-9)
    # ... and not the other one (the two cannot both be met with one free placement).
    assert np.abs(res_a.com_velocity[2:] - res_a.target_velocity).max() > 1e-2
    assert np.abs(res_b.com[2:] - res_b.target).max() > 1e-2


def test_com_continuous_at_every_switch():
    res = plan(**KAJITA)
    eps = 1e-9
    for n in range(1, res.n_steps + 1):
        t = res.switch_times[n]
        before, vb, kb = res.state(np.array([t - eps]))
        after, va, ka = res.state(np.array([t]))
        assert kb[0] == n - 1 and ka[0] == n
        np.testing.assert_allclose(before[0], after[0], atol=1e-8)
        np.testing.assert_allclose(vb[0], va[0], atol=1e-7)
        np.testing.assert_allclose(after[0], res.com[n], atol=1e-15)
    s = res.sample(0.001)
    assert s.t[0] == 0.0 and s.t[-1] == pytest.approx(res.duration)
    steps = np.hypot(np.diff(s.x), np.diff(s.y))
    assert steps.max() < 1.01 * 0.001 * np.hypot(s.vx, s.vy).max()
    np.testing.assert_array_equal(s.z, 0.8)
    np.testing.assert_array_equal(np.unique(s.support), np.arange(6))


def test_kajita_textbook_example_places_feet_near_targets():
    res = plan(**KAJITA)
    err = np.abs(res.modified - res.reference)
    # From the second step on the modified placements stay within 4 cm of the targets.
    assert err[2:].max() < 0.04
    # The first one must move: the CoM starts at rest over p^(0), without the sway the
    # target primitive expects, and p*^(1) is pulled back under the CoM (about 0.2 m in y).
    assert err[1, 1] > 0.15
    # The walk ends near the last placement, nearly at rest.
    assert np.abs(res.com[-1] - res.modified[-1]).max() < 0.05
    assert np.abs(res.com_velocity[-1, 0]) < 0.05


def test_sample_matches_closed_form_within_a_phase():
    res = plan(**KAJITA)
    s = res.sample(0.01)
    i = 250  # t = 2.5 s, phase 3
    n = s.support[i]
    assert n == 3
    x, vx = lip_state(s.t[i] - 3 * 0.8, res.com[3, 0], res.com_velocity[3, 0], res.modified[3, 0],
                      res.t_c)
    assert (s.x[i], s.vx[i]) == pytest.approx((x, vx), abs=1e-12)


@pytest.mark.parametrize("kwargs, words", [
    ({"t_sup": 0.0}, "t_sup must be > 0"),
    ({"t_sup": -0.5}, "t_sup must be > 0"),
    ({"z_c": 0.0}, "z_c must be > 0"),
    ({"z_c": float("nan")}, "z_c must be a finite number > 0, got nan"),
    ({"a": -1.0}, "a must be >= 0"),
    ({"b": -0.1}, "b must be >= 0"),
    ({"a": 0.0, "b": 0.0}, "a and b are both 0"),
    ({"step_x": [0.0, 0.3]}, "step_x has 2 steps but step_y has 5"),
    ({"step_y": [0.2, float("nan"), 0.2, 0.2, 0.2]}, "step_y must be finite"),
    ({"step_x": [], "step_y": []}, "empty"),
    ({"com": (0.0, float("nan"))}, "com must be finite"),
    ({"com_velocity": (0.0,)}, "com_velocity must be a pair"),
    ({"foot": "here"}, "foot must be a pair"),
    ({"g": 0.0}, "g must be > 0"),
    ({"t_sup": "fast"}, "t_sup must be a number"),
])
def test_bad_parameters_rejected(kwargs, words):
    args = dict(KAJITA, step_y=[0.2] * 5)
    args.update(kwargs)
    with pytest.raises(ValueError, match=words):
        plan(**args)


def test_sample_rejects_bad_dt_and_state_rejects_times_outside():
    res = plan(**KAJITA)
    for dt in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="dt"):
            res.sample(dt)
    with pytest.raises(ValueError, match="t must lie in"):
        res.state([res.duration + 1.0])


def test_t_c_and_duration():
    res = plan(**KAJITA)
    assert res.t_c == pytest.approx(math.sqrt(0.8 / 9.81))
    assert res.duration == pytest.approx(6 * 0.8)


# --- accepted ranges (docs/lip.md; issue 12 item 10) ---------------------------------------------

@pytest.mark.parametrize("kwargs, words", [
    ({"t_sup": 300.0}, r"t_sup must be in \[0.02856, 2.856\] s \(0.1 to 10 time constants"),
    ({"t_sup": 0.02}, r"t_sup must be in \[0.02856, 2.856\] s"),
    ({"t_sup": 1e-300}, "t_sup must be in"),
    ({"z_c": 1e300, "g": 1e-300}, "no finite time constant"),
    ({"z_c": 1e-300, "g": 1e300}, "no finite time constant"),
    ({"step_x": [0.0, 9.0, 0.3, 0.3, 0.0]}, r"step_x must lie within \+-8 \(10 z_c\) per axis, got 9"),
    ({"step_y": 1e300}, "step_y must lie within"),
    ({"com": (100.0, 0.0)}, "com - foot must lie within"),
    ({"foot": (1e4, 0.0), "com": (1e4, 0.0)}, r"foot must lie within \+-800 \(1000 z_c\)"),
    ({"com_velocity": (0.0, 1e3)}, r"com_velocity must lie within \+-28.01 \(10 sqrt\(g z_c\)\)"),
    ({"t_sup": 0.03}, r"the plan diverges: p\*\^\(1\) lies"),
    ({"a": 1e308}, None), ({"b": 1e308, "a": 5e-324}, None),  # weights scaled: no overflow in D
])
def test_values_outside_the_accepted_ranges_are_named(kwargs, words):
    args = dict(KAJITA, step_y=[0.2] * 5)
    args.update(kwargs)
    if words is None:
        res = plan(**args)
        assert np.all(np.isfinite(res.modified)) and np.all(np.isfinite(res.com))
        return
    with pytest.raises(ValueError, match=words):
        plan(**args)


def test_paper_example_diverges_far_from_its_t_sup():
    """The paper's initial velocity fits its own T_sup: 10 T_c later the CoM has run 4.4e3 units away."""
    cfg = load_config(ROOT / "config/lip_paper.yaml")
    with pytest.raises(ValueError, match=r"the plan diverges: p\*\^\(1\) lies 4.42e\+03"):
        cfg.with_values(t_sup=10 * time_constant(cfg.z_c, cfg.g) * 0.9999999)


_finite = st.floats(allow_nan=True, allow_infinity=True)
_any = st.one_of(_finite, st.integers(-10**400, 10**400), st.text(max_size=3), st.none())


@settings(max_examples=300, deadline=None)
@given(t_sup=_any, z_c=_any, g=_any, a=_any, b=_any, sx=st.lists(_finite, min_size=1, max_size=6),
       vx=_finite, foot=_finite)
def test_any_input_gives_a_finite_plan_or_one_value_error(t_sup, z_c, g, a, b, sx, vx, foot):
    """Hostile inputs: a plan whose numbers are all finite and bounded, or a ValueError; nothing else,
    and no numpy warning (they are errors here)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            res = plan(sx, [0.2] * len(sx), t_sup, z_c, a=a, b=b, com_velocity=(vx, 0.0), foot=(foot, 0.0),
                       com=(foot, 0.0), g=g)
        except ValueError as e:
            assert "\n" not in str(e) and len(str(e)) < 600
            return
    scale = max(np.hypot(*res.steps.T).max(), res.z_c)
    assert np.all(np.isfinite(res.modified)) and np.all(np.isfinite(res.com_velocity))
    assert np.abs(res.modified - res.reference).max() <= 10 * scale * 1.0000001
    assert 0.1 <= res.t_sup / res.t_c <= 10.0
