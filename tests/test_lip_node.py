"""lip_node across processes: footsteps, CoM path and task-space sequence, latched; parameter updates."""
import numpy as np
import pytest
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path
from rcl_interfaces.msg import ParameterType
from trajectory_msgs.msg import JointTrajectory

from conftest import ROOT, get_parameters, set_parameters, spin_for
from watschel_core.names import POSE_NAMES, TASK_TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence, trajectory_arrays
from watschel_lip.config import load_config

PAPER = ROOT / "config/lip_paper.yaml"


def _subscribe(node):
    got = {"footsteps": [], "com_path": [], TASK_TOPIC: []}
    node.create_subscription(PoseArray, "footsteps", got["footsteps"].append, sequence_qos())
    node.create_subscription(Path, "com_path", got["com_path"].append, sequence_qos())
    node.create_subscription(JointTrajectory, TASK_TOPIC, got[TASK_TOPIC].append, sequence_qos())
    return got


def _check_footsteps(msg, plan):
    xy = np.array([[p.position.x, p.position.y] for p in msg.poses])
    n = plan.n_steps + 1
    assert xy.shape == (2 * n, 2)
    np.testing.assert_allclose(xy[:n], plan.reference, atol=1e-12)
    np.testing.assert_allclose(xy[n:], plan.modified, atol=1e-12)


def test_lip_node_publishes_plan_path_and_sequence(start_node, ros_node):
    node, _, ex = ros_node
    got = _subscribe(node)
    proc = start_node("watschel_lip.lip_node", extra=["--params-file", str(PAPER)])
    assert spin_for(ex, lambda: all(got.values()), 30), proc.output()
    cfg = load_config(PAPER)
    plan = cfg.plan()
    _check_footsteps(got["footsteps"][0], plan)
    assert got["footsteps"][0].header.frame_id == "lip"

    path = got["com_path"][0]
    pts = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses])
    stamps = np.array([p.header.stamp.sec + 1e-9 * p.header.stamp.nanosec for p in path.poses])
    pos, _, _ = plan.state(stamps)
    np.testing.assert_allclose(pts[:, :2], pos, atol=1e-6)
    np.testing.assert_allclose(pts[:, 2], plan.z_c)
    assert stamps[-1] == pytest.approx(plan.duration, abs=1e-6)

    names, times, rows = trajectory_arrays(got[TASK_TOPIC][0])
    assert names == list(POSE_NAMES)
    tk = cfg.task_keyframes()
    np.testing.assert_allclose(times, tk.times, atol=1e-9)
    np.testing.assert_allclose(rows, tk.poses, atol=1e-12)
    assert "task keyframes" in proc.output()


def _set(node, ex, params):
    return set_parameters(node, ex, "/lip_node/set_parameters", params)


def test_lip_node_republishes_on_parameter_change_and_rejects_bad_values(start_node, ros_node):
    """Started without a parameter file: config/lip_paper.yaml gives the defaults."""
    node, _, ex = ros_node
    got = _subscribe(node)
    proc = start_node("watschel_lip.lip_node")
    assert spin_for(ex, lambda: all(got.values()), 30), proc.output()
    _check_footsteps(got["footsteps"][0], load_config(PAPER).plan())

    results = _set(node, ex, {"t_sup": -1.0})
    assert not results[0].successful and "t_sup must be > 0" in results[0].reason
    results = _set(node, ex, {"step_x": [0.0, 0.25]})
    assert not results[0].successful and "same length" in results[0].reason

    n_before = len(got["footsteps"])
    results = _set(node, ex, {"step_x": [0.0, 0.2, 0.2, 0.2, 0.0]})
    assert results[0].successful, results[0].reason
    assert spin_for(ex, lambda: len(got["footsteps"]) > n_before and len(got[TASK_TOPIC]) > 1, 10)
    expected = load_config(PAPER).with_values(step_x=(0.0, 0.2, 0.2, 0.2, 0.0)).plan()
    _check_footsteps(got["footsteps"][-1], expected)
    assert len(got["footsteps"]) == n_before + 1  # rejected changes published nothing


def _get(node, ex, names):
    return [v.double_value if v.type == ParameterType.PARAMETER_DOUBLE else v.integer_value
            for v in get_parameters(node, ex, "lip_node", names)]


