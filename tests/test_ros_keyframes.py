"""Across processes over real DDS: keyframe_publisher, ik_node, the script API."""
import subprocess
import sys
import time

import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory

from conftest import ROOT, get_parameters, set_parameters, spin_for
from watschel_core.messages import trajectory_msg
from watschel_core.names import POSE_NAMES, TASK_TOPIC, TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence
from watschel_ik.kinematics import inverse
from watschel_keyframes import load_gait
from watschel_keyframes.gait import DEFAULT_GAIT


def subscribe(node, topic=TOPIC):
    got = []
    node.create_subscription(JointTrajectory, topic, got.append, sequence_qos())
    return got


def test_publisher_node_sends_exact_sequence(start_node, ros_node):
    node, _, ex = ros_node
    got = subscribe(node)
    proc = start_node("watschel_keyframes.publisher_node", {"gait": "paper", "profile": "real", "cycles": 3})
    assert spin_for(ex, lambda: got, 20), proc.output()
    seq = KeyframeSequence.from_msg(got[0])
    expected = load_gait("paper").joint_sequence("real", 3)
    np.testing.assert_array_equal(seq.positions, expected.positions)
    np.testing.assert_allclose(seq.times, expected.times, atol=1e-9)
    assert "published gait 'paper' profile 'real': 16 keyframes" in proc.output()


def test_late_subscriber_gets_latched_sequence(start_node, ros_node):
    node, _, ex = ros_node
    proc = start_node("watschel_keyframes.publisher_node", {"gait": "paper", "profile": "sim", "cycles": 1})
    assert proc.wait_for_output("published gait", 20), proc.output()
    time.sleep(0.5)
    got = subscribe(node)  # subscribes after the one and only publish
    assert spin_for(ex, lambda: got, 10)
    assert len(got[0].points) == 8


def test_publisher_rejects_bad_gait(start_node, ros_node, tmp_path):
    node, _, ex = ros_node
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "config/gaits/paper.yaml").read_text().replace("hip_z: 0.078", "hip_z: 0.2", 1))
    got = subscribe(node)
    proc = start_node("watschel_keyframes.publisher_node", {"gait": str(bad)})
    assert proc.wait_for_output("not publishing", 20), proc.output()
    assert "keyframe 'slide_back_first' is unreachable" in proc.output()
    assert not spin_for(ex, lambda: got, 2.0)
    assert proc.proc.poll() is None  # the node keeps running, waiting for a valid parameter


def test_ik_node_converts_task_sequence(start_node, ros_node, geometry, servos):
    node, _, ex = ros_node
    got = subscribe(node)
    pub = node.create_publisher(JointTrajectory, TASK_TOPIC, sequence_qos())
    times, poses, _ = load_gait("paper").task_sequence("real", 1)
    order = [3, 0, 2, 1]  # any joint-name order is accepted
    pub.publish(trajectory_msg(times, poses[:, order], [POSE_NAMES[i] for i in order]))
    proc = start_node("watschel_ik.ik_node", {"method": "analytic"})
    assert spin_for(ex, lambda: got, 20), proc.output()
    seq = KeyframeSequence.from_msg(got[0])
    np.testing.assert_allclose(seq.positions, inverse(poses, geometry, "analytic"), atol=1e-12)
    np.testing.assert_allclose(seq.times, times, atol=1e-9)


def test_ik_node_rejects_unreachable_keyframe(start_node, ros_node):
    node, _, ex = ros_node
    got = subscribe(node)
    pub = node.create_publisher(JointTrajectory, TASK_TOPIC, sequence_qos())
    poses = np.array([[0.083, 0.0, 0.0, 0.0], [0.083, 0.0, 0.0, 0.06]])
    pub.publish(trajectory_msg([0.5, 1.0], poses, POSE_NAMES))
    proc = start_node("watschel_ik.ik_node")
    assert proc.wait_for_output("rejected task sequence", 20), proc.output()
    assert "keyframe 1 unreachable" in proc.output() and "leg 2 (left)" in proc.output()
    assert not spin_for(ex, lambda: got, 2.0)


def _keyframes(cycles: int) -> int:
    """Keyframes of the default gait (the publisher's and the example's) with `cycles` cycles."""
    g = load_gait(DEFAULT_GAIT)
    return len(g.start) + len(g.cycle) * cycles + len(g.end)


