"""The keyframe-sequence contract: validation, sample(t) semantics, messages, gait files."""
import dataclasses
import math

import numpy as np
import pytest

from conftest import ROOT
from watschel_core.names import JOINT_NAMES
from watschel_core.sequence import KeyframeSequence, SequenceError
from watschel_ik.kinematics import forward
from watschel_keyframes import GaitError, load_gait
from watschel_keyframes.gaitfile import set_profile, write_gait

Q0 = [-0.3, 0.3, -0.3, 0.3]
Q1 = [-0.1, 0.5, -0.5, 0.1]
Q2 = [-0.2, 0.2, -0.2, 0.2]


def seq3():
    return KeyframeSequence([0.5, 1.0, 1.5], [Q0, Q1, Q2])


def test_sample_semantics():
    s = seq3()
    start = np.zeros(4) + [-0.7, 0.7, -0.7, 0.7]
    # from the pose held at start to keyframe 0 over [0, t0]
    np.testing.assert_allclose(s.sample(0.0, start), start)
    np.testing.assert_allclose(s.sample(0.25, start), (start + Q0) / 2)
    np.testing.assert_allclose(s.sample(0.5, start), Q0)
    # keyframe to keyframe, linear
    np.testing.assert_allclose(s.sample(0.75), (np.array(Q0) + Q1) / 2)
    np.testing.assert_allclose(s.sample(1.0), Q1)
    # hold the last
    np.testing.assert_allclose(s.sample([1.5, 2.0, 100.0]), [Q2] * 3)
    # default start: keyframe 0 held, nothing moves before t0
    np.testing.assert_allclose(s.sample(0.1), Q0)
    assert s.sample(np.zeros((2, 3))).shape == (2, 3, 4)
    assert s.duration == 1.5


def test_sample_keyframe_at_zero_and_single():
    s = KeyframeSequence([0.0, 1.0], [Q0, Q1])
    np.testing.assert_allclose(s.sample(0.0, start=[0, 0, 0, 0]), Q0)
    one = KeyframeSequence([0.2], [Q1])
    np.testing.assert_allclose(one.sample(0.1, start=Q0), (np.array(Q0) + Q1) / 2)
    np.testing.assert_allclose(one.sample(5.0), Q1)


def test_joint_order_by_name():
    names = ["left_knee_joint", "right_hip_joint", "left_hip_joint", "right_knee_joint"]
    s = KeyframeSequence([1.0], [[4, 1, 3, 2]], joint_names=names)
    np.testing.assert_array_equal(s.positions, [[1, 2, 3, 4]])


@pytest.mark.parametrize("times,positions,names,match", [
    ([0.5, 0.5], [Q0, Q1], JOINT_NAMES, r"keyframe 1: times must strictly increase"),
    ([0.5, 0.4], [Q0, Q1], JOINT_NAMES, r"keyframe 1: times must strictly increase"),
    ([-0.1], [Q0], JOINT_NAMES, r"keyframe 0: time -0.1 s is negative"),
    ([0.5, math.nan], [Q0, Q1], JOINT_NAMES, r"keyframe 1: time is not finite"),
    ([0.5], [[-0.3, math.nan, 0, 0]], JOINT_NAMES, r"keyframe 0: right_knee_joint is not finite"),
    ([0.5, 1.0], [Q0, [-0.1, 0.5, 0.1, 0.1]], JOINT_NAMES, r"keyframe 1: left_hip_joint = 0.100000 rad is outside"),
    ([], np.zeros((0, 4)), JOINT_NAMES, "no keyframes"),
])
def test_validation_names_the_problem(geometry, times, positions, names, match):
    with pytest.raises(SequenceError, match=match):
        KeyframeSequence(times, positions, joint_names=names).validate(geometry)


def test_construction_errors():
    with pytest.raises(SequenceError, match=r"unknown joint name\(s\) \['neck'\]"):
        KeyframeSequence([1.0], [Q0], joint_names=["neck", "right_knee_joint", "left_hip_joint", "left_knee_joint"])
    with pytest.raises(SequenceError, match="must name each"):
        KeyframeSequence([1.0], [Q0], joint_names=JOINT_NAMES[:3] + JOINT_NAMES[:1])
    with pytest.raises(SequenceError, match=r"shape \(2, 4\)"):
        KeyframeSequence([1.0, 2.0], [Q0])


def test_too_long_for_firmware(geometry):
    n = geometry.max_keyframes + 1
    s = KeyframeSequence(np.arange(1, n + 1) * 0.1, np.tile(Q0, (n, 1)))
    with pytest.raises(SequenceError, match=f"{n} keyframes, more than the {geometry.max_keyframes}"):
        s.validate(geometry)
    KeyframeSequence(s.times[:-1], s.positions[:-1]).validate(geometry)


