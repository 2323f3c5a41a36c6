"""Keyframe studio without a browser: pose both ways, keyframe editing with undo, YAML save (editing.py),
the drawn robot body (body.py)."""
import math
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from watschel_ik.kinematics import forward, inverse
from watschel_keyframes.gait import load_gait
from watschel_studio.body import RobotBody, matrix_to_quat, quat_to_matrix, rot_x
from watschel_studio.editing import SECTIONS, GaitDocument, PoseState, StudioError, pose_ranges

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "config" / "gaits" / "paper.yaml"


@pytest.fixture
def gait_file(tmp_path):
    p = tmp_path / "paper.yaml"
    shutil.copy(PAPER, p)
    return p


@pytest.fixture
def doc(gait_file, geometry, servos):
    return GaitDocument(gait_file, geometry, servos)


@pytest.fixture(scope="module")
def body():
    return RobotBody()


# ----------------------------------------------------------------------------- pose both ways
def test_ik_slider_solves_ik_and_shows_pulses(geometry, servos):
    ps = PoseState(geometry, servos, [0.083, 0.0, 0.005, 0.005])
    ps.set_ik("alpha", 0.2)
    want = inverse([0.083, 0.2, 0.005, 0.005], geometry, method="grid", servos=servos)
    np.testing.assert_array_equal(ps.joints, want)
    np.testing.assert_array_equal(ps.pose, [0.083, 0.2, 0.005, 0.005])
    np.testing.assert_array_equal(ps.pulses, servos.to_pulse(want))
    # the grid IK meets the request to within one servo pulse (FK of the joints)
    np.testing.assert_allclose(forward(ps.joints, geometry), ps.pose, atol=2e-4)


def test_joint_slider_runs_fk(geometry, servos):
    ps = PoseState(geometry, servos, [0.083, 0.0, 0.005, 0.005])
    ps.set_joint(1, 0.4)
    assert ps.joints[1] == 0.4
    np.testing.assert_allclose(ps.pose, forward(ps.joints, geometry))
    assert ps.pulses.dtype == np.int64


def test_unreachable_request_keeps_last_valid_pose(geometry, servos):
    ps = PoseState(geometry, servos, [0.083, 0.0, 0.005, 0.005])
    pose, joints = ps.pose.copy(), ps.joints.copy()
    with pytest.raises(StudioError, match="unreachable.*leg 1"):
        ps.set_ik("stepp_diff_1", 0.035)  # hip_z 83 mm: the foot cannot get 35 mm behind its hip end
    with pytest.raises(StudioError, match="unreachable"):
        ps.set_ik("hip_z", 0.2)  # taller than the stretched legs
    with pytest.raises(StudioError, match="δ12 .*outside its limits"):
        ps.set_joint(1, 1.0)
    with pytest.raises(StudioError, match="finite"):
        ps.set_joint(0, math.nan)
    with pytest.raises(StudioError, match="invalid pose"):
        ps.set_ik("alpha", math.inf)
    np.testing.assert_array_equal(ps.pose, pose)
    np.testing.assert_array_equal(ps.joints, joints)


def test_pose_outside_the_servo_calibration_is_refused(geometry, servos):
    cut = np.array([0, 50, 0, 0])  # 50 µs off the end of δ12's range where it reaches 45°
    at_45 = servos.to_pulse(geometry.upper)[1]  # whichever way the servo is mounted
    narrow = (replace(servos, pulse_max=servos.pulse_max - cut) if at_45 == servos.pulse_max[1]
              else replace(servos, pulse_min=servos.pulse_min + cut))
    assert narrow.grid(1).max() < geometry.upper[1] - 0.05  # δ12 cannot reach 45°
    ps = PoseState(geometry, narrow, [0.083, 0.0, 0.005, 0.005])
    joints = ps.joints.copy()
    with pytest.raises(StudioError, match="no servo pulse.*right_knee_joint"):
        ps.set_joint(1, geometry.upper[1])
    np.testing.assert_array_equal(ps.joints, joints)