def test_script_api_example(ros_node):
    node, _, ex = ros_node
    got = subscribe(node)
    p = subprocess.Popen([sys.executable, str(ROOT / "examples/publish_sequence.py"), "--cycles", "2"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert spin_for(ex, lambda: got, 20)
    out, _ = p.communicate(timeout=20)
    assert p.returncode == 0, out
    n = _keyframes(2)   # the default gait, start + 2 cycles + end
    assert f"published {n} keyframes" in out and "to 1 subscriber(s)" in out
    assert len(got[0].points) == n


def test_script_api_rejects_invalid_sequence():
    from watschel_core.sequence import SequenceError
    from watschel_keyframes.ros import publish_sequence
    with pytest.raises(SequenceError, match="right_hip_joint"):
        publish_sequence(KeyframeSequence([1.0], [[0.5, 0, 0, 0]]), timeout=0.1)


def test_publisher_republishes_on_parameter_change(start_node, ros_node):
    node, _, ex = ros_node
    got = subscribe(node)
    proc = start_node("watschel_keyframes.publisher_node", {"cycles": 1})
    assert spin_for(ex, lambda: got, 20), proc.output()
    assert len(got[-1].points) == _keyframes(1)
    set_parameters(node, ex, "keyframe_publisher", {"cycles": 2})
    assert spin_for(ex, lambda: len(got) >= 2, 10), proc.output()
    assert len(got[-1].points) == _keyframes(2)


def _set_params(node, ex, service, params):
    return set_parameters(node, ex, service, params)


def _get_param(node, ex, service, name):
    v = get_parameters(node, ex, service, [name])[0]
    return (v.integer_value, v.string_value, v.double_value)[[2, 4, 3].index(v.type)]


def test_publisher_refuses_huge_cycles_at_runtime_and_keeps_running(start_node, ros_node):
    """Issue 12 item 8: cycles = 1000000000 set at runtime built a 4e9-keyframe list and killed the node.
    Now the size is checked first: refused with the reason, cycles stays 1, the last sequence stays."""
    node, _, ex = ros_node
    got = subscribe(node)
    proc = start_node("watschel_keyframes.publisher_node", {"cycles": 1})
    assert spin_for(ex, lambda: got, 20), proc.output()
    service = "/keyframe_publisher/set_parameters"
    t0 = time.monotonic()
    result = _set_params(node, ex, service, {"cycles": 1_000_000_000})[0]
    assert time.monotonic() - t0 < 5
    assert not result.successful
    assert f"{_keyframes(1_000_000_000)} keyframes, more than the 100 the firmware can store" in result.reason
    for bad, words in ((1.5, "parameter 'cycles' must be an integer >= -1, got 1.5"), (-2, "must be an integer >= -1"),
                       ("many", "must be an integer >= -1, got 'many'")):
        result = _set_params(node, ex, service, {"cycles": bad})[0]
        assert not result.successful and words in result.reason, result.reason
    result = _set_params(node, ex, service, {"method": "closest"})[0]
    assert not result.successful and "parameter 'method' must be one of 'grid', 'lattice', 'analytic'" in result.reason
    result = _set_params(node, ex, service, {"profile": "fast"})[0]
    assert not result.successful and "no timing profile 'fast'" in result.reason
    assert proc.proc.poll() is None, proc.output()
    assert _get_param(node, ex, "/keyframe_publisher/get_parameters", "cycles") == 1
    assert "rejected parameter change {'cycles': 1000000000}" in proc.output()
    assert len(got) == 1  # nothing republished
    result = _set_params(node, ex, service, {"cycles": 2})[0]
    assert result.successful and spin_for(ex, lambda: len(got) == 2, 10)
    assert len(got[-1].points) == _keyframes(2)


def test_publisher_huge_cycles_at_start_is_logged_and_waits(start_node, ros_node):
    node, _, ex = ros_node
    proc = start_node("watschel_keyframes.publisher_node", {"cycles": 1_000_000_000})
    assert proc.wait_for_output("not publishing", 20), proc.output()
    assert f"gait '{DEFAULT_GAIT}' with 1000000000 cycle(s) has {_keyframes(1_000_000_000)} keyframes" in proc.output()
    assert proc.proc.poll() is None


@pytest.mark.parametrize("module, override, words", [
    ("watschel_keyframes.publisher_node", "cycles:=1.5", "keyframe_publisher: error: parameter 'cycles' must be an "
                                                         "integer >= -1, got 1.5"),
    ("watschel_keyframes.publisher_node", "method:=closest", "parameter 'method' must be one of"),
    ("watschel_ik.ik_node", "method:=closest", "ik_node: error: parameter 'method' must be one of 'grid', 'lattice', "
                                               "'analytic', got 'closest'"),
    ("watschel_ik.ik_node", "method", "ik_node: error: failed to initialize rcl: Couldn't parse parameter override"),
])
def test_nodes_refuse_bad_start_parameters_in_one_line(start_node, module, override, words):
    proc = start_node(module, extra=["-p", override])
    assert proc.proc.wait(30) == 2, proc.output()
    out = proc.output()
    assert words in out and "Traceback" not in out, out


def test_ik_node_method_at_runtime(start_node, ros_node):
    node, _, ex = ros_node
    proc = start_node("watschel_ik.ik_node")
    result = _set_params(node, ex, "/ik_node/set_parameters", {"method": 3})[0]
    assert not result.successful and "must be one of 'grid', 'lattice', 'analytic', got 3" in result.reason
    assert _set_params(node, ex, "/ik_node/set_parameters", {"method": "analytic"})[0].successful
    assert proc.proc.poll() is None


def test_ik_node_refuses_times_past_the_contract(start_node, ros_node):
    """Issue 12 item 11: a task keyframe at sec = 2^31 - 1 was republished with a wrapped negative sec.
    The contract bounds every step by sequence.max_dt (65.535 s, the firmware's u16 ms)."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectoryPoint
    node, _, ex = ros_node
    got = subscribe(node)
    pub = node.create_publisher(JointTrajectory, TASK_TOPIC, sequence_qos())
    msg = JointTrajectory(joint_names=list(POSE_NAMES))
    for sec in (1, 2**31 - 1):
        msg.points.append(JointTrajectoryPoint(positions=[0.083, 0.0, 0.0, 0.0],
                                               time_from_start=Duration(sec=sec, nanosec=999_999_999)))
    pub.publish(msg)
    proc = start_node("watschel_ik.ik_node")
    assert proc.wait_for_output("rejected task sequence", 20), proc.output()
    assert "keyframe 1: time 2.14748e+09 s" in proc.output() and "sequence.max_dt" in proc.output()
    assert not spin_for(ex, lambda: got, 2.0)
    assert proc.proc.poll() is None
