"""watschel_ik: forward kinematics (eqs. 1-5), grid and analytic inverse (eqs. 6-11), pulses, CLI."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from watschel_core.config import ConfigError, load_geometry, load_servos
from watschel_ik.kinematics import UnreachableError, forward, grid_step, inverse

QUARTER = math.pi / 4


def frontal_construction(deltas, g):
    """Independent check of eqs. 4-5: stand the robot on its right foot, tilt the rigid hip+legs by
    alpha about x, and return (height of the left foot, height of the hip centre)."""
    d11, d12, d21, d22 = deltas
    l1 = g.l11 * math.cos(d11) + g.l12 * math.cos(d12)
    l2 = g.l21 * math.cos(d21) + g.l22 * math.cos(d22)
    alpha = forward(deltas, g)[1]
    c, s = math.cos(alpha), math.sin(alpha)
    # body frame (y along hip bar right->left, z along the legs, up); rotate by alpha about +x
    rot = lambda y, z: (c * y - s * z, s * y + c * z)  # noqa: E731
    right_foot = rot(0.0, 0.0)
    left_foot = rot(g.l3, l1 - l2)     # left hip end at (l3, l1), foot l2 below it
    hip_centre = rot(g.l3 / 2, l1)
    assert right_foot == (0.0, 0.0)
    return left_foot[1], hip_centre[1]


def test_forward_hand_computed(geometry):
    g = geometry
    # straight legs: l1 = l2 = 0.1 m, level hip, feet under the hip ends
    np.testing.assert_allclose(forward([0, 0, 0, 0], g), [0.1, 0.0, 0.0, 0.0], atol=1e-15)
    # both legs folded symmetric: l = 2 * 0.05 cos 45 deg, stepp_diff = 0
    np.testing.assert_allclose(forward([-QUARTER, QUARTER, -QUARTER, QUARTER], g),
                               [0.1 * math.cos(QUARTER), 0.0, 0.0, 0.0], atol=1e-15)
    # right upper link swung forward 45 deg (the knee ahead), lower vertical: l1 = 0.05 (1 + cos 45),
    # stepp_diff_1 = hip end x - foot x = -0.05 sin 45 (the foot ahead)
    p = forward([-QUARTER, 0, 0, 0], g)
    l1 = 0.05 * (1 + math.sqrt(0.5))
    assert p[2] == pytest.approx(-0.05 * math.sqrt(0.5), abs=1e-15)
    assert p[3] == pytest.approx(0.0, abs=1e-15)
    assert p[1] == pytest.approx(math.atan((0.1 - l1) / 0.07), abs=1e-15)  # left longer: alpha > 0, lean right
    assert p[1] > 0


@pytest.mark.parametrize("seed", range(5))
def test_forward_matches_frontal_construction(geometry, seed):
    rng = np.random.default_rng(seed)
    d = rng.uniform(geometry.lower, geometry.upper)
    left_foot_z, hip_z = frontal_construction(d, geometry)
    assert left_foot_z == pytest.approx(0.0, abs=1e-15)  # eq. (4): both feet on the ground
    assert forward(d, geometry)[0] == pytest.approx(hip_z, abs=1e-15)  # eq. (5)


def test_analytic_recovers_random_joints(geometry):
    rng = np.random.default_rng(1)
    d = rng.uniform(geometry.lower, geometry.upper, size=(20000, 4))
    np.testing.assert_allclose(inverse(forward(d, geometry), geometry, "analytic"), d, atol=1e-9, rtol=0)


def ds_dd1(d1, d2, a):
    """d stepp_diff / d delta_i1 along the curve of constant leg length (the eq. 7 constraint)."""
    return a * np.sin(d2 - d1) / np.sin(d2)


def test_grid_within_quantization_bound(geometry, servos):
    g = geometry
    rng = np.random.default_rng(2)
    d = rng.uniform(g.lower + 0.02, g.upper - 0.02, size=(5000, 4))
    pose = forward(d, g)
    grid = inverse(pose, g, "grid", servos)
    exact = inverse(pose, g, "analytic")
    step = grid_step(servos)
    for j1 in (0, 2):
        # delta_i1 is the grid variable: within one pulse step of the analytic solution
        assert np.all(np.abs(grid[:, j1] - exact[:, j1]) <= step[j1] * (1 + 1e-9))
    back = forward(grid, g)
    # delta_i2 comes from eq. (7)/(10): leg lengths, hence hip_z and alpha, are met exactly
    np.testing.assert_allclose(back[:, :2], pose[:, :2], atol=1e-12, rtol=0)
    for leg, (j1, j2, a) in enumerate(((0, 1, g.l11), (2, 3, g.l21))):
        bound = np.abs(ds_dd1(exact[:, j1], exact[:, j2], a)) * step[j1] * 1.05 + 1e-9
        assert np.all(np.abs(back[:, 2 + leg] - pose[:, 2 + leg]) <= bound)
    # grid points are servo pulses: delta_i1 maps to an integer pulse exactly
    pulses = servos.to_pulse_float(grid)
    np.testing.assert_allclose(pulses[:, [0, 2]], np.rint(pulses[:, [0, 2]]), atol=1e-6)


def test_grid_is_batched_same_as_single(geometry, servos):
    rng = np.random.default_rng(3)
    pose = forward(rng.uniform(geometry.lower, geometry.upper, size=(7, 3, 4)), geometry)
    batch = inverse(pose, geometry, "grid", servos)
    assert batch.shape == (7, 3, 4)
    np.testing.assert_array_equal(batch[4, 2], inverse(pose[4, 2], geometry, "grid", servos))


@given(st.lists(st.floats(0, 1), min_size=4, max_size=4))
@settings(max_examples=300, deadline=None)
def test_property_round_trip_whole_joint_space(u):
    g = load_geometry()
    d = g.lower + np.array(u) * (g.upper - g.lower)
    pose = forward(d, g)
    exact = inverse(pose, g, "analytic")
    # in pose space exact everywhere; in joint space the stretched leg (delta_i1 = delta_i2) is a
    # singularity where a 1e-16 length error becomes a sqrt(1e-16) angle error
    np.testing.assert_allclose(forward(exact, g), pose, atol=1e-12)
    np.testing.assert_allclose(exact, d, atol=1e-6)
    grid = inverse(pose, g, "grid")
    assert np.all(grid >= g.lower) and np.all(grid <= g.upper)
    np.testing.assert_allclose(forward(grid, g)[:2], pose[:2], atol=1e-9)  # 1e-12 inside, clip slack at limits


@pytest.mark.parametrize("pose,match", [
    ([0.083, 1.6, 0.0, 0.0], r"\|alpha\|"),
    ([0.120, 0.0, 0.0, 0.0], r"leg 1 \(right\).*more than the stretched leg"),
    ([0.060, 0.0, 0.0, 0.0], r"leg 1 \(right\).*delta11 = .* outside its limits"),
    ([0.090, 0.0, 0.0, 0.040], r"leg 2 \(left\).*delta21 = .* outside its limits"),
    ([0.078, -0.3, -0.02, 0.02], r"leg 2 \(left\)"),  # the authors' unreachable slide_back_left (their +2.0 cm)
])
def test_unreachable_rejected(geometry, pose, match):
    for method in ("grid", "analytic"):
        with pytest.raises(UnreachableError, match=match):
            inverse(np.array(pose), geometry, method)


def test_unreachable_names_batch_index(geometry):
    poses = np.array([[0.083, 0.0, 0.0, 0.0]] * 5)
    poses[3, 3] = 0.04
    with pytest.raises(UnreachableError, match=r"pose \(3,\), leg 2") as e:
        inverse(poses, geometry)
    assert e.value.index == (3,) and e.value.leg == 2


def test_nan_rejected_not_propagated(geometry):
    with pytest.raises(ValueError, match="stepp_diff_2 is not finite"):
        inverse(np.array([0.083, 0.0, 0.0, np.nan]), geometry)


def test_pulse_conversion(servos, geometry):
    lo = servos.to_pulse(geometry.lower)
    hi = servos.to_pulse(geometry.upper)
    assert lo.dtype == np.int64
    np.testing.assert_array_equal(sorted(zip(lo, hi)), sorted([(1050, 1650), (1450, 2000), (2000, 1450),
                                                               (1450, 1050)]))
    q = np.random.default_rng(4).uniform(geometry.lower, geometry.upper, (100, 4))
    np.testing.assert_allclose(servos.to_angle(servos.to_pulse_float(q)), q, atol=1e-12)
    with pytest.raises(ValueError, match="left_knee_joint .* outside its hard limits"):
        servos.to_pulse([0, 0, 0, 0.9])
    # about 500 integer steps per joint over its 45 degrees
    assert all(400 <= len(servos.grid(j)) <= 601 for j in range(4))


def test_config_errors_name_file_and_key(tmp_path):
    bad = tmp_path / "watschel.yaml"
    bad.write_text("links: {l11: 0.05, l12: -1, l21: 0.05, l22: 0.05, l3: 0.07}\n")
    with pytest.raises(ConfigError, match=r"watschel.yaml: 'links.l12' must be > 0"):
        load_geometry(bad)
    bad.write_text("links: [1, 2\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_geometry(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_servos(tmp_path / "missing.yaml")
    s = tmp_path / "servos.yaml"
    s.write_text("frame_period: 0.02\nservos: {right_hip_joint: {angle_a: 0, pulse_a: 1.5}}\n")
    with pytest.raises(ConfigError, match=r"'servos.right_hip_joint.pulse_a' must be an integer"):
        load_servos(s)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "watschel_ik.cli", *args], capture_output=True, text=True,
                          timeout=60)


def test_cli_inverse_and_forward_agree():
    r = run_cli("--hip-z", "0.083", "--alpha", "0.3", "--stepp-diff", "0.005", "0.005", "--method", "analytic",
                "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    deltas = [out["joints"][n]["rad"] for n in ("right_hip_joint", "right_knee_joint", "left_hip_joint",
                                                   "left_knee_joint")]
    r2 = run_cli("--forward", *map(str, deltas), "--json")
    assert r2.returncode == 0, r2.stderr
    pose = json.loads(r2.stdout)["pose"]
    assert pose["hip_z"] == pytest.approx(0.083, abs=1e-12)
    assert pose["alpha"] == pytest.approx(0.3, abs=1e-12)
    assert isinstance(out["joints"]["right_hip_joint"]["pulse_us"], int)
    text = run_cli("--hip-z", "0.083", "--alpha", "0", "--stepp-diff", "0", "0")
    assert text.returncode == 0 and "right_knee_joint" in text.stdout and " us" in text.stdout


@pytest.mark.parametrize("args,match", [
    (("--hip-z", "0.12", "--alpha", "0", "--stepp-diff", "0", "0"), "stretched leg"),
    (("--hip-z", "nan", "--alpha", "0", "--stepp-diff", "0", "0"),
     "argument --hip-z: must be a finite number in (0, 0.135] m, got nan"),
    # issue 12 item 10: 1e300 printed a numpy overflow warning and a 300-digit message
    (("--hip-z", "1e300", "--alpha", "0", "--stepp-diff", "0", "0"), "argument --hip-z: must be in (0, 0.135] m"),
    (("--hip-z", "abc", "--alpha", "0", "--stepp-diff", "0", "0"), "argument --hip-z: must be a number in (0, 0.135]"),
    (("--hip-z", "0.08", "--alpha", "2", "--stepp-diff", "0", "0"), "argument --alpha: must be in (-1.5708, 1.5708)"),
    (("--hip-z", "0.08", "--alpha", "0", "--stepp-diff", "0", "1e308"), "argument --stepp-diff: must be in [-0.1, 0.1]"),
    (("--forward", "0", "0", "0", "inf"), "argument --forward: must be a finite number in [-1.5708, 1.5708] rad"),
    (("--hip-z", "0.08",), "give --hip-z"),
    (("--forward", "0.1", "0", "0", "0"), "right_hip_joint = 0.1 rad is outside"),
])
def test_cli_rejects_with_one_line(args, match):
    r = run_cli(*args)
    assert r.returncode == 2
    assert match in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_bracketed_grid_equals_exhaustive_grid(geometry, servos):
    """The fast grid returns exactly the paper's global grid optimum, near limits too."""
    rng = np.random.default_rng(5)
    d = np.vstack([rng.uniform(geometry.lower, geometry.upper, size=(20000, 4)),
                   np.where(rng.random((2000, 4)) < 0.5, geometry.lower, geometry.upper)])
    pose = forward(d, geometry)
    fast = inverse(pose, geometry, "grid", servos)
    full = inverse(pose, geometry, "grid-exhaustive", servos)
    np.testing.assert_array_equal(fast, full)