def test_slider_ranges_cover_the_workspace(geometry):
    r = pose_ranges(geometry)
    assert r[0, 1] == pytest.approx(geometry.l11 + geometry.l12)  # stretched leg
    assert r[0, 0] == pytest.approx(2 * 0.05 * math.cos(math.pi / 4))  # both joints folded to 45°
    for kf in load_gait(PAPER).keyframes.values():
        assert np.all((r[:, 0] <= kf) & (kf <= r[:, 1]))


# ----------------------------------------------------------------------------- keyframe editing
def names(doc):
    return [n for _, n in doc.timeline()]


def test_add_duplicate_delete_undo_redo(doc):
    before = names(doc)
    doc.select(3)  # lean_left, first of the cycle
    pose = np.array([0.08, 0.1, 0.0, 0.0])
    assert doc.add(pose, "probe") == "probe"
    assert names(doc)[4] == "probe" and doc.selected == 4
    assert doc.entry() == ("cycle", "probe")
    np.testing.assert_array_equal(doc.draft.keyframes["probe"], pose)
    assert doc.draft.durations["real"]["probe"] == doc.draft.durations["real"]["lean_left"]
    dup = doc.duplicate()
    assert dup == "probe_1" and names(doc)[5] == "probe_1"
    doc.delete()
    assert "probe_1" not in doc.draft.keyframes and "probe_1" not in doc.draft.durations["sim"]
    assert doc.undo() == "delete 'probe_1'"
    assert names(doc)[5] == "probe_1"
    doc.undo()
    doc.undo()
    assert names(doc) == before and not doc.dirty
    doc.redo()
    assert "probe" in names(doc)
    doc.redo()
    doc.redo()
    assert "probe" in names(doc) and "probe_1" not in doc.draft.keyframes  # add, duplicate, delete redone
    with pytest.raises(StudioError, match="nothing to redo"):
        doc.redo()


def test_move_reorders_and_crosses_sections(doc):
    doc.select(2)  # slide_back_first, last of start
    doc.move(-1)
    assert doc.draft.sections["start"] == ["stand_up", "slide_back_first", "lean_right_first"]
    doc.select(2)
    doc.move(+1)  # lean_right_first: last of start -> first of cycle, same place in the timeline
    assert doc.draft.sections["start"] == ["stand_up", "slide_back_first"]
    assert doc.draft.sections["cycle"][0] == "lean_right_first"
    assert doc.selected == 2
    doc.select(len(doc.timeline()) - 1)
    with pytest.raises(StudioError, match="already the last"):
        doc.move(+1)
    doc.select(0)
    with pytest.raises(StudioError, match="already the first"):
        doc.move(-1)
    with pytest.raises(StudioError, match="-1 or \\+1"):
        doc.move(2)


def test_refused_edits_change_nothing(doc):
    snapshot = doc.draft.copy()
    doc.select(3)
    with pytest.raises(StudioError, match="would be unreachable"):
        doc.add([0.083, 0.0, 0.035, 0.0], "too_far")
    with pytest.raises(StudioError, match="exists already"):
        doc.add([0.083, 0.0, 0.005, 0.005], "stand_up")
    with pytest.raises(StudioError, match="letters, digits"):
        doc.duplicate("bad name")
    for bad in (0, -0.1, math.nan, "abc"):
        with pytest.raises(StudioError, match="duration of 'lean_left' in profile 'real'"):
            doc.set_duration("real", bad)
    with pytest.raises(StudioError, match="no timing profile 'fast'"):
        doc.set_duration("fast", 0.2)
    with pytest.raises(StudioError, match="would be unreachable"):
        doc.set_pose([0.2, 0.0, 0.0, 0.0])
    for bad in (-1, 1.5, True):
        with pytest.raises(StudioError, match="cycles"):
            doc.set_cycles(bad)
    with pytest.raises(StudioError, match="no keyframe at position 99"):
        doc.select(99)
    assert not doc.can_undo
    assert doc.draft.sections == snapshot.sections and doc.draft.durations == snapshot.durations


def test_cannot_delete_the_last_keyframe(tmp_path, geometry, servos):
    p = tmp_path / "one.yaml"
    p.write_text("keyframes:\n  a: {hip_z: 0.083, alpha: 0.0, stepp_diff_1: 0.0, stepp_diff_2: 0.0}\n"
                 "sequence: {start: [a], cycle: [], end: [], cycles: 0}\n"
                 "profiles: {real: {durations: {a: 0.5}}}\n")
    d = GaitDocument(p, geometry, servos)
    with pytest.raises(StudioError, match="at least one keyframe"):
        d.delete()