def test_lip_node_survives_bad_runtime_values_and_takes_integers(start_node, ros_node):
    """Issue 12 item 9: t_sup = 300 set at runtime overflowed cosh in the service callback and killed
    the node; an integer literal was refused for a float. Now: refused with the range, old value kept,
    and t_sup = 1 (INTEGER) plans exactly like 1.0."""
    node, _, ex = ros_node
    got = _subscribe(node)
    proc = start_node("watschel_lip.lip_node", extra=["--params-file", str(PAPER)])
    assert spin_for(ex, lambda: all(got.values()), 30), proc.output()
    old = load_config(PAPER).t_sup
    for bad, words in ((300.0, "t_sup must be in [0.03193, 3.193] s"), (50.0, "t_sup must be in"),
                       (1e-300, "t_sup must be in"), (float("nan"), "must be a finite number")):
        result = _set(node, ex, {"t_sup": bad})[0]
        assert not result.successful and words in result.reason, result.reason
        assert proc.proc.poll() is None, proc.output()
        assert _get(node, ex, ["t_sup"]) == [old]
    assert "rejected parameter change {'t_sup': 300.0}" in proc.output()
    n_before = len(got["footsteps"])
    result = _set(node, ex, {"t_sup": 1})[0]
    assert result.successful, result.reason
    assert spin_for(ex, lambda: len(got["footsteps"]) > n_before, 10), proc.output()
    _check_footsteps(got["footsteps"][-1], load_config(PAPER).with_values(t_sup=1.0).plan())
    assert _get(node, ex, ["t_sup"]) == [1]


def test_lip_node_walks_on_after_the_last_step_and_refuses_non_booleans(start_node, ros_node):
    """stop_at_end:=false at start plans the walk on (s_y* all 1.25); at runtime 1 (an integer) and
    "no" are refused with the reason while the node keeps its value, true brings the stop back."""
    node, _, ex = ros_node
    got = _subscribe(node)
    proc = start_node("watschel_lip.lip_node", extra=["--params-file", str(PAPER), "-p", "stop_at_end:=false"])
    assert spin_for(ex, lambda: all(got.values()), 30), proc.output()
    cfg = load_config(PAPER)
    walk_on = cfg.with_values(stop_at_end=False).plan()
    _check_footsteps(got["footsteps"][0], walk_on)
    np.testing.assert_allclose(walk_on.modified_steps()[:, 1], 1.25, atol=1e-9)
    n_before = len(got["footsteps"])
    for bad in (1, "no", 0.0):
        result = _set(node, ex, {"stop_at_end": bad})[0]
        assert not result.successful and "'stop_at_end' must be true or false" in result.reason, result.reason
        assert proc.proc.poll() is None, proc.output()
    result = _set(node, ex, {"stop_at_end": True})[0]
    assert result.successful, result.reason
    assert spin_for(ex, lambda: len(got["footsteps"]) > n_before, 10), proc.output()
    assert len(got["footsteps"]) == n_before + 1  # the refused values published nothing
    _check_footsteps(got["footsteps"][-1], cfg.plan())


def test_lip_node_reports_unreachable_plan(start_node, ros_node):
    """Kajita's example starts with the CoM over the support foot: Watschel cannot lean that far.
    Footsteps and path are still published, the task sequence is not."""
    node, _, ex = ros_node
    got = _subscribe(node)
    proc = start_node("watschel_lip.lip_node",
                      extra=["--params-file", str(ROOT / "config/lip_kajita.yaml")])
    assert proc.wait_for_output("plan not reachable by Watschel", 30), proc.output()
    assert "keyframe 0 (t = 0.0000 s, support phase 0 on the right foot" in proc.output()
    assert spin_for(ex, lambda: got["footsteps"] and got["com_path"], 10)
    assert not spin_for(ex, lambda: got[TASK_TOPIC], 1.5)


@pytest.mark.parametrize("override, words", [
    ("tsup:=0.5", "unknown parameter(s) ['tsup']"),
    ("z_c:=-1.0", "z_c must be > 0"),
    ("t_sup:=300.0", "t_sup must be in [0.03193, 3.193] s"),  # issue 12 item 9: overflowed cosh
    ("t_sup:=.nan", "t_sup' must be a finite number, got nan"),
    ("t_sup:=fast", "t_sup' must be a finite number, got 'fast'"),
    ("stop_at_end:=1", "'stop_at_end' must be true or false, got 1"),
])
def test_lip_node_rejects_bad_start_parameters(start_node, override, words):
    """Without --params-file (config_file's lip_paper.yaml gives the defaults): rcl drops a `-p` whose
    type differs from the file's value for that name without a word, so `t_sup:=fast` would not arrive."""
    proc = start_node("watschel_lip.lip_node", extra=["-p", override])
    assert proc.proc.wait(30) == 2, proc.output()
    assert words in proc.output()


def test_lip_plan_through_ik_node_to_joint_sequence(start_node, ros_node, geometry, servos):
    """The whole chain over DDS: lip_node -> task_keyframe_sequence -> ik_node -> keyframe_sequence."""
    node, _, ex = ros_node
    got = []
    node.create_subscription(JointTrajectory, "keyframe_sequence", got.append, sequence_qos())
    start_node("watschel_ik.ik_node")
    lip = start_node("watschel_lip.lip_node", extra=["--params-file", str(PAPER)])
    assert spin_for(ex, lambda: got, 30), lip.output()
    seq = KeyframeSequence.from_msg(got[0]).validate(geometry)
    tk = load_config(PAPER).task_keyframes(geometry, servos)
    np.testing.assert_allclose(seq.positions, tk.joints, atol=1e-12)
    np.testing.assert_allclose(seq.times, tk.times, atol=1e-9)