def test_lattice_on_pulses_and_no_worse_than_rounding(geometry, servos):
    """method='lattice': every joint on an integer pulse, each foot at least as close to its target as
    rounding the closed-form solution to pulses would put it."""
    from watschel_ik.kinematics import leg_lengths
    g = geometry
    rng = np.random.default_rng(6)
    pose = forward(rng.uniform(g.lower + 0.01, g.upper - 0.01, size=(5000, 4)), g)
    lat = inverse(pose, g, "lattice", servos)
    p = servos.to_pulse_float(lat)
    np.testing.assert_allclose(p, np.rint(p), atol=1e-6)
    rounded = servos.to_angle(servos.to_pulse(inverse(pose, g, "analytic")))
    target_l = np.stack(leg_lengths(pose, g), axis=-1)

    def foot_err(q):
        l = np.stack([g.l11 * np.cos(q[:, 0]) + g.l12 * np.cos(q[:, 1]),
                      g.l21 * np.cos(q[:, 2]) + g.l22 * np.cos(q[:, 3])], axis=-1)
        return np.hypot(l - target_l, forward(q, g)[:, 2:] - pose[:, 2:])

    assert np.all(foot_err(lat) <= foot_err(rounded) + 1e-15)
    assert foot_err(lat).max() < 1e-4


def test_stretched_leg_at_a_joint_limit_is_reachable():
    """Hypothesis found it: the left leg hanging straight down (δ21 = 0 = its upper limit, δ22 = 1e-11 rad).

    At the stretched leg the analytic angle carries a sqrt(eps) error (here ~1e-8 rad past the limit), which
    the old 1e-12 rad slack refused as unreachable."""
    g = load_geometry()
    u = np.array([0.0, 0.0, 1.0, 1.4839983527631546e-11])
    d = g.lower + u * (g.upper - g.lower)
    pose = forward(d, g)
    exact = inverse(pose, g, "analytic")
    assert np.all(exact >= g.lower) and np.all(exact <= g.upper)
    np.testing.assert_allclose(exact, d, atol=1e-6)
    np.testing.assert_allclose(forward(exact, g), pose, atol=1e-12)