def test_msg_round_trip_and_malformed():
    from trajectory_msgs.msg import JointTrajectoryPoint
    s = seq3()
    msg = s.to_msg()
    assert list(msg.joint_names) == list(JOINT_NAMES)
    assert msg.points[1].time_from_start.sec == 1 and msg.points[1].time_from_start.nanosec == 0
    assert msg.points[0].time_from_start.nanosec == 500_000_000
    assert KeyframeSequence.from_msg(msg) == s
    msg.points.append(JointTrajectoryPoint(positions=[0.0, 0.0]))
    with pytest.raises(SequenceError, match="keyframe 3: 2 positions for 4 joint names"):
        KeyframeSequence.from_msg(msg)


def test_paper_gait_loads_and_solves(geometry, servos):
    gait = load_gait("paper")
    assert len(gait.keyframes) == 8
    assert gait.order(1) == ["stand_up", "lean_right_first", "slide_back_first", "lean_left", "slide_back_left",
                             "lean_right", "slide_back_right", "stand_down"]
    times, poses, names = gait.task_sequence("real", cycles=1)
    np.testing.assert_allclose(np.diff(np.concatenate([[0], times])), [0.3, 0.3, 0.1, 0.3, 0.1, 0.3, 0.1, 0.3])
    seq = gait.joint_sequence("real", cycles=2)
    assert len(seq) == 12 and seq.names[3] == "lean_left"
    # the joint sequence reaches the IK targets: leg lengths exactly, step differences to grid precision
    back = forward(seq.positions, geometry)
    _, poses, _ = gait.task_sequence("real", cycles=2)
    np.testing.assert_allclose(back[:, :2], poses[:, :2], atol=1e-12)
    np.testing.assert_allclose(back[:, 2:], poses[:, 2:], atol=2.5e-3)
    analytic = gait.joint_sequence("real", cycles=2, method="analytic")
    np.testing.assert_allclose(forward(analytic.positions, geometry), poses, atol=1e-12)
    servos.to_pulse(seq.positions)  # every keyframe is inside the servos' hard limits
    assert set(gait.profiles) >= {"sim", "real"}


GOOD = """
keyframes:
  a: {hip_z: 0.083, alpha: 0.0, stepp_diff_1: 0.0, stepp_diff_2: 0.0}
  b: {hip_z: 0.083, alpha: 0.2, stepp_diff_1: 0.0, stepp_diff_2: 0.0}
sequence: {start: [a], cycle: [b, a], end: [], cycles: 2}
profiles:
  real: {durations: {a: 0.3, b: 0.2}}
"""


@pytest.mark.parametrize("old,new,match", [
    ("hip_z: 0.083, alpha: 0.2", "hip_z: .nan, alpha: 0.2", r"'keyframes.b.hip_z' must be a finite number"),
    ("alpha: 0.2, stepp_diff_1", "alpha: 0.2, hipz: 1, stepp_diff_1", r"'keyframes.b' has unknown key\(s\) \['hipz'\]"),
    ("cycle: [b, a]", "cycle: [b, c]", r"'sequence.cycle' names unknown keyframe 'c'"),
    ("cycles: 2", "cycles: -1", r"'sequence.cycles' must be an integer >= 0, got -1"),
    ("b: 0.2}", "b: 0}", r"'profiles.real.durations.b' must be > 0, got 0"),
    ("b: 0.2}", "x: 0.2}", r"'profiles.real.durations' names unknown keyframe 'x'"),
    ("keyframes:", "keyframes: []\nold:", r"'keyframes' must be a non-empty mapping"),
    ("{start: [a]", "{start: [a", "invalid YAML"),
])
def test_gait_rejections(tmp_path, old, new, match):
    p = tmp_path / "g.yaml"
    p.write_text(GOOD)
    load_gait(p).joint_sequence("real")
    assert old in GOOD
    p.write_text(GOOD.replace(old, new))
    with pytest.raises(GaitError, match=match):
        load_gait(p)


def test_gait_unreachable_keyframe_named(tmp_path):
    p = tmp_path / "g.yaml"
    p.write_text(GOOD.replace("a: {hip_z: 0.083", "a: {hip_z: 0.2"))
    gait = load_gait(p)
    with pytest.raises(GaitError, match=r"keyframe 'a' is unreachable: .*stretched leg"):
        gait.joint_sequence("real")
    with pytest.raises(GaitError, match=r"no timing profile 'sim'"):
        gait.task_sequence("sim")
    with pytest.raises(GaitError, match="cannot read"):
        load_gait(tmp_path / "nope.yaml")


# ---------------------------------------------------------------------- gait timing (Gait methods)
def test_gait_timing_methods():
    gait = load_gait("paper")
    real = gait.profiles["real"]
    assert gait.cycle_duration("real") == pytest.approx(0.8) and gait.start_duration("real") == pytest.approx(0.7)
    np.testing.assert_allclose(gait.times("real", 1), np.cumsum([real[n] for n in gait.order(1)]))
    assert gait.times("real").shape == (gait.count(),)
    assert gait.duration("real", 3) == pytest.approx(gait.times("real", 3)[-1]) == pytest.approx(0.7 + 3 * 0.8 + 0.3)
    assert gait.duration("real", 3, end=False) == pytest.approx(0.7 + 3 * 0.8) and gait.end_duration("real") == 0.3
    # cycles to cover 5 s after the start: ceil((5 - 0.7) / 0.8) = 6; the start alone covers 0.5 s
    assert gait.cycles_for(5.0, "real") == 6 and gait.cycles_for(0.5, "real") == 0
    assert gait.order(2, end=False) == gait.order(2)[:-len(gait.end)]
    fast = gait.with_profile("fast", {k: v / 2 for k, v in real.items()})
    assert fast.cycle_duration("fast") == pytest.approx(0.4) and "fast" not in gait.profiles  # a copy
    with pytest.raises(GaitError, match=r"'profiles.bad.durations.lean_left' must be > 0"):
        gait.with_profile("bad", dict(real, lean_left=0.0))
    with pytest.raises(GaitError, match="no timing profile 'fast'"):
        gait.times("fast")
    with pytest.raises(GaitError, match="duration must be a finite number >= 0, got nan"):
        gait.cycles_for(float("nan"), "real")