# ----------------------------------------------------------------------------- save
def test_save_keeps_comments_and_unknown_keys_and_validates(gait_file, geometry, servos):
    text = gait_file.read_text()
    text = text.replace("name: paper\n", "name: paper\nauthor: studio-test  # an unknown key\n")
    text = text.replace("  cycles: 6\n", "  cycles: 6\n  mirrored: false  # unknown key in sequence\n")
    gait_file.write_text(text)
    comments = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("#")]
    d = GaitDocument(gait_file, geometry, servos)
    d.select(4)
    d.add([0.08, -0.2, 0.01, 0.0], "probe")
    d.set_duration("sim", 0.25)
    d.select(0)
    d.set_pose([0.084, 0.0, 0.004, 0.005])
    d.set_cycles(2)
    d.select(1)
    d.delete()  # lean_right_first: also its durations
    assert d.dirty
    d.save()
    assert not d.dirty
    out = gait_file.read_text()
    for c in comments:
        assert c in out, c
    assert "author: studio-test  # an unknown key" in out
    assert "mirrored: false  # unknown key in sequence" in out
    assert "note: authors' real-robot timing" in out
    g = load_gait(gait_file)
    assert g.raw["author"] == "studio-test"
    assert g.cycles == 2 and "lean_right_first" not in g.keyframes
    assert "lean_right_first" not in g.profiles["real"]
    np.testing.assert_array_equal(g.keyframes["probe"], [0.08, -0.2, 0.01, 0.0])
    np.testing.assert_array_equal(g.keyframes["stand_up"], [0.084, 0.0, 0.004, 0.005])
    assert g.profiles["sim"]["probe"] == 0.25 and g.profiles["real"]["probe"] == 0.1
    assert list(g.cycle) == ["lean_left", "slide_back_left", "probe", "lean_right", "slide_back_right"]
    for p in g.profiles:
        g.joint_sequence(p, geometry=geometry).validate(geometry)
    # the saved file reopens to the same draft
    again = GaitDocument(gait_file, geometry, servos)
    assert again.timeline() == d.timeline() and again.draft.durations == d.draft.durations


def test_save_rewrites_only_the_lines_of_the_edits(doc, gait_file):
    """Through watschel_keyframes.gaitfile: every line the edits did not touch keeps its bytes."""
    before = gait_file.read_text().splitlines()
    doc.set_cycles(3)
    doc.select(1)
    doc.set_duration("real", 0.2)
    doc.save()
    after = gait_file.read_text().splitlines()
    assert len(after) == len(before)
    changed = [(b.strip(), a.strip()) for b, a in zip(before, after) if a != b]
    assert changed == [("cycles: 6", "cycles: 3"), ("lean_right_first: 0.3", "lean_right_first: 0.2")]


def test_small_numbers_are_saved_so_pyyaml_reads_them(doc, gait_file):
    doc.select(0)
    doc.add([0.083, 0.0, 0.00001, -0.000002], "tiny")
    doc.set_duration("real", 0.00005)
    doc.save()
    text = gait_file.read_text()
    assert "e-0" not in text  # '1e-05' would be a string to PyYAML (YAML 1.1)
    g = load_gait(gait_file)
    np.testing.assert_array_equal(g.keyframes["tiny"], [0.083, 0.0, 0.00001, -0.000002])
    assert g.profiles["real"]["tiny"] == 0.00005


def test_save_as_writes_a_new_file(doc, tmp_path):
    out = tmp_path / "sub" / "copy.yaml"
    with pytest.raises(StudioError, match="is not a directory"):
        doc.save(out)
    with pytest.raises(StudioError, match="must end in .yaml"):
        doc.save(tmp_path / "copy.txt")
    out.parent.mkdir()
    doc.save(out)
    assert load_gait(out).keyframes.keys() == load_gait(PAPER).keyframes.keys()
    assert doc.path == out


