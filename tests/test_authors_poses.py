"""The authors' poses: the project's IK on the gait files gives the joint angles their code computed and,
through config/servos.yaml, the pulses their code sent (docs/sequence.md, "The authors' poses").

The expected values below are the AUTHORS' figures, copied from ../shared/FACTS.md (read from their
workspace, SuperSneek/watschel_ws): nothing in this file computes them. Their leg d[1] is the eq.-6
leg, drawn "Right Leg" in their GUI (FACTS: about 70 % sure), our right leg; d[0] is our left leg.
"""
import math

import numpy as np
import pytest

from watschel_keyframes.gait import load_gait

# Their message channels (FACTS): ch0 = upper joint of d[0], ch1 = upper of d[1], ch2 = lower of d[0],
# ch3 = lower of d[1]; calibration points (degrees -> µs) of each channel.
CHANNEL_JOINT = ("left_hip_joint", "right_hip_joint", "left_knee_joint", "right_knee_joint")
AUTHORS_CALIBRATION = {"ch0": ((-45, 1050), (0, 1650)), "ch1": ((0, 1450), (-45, 2000)),
                       "ch2": ((0, 1450), (45, 2000)), "ch3": ((45, 1050), (0, 1450))}

# The authors' figures for the gait of their commit 839e65b (FACTS' table): per keyframe, the angles (deg,
# upper, lower) of their d[1] leg and of their d[0] leg, and the pulses (µs) they sent on ch0..ch3.
AUTHORS_839E65B = {
    "stand_up":         ((-37.2, 30.3), (-37.2, 30.3), (1154, 1905, 1820, 1181)),
    "lean_right_first": ((-44.1, 36.6), (-14.9, 9.0), (1452, 1989, 1560, 1125)),
    "slide_back_first": ((-44.9, 44.9), (-31.1, 6.7), (1235, 1999, 1532, 1051)),
    "lean_left":        ((0.0, 17.4), (-44.1, 36.6), (1062, 1450, 1897, 1295)),
    "slide_back_left":  ((-31.1, 6.7), (-44.8, 45.0), (1052, 1830, 2000, 1391)),
    "lean_right":       ((-44.9, 44.9), (-6.7, 31.1), (1561, 1999, 1830, 1051)),
    "slide_back_right": ((-44.9, 44.9), (-22.4, 22.4), (1352, 1999, 1723, 1051)),
    "stand_down":       ((-37.2, 30.3), (-37.2, 30.3), (1154, 1905, 1820, 1181)),
}
# FACTS' * cells: their grid search silently returned the nearest reachable pose, with one joint at its
# limit (lean_left d[1]: the upper joint at 0; slide_back_left d[0]: the lower joint at 45°).
CLAMPED = {("lean_left", "right"): (0, 0.0), ("slide_back_left", "left"): (1, 45.0)}

# The pulses the authors sent for their last keyframe set (commits dd32044..6d9291b), ch0..ch3 (FACTS).
AUTHORS_LAST = {
    "stand_up": (1154, 1905, 1820, 1181), "lean_right_first": (1226, 2000, 1759, 1092),
    "slide_back_first": (1083, 2000, 1646, 1050), "lean_left": (1050, 1663, 1922, 1122),
    "slide_back_left": (1050, 1974, 2000, 1305), "lean_right": (1436, 2000, 1970, 1050),
    "slide_back_right": (1225, 2000, 1840, 1050), "stand_down": (1154, 1905, 1820, 1181),
}
# The two keyframes of that set whose pulses differ from ours (docs/sequence.md).
AUTHORS_LAST_DIFFER = {"lean_left", "slide_back_left"}

ANGLE_TOL_DEG = 0.1  # their table gives 0.1° (rounded: 0.05°); the closed form must land inside one digit