def test_sizes_are_checked_before_anything_is_built(geometry):
    """issue 12.8: cycles: 1000000000 once ended in MemoryError; now one GaitError, at once."""
    import time

    gait = load_gait("paper")
    t = time.perf_counter()
    with pytest.raises(GaitError, match=rf"gait 'paper' with 1000000000 cycle\(s\) has 4000000004 keyframes, more than "
                                        rf"the {geometry.max_keyframes} the firmware can store"):
        gait.joint_sequence("real", cycles=10**9)
    with pytest.raises(GaitError, match="more than the 1000000 a playback order may list"):
        gait.order(10**9)
    with pytest.raises(GaitError, match="more than"):
        gait.task_sequence("real", cycles=10**7)
    assert time.perf_counter() - t < 1.0
    # the gait file's own count is checked the same way
    big = dataclasses.replace(gait, cycles=10**9)
    with pytest.raises(GaitError, match="more than"):
        big.joint_sequence("real")


# ---------------------------------------------------------------------- the gait-file writer
def test_set_profile_changes_only_that_profile(tmp_path):
    src = ROOT / "config" / "gaits" / "paper.yaml"
    path = tmp_path / "paper.yaml"
    path.write_text(src.read_text() + "custom_key: {kept: true}  # a key load_gait does not know\n")
    before = path.read_text().splitlines(keepends=True)
    durations = dict(load_gait(path).profiles["sim"], lean_left=0.2)
    set_profile(path, "sim", durations)
    after = path.read_text().splitlines(keepends=True)
    changed = [(a, b) for a, b in zip(before, after) if a != b]
    assert len(after) == len(before) and changed == [("      lean_left: 0.116\n", "      lean_left: 0.2\n")]
    # a new profile, with a note and a tuning record, is appended under profiles; the rest is kept
    set_profile(path, "quick", durations, note="a test", tuning={"score_m": 0.0123456789, "bounds": [0.02, 0.5]})
    g = load_gait(path)
    assert g.profiles["quick"] == pytest.approx(durations) and g.raw["profiles"]["quick"]["note"] == "a test"
    assert g.raw["profiles"]["quick"]["tuning"] == {"score_m": 0.012346, "bounds": [0.02, 0.5]}
    assert g.raw["custom_key"] == {"kept": True}
    text = path.read_text()
    assert text.startswith("".join(before[:20])) and "  stand_up:          {hip_z: 0.083" in text  # aligned still
    assert "# a key load_gait does not know" in text


def test_a_refused_write_leaves_the_file_byte_identical(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(GOOD)
    for durations, match in (({"a": 0.3, "b": 0.0}, r"'profiles.real.durations.b' must be > 0"),
                             ({"a": 0.3, "b": 0.2, "zz": 1.0}, "names unknown keyframe 'zz'")):
        with pytest.raises(GaitError, match=rf"not saved, {path} unchanged: .*{match}"):
            set_profile(path, "real", durations)
        assert path.read_text() == GOOD
    # valid YAML, valid gait, but a keyframe out of reach: joint_sequence refuses it
    with pytest.raises(GaitError, match="not saved.*keyframe 'a' is unreachable"):
        write_gait(path, "g", {"a": [0.2, 0, 0, 0], "b": [0.083, 0.2, 0, 0]},
                   {"start": ["a"], "cycle": ["b"], "end": [], "cycles": 1}, {"real": {"durations": {"a": 0.3, "b": 0.2}}})
    assert path.read_text() == GOOD
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.yaml"]  # no temporary file left


def test_write_gait_writes_a_new_loadable_file(tmp_path):
    src = load_gait("paper")
    path = write_gait(tmp_path / "new.yaml", "new", src.keyframes,
                      {"start": list(src.start), "cycle": list(src.cycle), "end": list(src.end), "cycles": 2},
                      {"real": {"note": "the robot's", "durations": src.profiles["real"]}},
                      header="new: a copy of paper.yaml\nsecond line")
    g = load_gait(path)
    assert g.name == "new" and g.order() == src.order(2) and g.profiles["real"] == src.profiles["real"]
    assert all(np.array_equal(g.keyframes[k], src.keyframes[k]) for k in src.keyframes)
    assert path.read_text().startswith("# new: a copy of paper.yaml\n# second line\nname: new\n")