def test_invalid_save_leaves_the_file_untouched(doc, gait_file, geometry):
    before = gait_file.read_bytes()
    doc.set_cycles(100)  # 3 + 4 x 100 + 1 keyframes: more than sequence.max_keyframes
    assert 3 + 4 * 100 + 1 > geometry.max_keyframes
    with pytest.raises(StudioError, match=f"not saved, {gait_file} unchanged"):
        doc.save()
    assert gait_file.read_bytes() == before
    assert sorted(p.name for p in gait_file.parent.iterdir()) == ["paper.yaml"]  # no temp file left
    assert doc.dirty  # the edit is still there to fix
    doc.set_cycles(3)
    doc.save()
    assert load_gait(gait_file).cycles == 3


def test_unreachable_keyframe_in_file_opens_but_does_not_save(tmp_path, geometry, servos):
    p = tmp_path / "bad.yaml"
    p.write_text(PAPER.read_text().replace("stepp_diff_1: 0.014967", "stepp_diff_1: 0.0150"))
    d = GaitDocument(p, geometry, servos)
    with pytest.raises(StudioError, match="keyframe 'lean_left' is unreachable"):
        d.sequence("real")
    with pytest.raises(StudioError, match="not saved.*lean_left"):
        d.save()
    d.select(3)
    d.set_pose([0.083, -0.3, 0.0149, -0.005])  # fix it in the studio
    d.save()
    load_gait(p).joint_sequence("real", geometry=geometry)


@pytest.mark.parametrize("content, match", [
    ("keyframes: [unclosed", "invalid YAML"),
    ("name: x\n", "'keyframes' must be a non-empty mapping"),
    (None, "cannot read"),
])
def test_bad_file_does_not_open(tmp_path, geometry, servos, content, match):
    p = tmp_path / "broken.yaml"
    if content is not None:
        p.write_text(content)
    with pytest.raises(StudioError, match=f"cannot open gait: .*{match}"):
        GaitDocument(p, geometry, servos)


# ----------------------------------------------------------------------------- robot drawing
def test_urdf_matches_the_kinematics(body, geometry):
    q = np.array([-0.3, 0.5, -0.2, 0.1])
    pose = forward(q, geometry)
    body.urdf.update_cfg(body.cfg(q))
    for i, (foot, hip_y) in enumerate((("right_foot", -geometry.l3 / 2), ("left_foot", geometry.l3 / 2))):
        t = body.urdf.get_transform(foot)
        assert t[0, 3] == pytest.approx(-pose[2 + i], abs=1e-9)  # hip end x (0) - foot x = stepp_diff_i (eqs. 2, 3)
        assert t[1, 3] == pytest.approx(hip_y, abs=1e-9)
        np.testing.assert_allclose(t[:3, :3], np.eye(3), atol=1e-9)  # parallel linkage: foot parallel to hip


def test_stand_places_soles_on_the_floor_and_gcom(body, geometry, servos):
    level = body.stand(inverse([0.083, 0.0, -0.005, -0.005], geometry, servos=servos), 0.0)
    assert level.feet_low.min() == pytest.approx(0.0, abs=1e-12)
    assert len(level.support) == 2  # both feet touch
    (r0, r1), (l0, l1) = level.support
    assert r0[1] < 0 < l0[1] and r0[0] < r1[0]
    assert abs(level.gcom[1]) < 1e-9  # symmetric stance: gCoM on the centre line
    assert r0[0] < level.gcom[0] < r1[0]
    lean = body.stand(inverse([0.083, 0.3, -0.005, -0.005], geometry, servos=servos), 0.3)
    np.testing.assert_allclose(lean.base_rotation, rot_x(0.3))
    np.testing.assert_allclose(level.feet[:, :2].mean(axis=0), 0.0, atol=1e-12)  # feet centred on the origin
    np.testing.assert_allclose(lean.feet[:, :2].mean(axis=0), 0.0, atol=1e-12)
    # alpha > 0 leans the body right, over the right foot: gCoM at least 5 mm right of the feet's middle
    assert lean.gcom[1] < -0.005
    assert lean.support and all(abs(seg[0, 1] - lean.feet[0, 1]) < 0.015 for seg in lean.support)


def test_quaternions_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[0] >= 0 else -q
        np.testing.assert_allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-12)
    assert SECTIONS == ("start", "cycle", "end")