def channels(servos, joints) -> tuple:
    """Pulses (µs) in the authors' channel order ch0..ch3 for joint angles in JOINT_NAMES order."""
    p = servos.to_pulse(joints)
    index = {n: i for i, n in enumerate(servos.joint_names)}
    return tuple(int(p[index[j]]) for j in CHANNEL_JOINT)


def legs(q) -> dict:
    """{'right': (δ11, δ12), 'left': (δ21, δ22)} in degrees."""
    d = np.degrees(q)
    return {"right": (d[0], d[1]), "left": (d[2], d[3])}


def test_servo_calibration_is_the_authors_channel_map(servos):
    """config/servos.yaml gives each joint the calibration of the authors' channel the map names."""
    for ch, joint in zip(AUTHORS_CALIBRATION, CHANNEL_JOINT):
        j = servos.joint_names.index(joint)
        for deg, us in AUTHORS_CALIBRATION[ch]:
            q = np.zeros(4)
            q[j] = math.radians(deg)
            assert servos.to_pulse_float(q)[j] == pytest.approx(us, abs=1e-9), (ch, joint, deg)


@pytest.fixture(scope="module")
def paper():
    return load_gait("paper")


def test_paper_gait_gives_the_authors_angles(paper, geometry):
    """The closed form of eqs. 6-11 on paper.yaml: every cell of FACTS' angle table to 0.1°.

    The two * cells (their search clamped) use the same 0.1°: paper.yaml stores the nearest reachable
    value their search found (the reach limit, rounded inward to 1 µm: 0.014967 of 0.0149676 m, 0.000109 of
    0.0001095 m), which moves the free joint by less than 0.02°; the clamped joint itself must sit at its
    limit, which is what their * means, to 0.01° (the < 1 µm the stored values lie inside the reach).
    """
    q = paper.joint_poses(geometry, method="analytic")
    assert list(q) == list(AUTHORS_839E65B)
    for name, (right, left, _) in AUTHORS_839E65B.items():
        ours = legs(q[name])
        for side, theirs in (("right", right), ("left", left)):
            np.testing.assert_allclose(ours[side], theirs, atol=ANGLE_TOL_DEG, err_msg=f"{name} {side}")
            if (name, side) in CLAMPED:
                j, limit = CLAMPED[(name, side)]
                assert ours[side][j] == pytest.approx(limit, abs=0.01), (name, side)


def test_paper_gait_gives_the_authors_pulses(paper, geometry, servos):
    """...and, through config/servos.yaml, the very integers they sent on ch0..ch3 (all 32)."""
    q = paper.joint_poses(geometry, method="analytic")
    for name, (_, _, pulses) in AUTHORS_839E65B.items():
        assert channels(servos, q[name]) == pulses, name


def test_grid_search_stays_within_its_quantization_of_the_authors(paper, geometry, servos):
    """The default IK (the paper's grid on the servo's pulses, docs/ik.md) against the same table.

    δ_i1 is one of the two pulses bracketing the closed form: within one pulse step of it, plus their 0.05°
    rounding. δ_i2 follows from eq. 7 at constant leg length, l_i1 sin δ_i1 dδ_i1 + l_i2 sin δ_i2 dδ_i2 = 0, so
    its error is that step times |l_i1 sin δ_i1 / (l_i2 sin δ_i2)| (4.4 at slide_back_first's left leg, δ22 =
    6.7°: there the grid's pulse lands 2 µs from theirs). Pulses within that angle bound, plus 1 µs rounding.
    """
    q = paper.joint_poses(geometry, method="grid", servos=servos)
    step = np.abs(1.0 / servos.us_per_rad)  # rad per µs
    links = {"right": (geometry.l11, geometry.l12, 0), "left": (geometry.l21, geometry.l22, 2)}
    for name, (right, left, pulses) in AUTHORS_839E65B.items():
        ours = legs(q[name])
        bound_rad = np.zeros(4)
        for side, theirs in (("right", right), ("left", left)):
            a, b, j = links[side]
            d1, d2 = np.radians(ours[side])
            gain = abs(a * math.sin(d1) / (b * math.sin(d2))) if abs(math.sin(d2)) > 1e-9 else math.inf
            bound_rad[j], bound_rad[j + 1] = step[j], gain * step[j]
            tol = np.degrees(bound_rad[j:j + 2]) + 0.05 + 1e-9
            assert np.all(np.abs(np.subtract(ours[side], theirs)) <= tol), (name, side, ours[side], theirs, tol)
        index = {n: i for i, n in enumerate(servos.joint_names)}
        tol_us = [math.ceil(bound_rad[index[j]] * abs(servos.us_per_rad[index[j]])) + 1 for j in CHANNEL_JOINT]
        diff = np.subtract(channels(servos, q[name]), pulses)
        assert np.all(np.abs(diff) <= tol_us), (name, diff, tol_us)


