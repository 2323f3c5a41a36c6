"""twin_node across processes over real DDS: plays keyframe_sequence, joint_states follows sample(t) (issue 4)."""
import re

import numpy as np
from geometry_msgs.msg import PointStamped, PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from conftest import spin_for
from watschel_core.config import load_geometry
from watschel_core.messages import trajectory_msg
from watschel_core.names import TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence
from watschel_sim.model import standing_joints

TOLERANCE = 0.05  # rad: servo lag (kp = 3 N m/rad, ~0.02 rad) plus load and contact compliance


def test_twin_node_plays_sequence_and_joint_states_follow_sample(start_node, ros_node):
    node, _, ex = ros_node
    g = load_geometry()
    stand = standing_joints()
    # slow motion (< 0.2 rad/s, well under the 50 deg/s servo limit): bend both knees, lean, come back
    q = np.array([stand + [-0.05, 0.1, -0.05, 0.1], stand + [0.0, 0.0, -0.15, 0.15], stand])
    seq = KeyframeSequence([1.0, 2.0, 3.0], np.clip(q, g.lower, g.upper))
    states, clocks, gcoms, bases = [], [], [], []
    node.create_subscription(JointState, "joint_states", states.append, 100)
    node.create_subscription(Clock, "/clock", clocks.append, 100)
    node.create_subscription(PointStamped, "gcom", gcoms.append, 100)
    node.create_subscription(PoseStamped, "base_pose", bases.append, 100)
    pub = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
    proc = start_node("watschel_sim.twin_node", {"rate": 1.0})
    assert proc.wait_for_output("twin_node ready", 30), proc.output()
    assert spin_for(ex, lambda: states and pub.get_subscription_count() > 0, 20), proc.output()

    # an invalid sequence (knee outside its limits) is logged and ignored
    bad = KeyframeSequence([0.5], np.array([[0.0, 2.0, 0.0, 0.0]]))
    pub.publish(trajectory_msg(bad.times, bad.positions, g.joint_names))
    assert proc.wait_for_output("invalid keyframe_sequence ignored", 10), proc.output()
    assert "right_knee_joint" in proc.output()

    pub.publish(seq.to_msg())
    assert proc.wait_for_output("playing 3 keyframes", 10), proc.output()
    t0 = float(re.search(r"playing 3 keyframes .* t0 = ([0-9.]+) s", proc.output()).group(1))
    states.clear()
    assert spin_for(ex, lambda: states and _t(states[-1]) > t0 + seq.duration + 0.3, 20), proc.output()

    names = states[0].name
    assert len(names) == 16 and {"right_knee_parallel_joint", "left_lower_pin_joint"} <= set(names)
    cols = [names.index(n) for n in g.joint_names]
    t = np.array([_t(m) for m in states]) - t0
    pos = np.array([np.array(m.position)[cols] for m in states])
    keep = t > 0
    err = np.abs(pos[keep] - seq.sample(t[keep], start=stand))
    assert err.max() < TOLERANCE, f"max |joint_states - sample(t)| = {err.max():.4f} rad"
    assert np.ptp(pos[keep], axis=0).max() > 0.1  # it really moved
    # mimic joints are published consistently: knee bracket stays parallel (-delta_11)
    k = names.index("right_knee_parallel_joint")
    np.testing.assert_allclose(np.array([m.position[k] for m in states]), -pos[:, 0], atol=1e-3)
    assert clocks and gcoms and bases
    assert abs(gcoms[-1].point.z) == 0.0 and abs(gcoms[-1].point.y) < 0.03
    assert 0.05 < bases[-1].pose.position.z < 0.12
    assert proc.proc.poll() is None
    assert proc.stop() == 0


def _t(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_twin_node_rate_runs_faster_than_real_time(start_node, ros_node):
    node, _, ex = ros_node
    clocks = []
    node.create_subscription(Clock, "/clock", clocks.append, 100)
    proc = start_node("watschel_sim.twin_node", {"rate": 5.0})
    assert spin_for(ex, lambda: clocks, 30), proc.output()
    import time

    wall0, sim0 = time.monotonic(), _t_clock(clocks[-1])
    spin_for(ex, lambda: False, 2.0)
    ratio = (_t_clock(clocks[-1]) - sim0) / (time.monotonic() - wall0)
    assert 3.0 < ratio < 6.0, ratio  # 5x, less what the 2-core machine can't keep up with
    assert proc.stop() == 0


def test_twin_node_rejects_bad_parameters(start_node):
    proc = start_node("watschel_sim.twin_node", {"rate": -1.0})
    assert proc.proc.wait(30) == 2
    assert "parameter 'rate' must be > 0" in proc.output()
    proc = start_node("watschel_sim.twin_node", {"foot": "steel"})
    assert proc.proc.wait(30) == 2
    assert "unknown foot design 'steel'" in proc.output()


def _t_clock(msg):
    return msg.clock.sec + msg.clock.nanosec * 1e-9