def test_authors_last_set_gives_their_pulses_where_it_is_their_pose(geometry, servos):
    """config/gaits/authors_last.yaml (their last set, nearest reachable poses) against the pulses they sent.

    Six of eight keyframes give their exact integers, four of them clamped ones (the folded leg, the upper
    joint at -45°). lean_left and slide_back_left differ: there their search did not keep the leg length of
    the pose they wrote, so what they sent is another pose, as its forward kinematics shows.
    """
    from watschel_ik import forward

    gait = load_gait("authors_last")
    for method in ("grid", "analytic"):
        q = gait.joint_poses(geometry, method=method, servos=servos)
        differ = {n for n, pulses in AUTHORS_LAST.items() if channels(servos, q[n]) != pulses}
        assert differ == AUTHORS_LAST_DIFFER, (method, differ)
        for name in AUTHORS_LAST_DIFFER:  # our pulses: the file's pose; theirs: another hip_z and lean
            ours = forward(servos.to_angle(servos.to_pulse(q[name])), geometry)
            theirs = np.zeros(4)
            index = {n: i for i, n in enumerate(servos.joint_names)}
            for j, us in zip(CHANNEL_JOINT, AUTHORS_LAST[name]):
                theirs[index[j]] = us
            theirs = forward(servos.to_angle(theirs), geometry)
            hip_z, alpha = gait.keyframes[name][:2]
            assert abs(ours[1] - alpha) < 1e-3 and abs(ours[0] - hip_z) < 1e-4, (name, ours)  # pulse rounding
            assert abs(theirs[1] - alpha) > 3e-3 or abs(theirs[0] - hip_z) > 5e-4, (name, theirs)
    # the hold keyframes repeat their pose exactly (YAML aliases), so a hold is a hold
    for name in gait.keyframes:
        if name.endswith("_hold"):
            np.testing.assert_array_equal(gait.keyframes[name], gait.keyframes[name[:-len("_hold")]])


def test_authors_last_plays_their_final_timing():
    """Profile 'real' of authors_last.yaml: each keyframe a 0.4 s move, sent after the authors' sleeps
    [0.6, 0.4, 0.88, 0.9, 0.70, 0.7, 1.5, 0] s (FACTS, commit 6d9291b): sends at their running sum."""
    gait = load_gait("authors_last")
    names = gait.order(1)
    times = gait.times("real", names=names)
    sends = np.concatenate([[0.0], np.cumsum([0.6, 0.4, 0.88, 0.9, 0.70, 0.7, 1.5])])
    moves = [n for n in names if not n.endswith("_hold")]
    assert len(moves) == 8 and len(set(names)) == len(names)  # one pass: every name once
    reached = np.array([times[names.index(m)] for m in moves])
    np.testing.assert_allclose(reached, sends + 0.4, atol=1e-12)  # every move ends 0.4 s after its send
    for i, n in enumerate(names):  # a hold lasts until the next keyframe is sent
        if n.endswith("_hold"):
            k = moves.index(n[:-len("_hold")])
            assert times[i] == pytest.approx(sends[k + 1], abs=1e-12), n
