"""twin_node across processes over real DDS: plays keyframe_sequence, joint_states follows sample(t) (issue 4);
its parameters, falls, bounded recording, replaced sequences and two publishers (issue 12, items 9, 12, 13)."""
import json
import re
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PointStamped, PoseStamped
from rcl_interfaces.msg import ParameterType
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from conftest import get_parameters, set_parameters, spin_for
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
    imus = []
    node.create_subscription(Imu, "imu", imus.append, 100)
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
    # the IMU (issue 14): standing still at the end, 1 g up plus the model's bias and noise, no orientation
    from watschel_sim.imu import ImuNoise
    noise = ImuNoise()
    last = imus[-1]
    assert last.header.frame_id == "base_link" and last.orientation_covariance[0] == -1.0
    assert abs(last.linear_acceleration.z - 9.80665) < noise.accel_bias_3sigma[2] + 5 * noise.accel_sigma + 0.05
    assert np.linalg.norm([last.angular_velocity.x, last.angular_velocity.y, last.angular_velocity.z]) < 0.6
    assert last.angular_velocity_covariance[0] == pytest.approx(noise.gyro_sigma ** 2)
    assert last.linear_acceleration_covariance[8] == pytest.approx(noise.accel_sigma ** 2)
    assert _t(last) > t0 + seq.duration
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
    wall0, sim0 = time.monotonic(), _t_clock(clocks[-1])
    spin_for(ex, lambda: False, 2.0)
    ratio = (_t_clock(clocks[-1]) - sim0) / (time.monotonic() - wall0)
    assert 3.0 < ratio < 6.0, ratio  # 5x, less what the 2-core machine can't keep up with
    assert proc.stop() == 0


def test_twin_node_rejects_bad_parameters(start_node):
    """12.9: an integer literal is a number, not an InvalidParameterTypeException; NaN, inf and a rate
    that would allocate 99.5 GiB per tick are refused at start: one line, exit 2."""
    for value, message in (("-1", "parameter 'rate' must be in (0, 100], got -1"),
                           ("-1.0", "parameter 'rate' must be in (0, 100], got -1.0"),
                           ("1e9", "parameter 'rate' must be in (0, 100], got 1000000000.0"),
                           (".nan", "parameter 'rate' must be a finite number in (0, 100], got nan"),
                           (".inf", "parameter 'rate' must be a finite number in (0, 100], got inf"),
                           ("fast", "parameter 'rate' must be a finite number in (0, 100], got 'fast'")):
        proc = start_node("watschel_sim.twin_node", {"rate": value})
        assert proc.proc.wait(30) == 2, (value, proc.output())
        out = proc.output()
        assert message in out and "Traceback" not in out, (value, out)
    for params, message in (({"settle": ".nan"}, "parameter 'settle' must be a finite number"),
                            ({"publish_rate": "0"}, "parameter 'publish_rate' must be in (0, 1000]"),
                            ({"video": "1"}, "parameter 'video' must be true or false"),
                            ({"foot": "steel"}, "unknown foot design 'steel'")):
        proc = start_node("watschel_sim.twin_node", params)
        assert proc.proc.wait(30) == 2, (params, proc.output())
        assert message in proc.output() and "Traceback" not in proc.output(), (params, proc.output())


def _set(node, ex, name, value):
    """Set one twin_node parameter at runtime (the set_parameters service): the SetParametersResult."""
    return set_parameters(node, ex, "twin_node", {name: value}, wait=20.0)[0]


def _get(node, ex, name):
    v = get_parameters(node, ex, "twin_node", [name], wait=20.0)[0]
    return v.integer_value if v.type == ParameterType.PARAMETER_INTEGER else v.double_value


def test_twin_node_integer_rate_and_refused_runtime_changes(start_node, ros_node):
    """12.9: `rate:=2` (an integer) runs; a bad runtime change is refused with the reason, the node keeps
    running with the old value; a good one (an integer again) is taken."""
    node, _, ex = ros_node
    proc = start_node("watschel_sim.twin_node", {"rate": "2"})
    assert proc.wait_for_output("twin_node ready", 30) and "rate 2.0x" in proc.output(), proc.output()
    for value, reason in ((-1, "must be in (0, 100], got -1"), (float("nan"), "must be a finite number in (0, 100], got nan"),
                          (1e9, "must be in (0, 100]")):
        r = _set(node, ex, "rate", value)
        assert not r.successful and "parameter 'rate'" in r.reason and reason in r.reason, (value, r.reason)
    assert _get(node, ex, "rate") == 2
    r = _set(node, ex, "foot", 1)
    assert not r.successful and "parameter 'foot' must be a string, got 1" in r.reason
    r = _set(node, ex, "foot", "tpu_table")
    assert not r.successful and "parameter 'foot' is read at start only" in r.reason
    assert proc.wait_for_output("rejected parameter change", 10)
    assert proc.proc.poll() is None
    r = _set(node, ex, "rate", 3)
    assert r.successful and _get(node, ex, "rate") == 3
    assert proc.proc.poll() is None and "Traceback" not in proc.output()
    assert proc.stop() == 0


FALLING = [0.0, 0.785, 0.0, 0.785]  # both hips straight, both knees bent: the twin tips over (at about 0.7 s)


def _reports(node):
    got = []
    node.create_subscription(String, "walk_report", lambda m: got.append(json.loads(m.data)), sequence_qos())
    return got


def test_twin_node_logs_a_fall_once_and_reports_a_late_one_with_its_run(start_node, ros_node, tmp_path):
    """12.12: the twin falls 0.2 s after the report window (settle 0) of the sequence that tipped it: that
    run's report says so, and "fell at" is logged once, not at 100 Hz."""
    node, _, ex = ros_node
    got = _reports(node)
    out = tmp_path / "r"
    proc = start_node("watschel_sim.twin_node", {"rate": 1.0, "report_dir": str(out), "video": "false",
                                                  "settle": 0.0})
    pub = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
    assert spin_for(ex, lambda: pub.get_subscription_count() > 0, 30), proc.output()
    pub.publish(KeyframeSequence([0.5], [FALLING]).to_msg())
    assert spin_for(ex, lambda: len(got) >= 2, 30), proc.output()
    first, late = got[0], got[1]
    assert not first["fell"] and first["duration_s"] == pytest.approx(0.5, abs=2e-3)
    assert late["fell"] and late["fell_after_window"] and late["run"] == first["run"] == 1
    assert 0.5 < late["fall_time_s"] < 2.0 and "fell at t" in late["message"]
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["fell"] and on_disk["fell_after_window"] and on_disk["distance_m"] == first["distance_m"]
    spin_for(ex, lambda: False, 3.0)  # the twin lies on the floor: 300 ticks
    assert proc.output().count("fell at t") == 1, proc.output()
    assert "its report in" in proc.output() and proc.proc.poll() is None
    assert proc.stop() == 0


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:")) / 1024


def test_twin_node_bounds_its_recording(start_node, ros_node, tmp_path, geometry):
    """12.12: with report_dir, a 60 s sequence is recorded for report_max_s only; memory stops growing."""
    node, _, ex = ros_node
    got = _reports(node)
    proc = start_node("watschel_sim.twin_node", {"rate": 5.0, "report_dir": str(tmp_path / "r"), "video": "false",
                                                  "report_max_s": 2.0})
    pub = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
    assert spin_for(ex, lambda: pub.get_subscription_count() > 0, 30), proc.output()
    stand = standing_joints()
    pub.publish(KeyframeSequence([1.0, 60.0], [stand, np.clip(stand + 0.05, geometry.lower, geometry.upper)]).to_msg())
    assert spin_for(ex, lambda: bool(got), 30), proc.output()
    s = got[0]
    assert s["truncated"] and s["recorded_s"] == 2.0 and s["duration_s"] == pytest.approx(2.0, abs=2e-3)
    assert "recorded the first 2 s only (parameter report_max_s)" in proc.output()
    rss0 = _rss_mb(proc.proc.pid)
    spin_for(ex, lambda: False, 4.0)  # 20 s more of the sequence at rate 5: 9 MB if it were still recorded
    assert _rss_mb(proc.proc.pid) - rss0 < 4.0
    assert proc.stop() == 0


def test_twin_node_reports_a_replaced_sequence_and_names_both_publishers(start_node, ros_node, tmp_path):
    """12.13: two publishers 3 ms apart: the log says which sequence replaced which, with the publishers on
    the topic. 12.12: a sequence replaced while it plays gets its report (up to the replacement), beside
    the last one's."""
    node, ctx, ex = ros_node
    got = _reports(node)
    out = tmp_path / "r"
    proc = start_node("watschel_sim.twin_node", {"rate": 2.0, "report_dir": str(out), "video": "false",
                                                  "settle": 0.2})
    other = rclpy.create_node("second_publisher", context=ctx)
    ex.add_node(other)
    pub_a = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
    pub_b = other.create_publisher(JointTrajectory, TOPIC, sequence_qos())
    assert spin_for(ex, lambda: pub_a.get_subscription_count() > 0 and pub_b.get_subscription_count() > 0, 30)
    spin_for(ex, lambda: False, 1.0)  # the twin's graph learns the publishers' node names a little later
    stand = standing_joints()
    long = KeyframeSequence([0.5, 3.0], [stand, stand])
    pub_a.publish(long.to_msg(frame_id="from_a"))
    time.sleep(0.003)
    pub_b.publish(long.to_msg(frame_id="from_b"))
    assert spin_for(ex, lambda: "replaced sequence #1" in proc.output(), 20), proc.output()
    line = next(line for line in proc.output().splitlines() if "replaced sequence #1" in line)
    # two writers: DDS does not order their samples, so either may arrive first (and the last one wins)
    m = re.search(r"sequence #2 \(2 keyframes, 3\.000 s, frame_id '(from_[ab])', sent [0-9:.]+\) replaced sequence "
                  r"#1 \(2 keyframes, 3\.000 s, frame_id '(from_[ab])', sent [0-9:.]+\) 0\.0[0-9]+ s \(sim\) after", line)
    assert m and {m.group(1), m.group(2)} == {"from_a", "from_b"}, line
    assert f"2 publisher(s) on {TOPIC}" in line and node.get_name() in line and "second_publisher" in line, line
    spin_for(ex, lambda: False, 0.5)  # #2 plays about 1 s of its 3 s, then #3 replaces it
    pub_a.publish(KeyframeSequence([0.4], [stand]).to_msg(frame_id="from_a_again"))
    assert spin_for(ex, lambda: bool(got), 40), proc.output()
    replaced = json.loads((out / "run_2_replaced" / "summary.json").read_text())
    assert replaced["run"] == 2 and replaced["replaced_by"].startswith("#3 (1 keyframes, 0.400 s, frame_id 'from_a_again'")
    assert 0 < replaced["duration_s"] < 3.0 and replaced["sequence"].startswith("#2 (2 keyframes")  # of 3.2 s
    assert got[0]["run"] == 3 and got[0]["duration_s"] == pytest.approx(0.6, abs=2e-3) and len(got) == 1
    log = proc.output()
    # #1 lived 3 ms: a tick of the twin may or may not have stepped it in between
    assert ("run 1 was replaced before the twin stepped it: nothing to report" in log
            or (out / "run_1_replaced" / "summary.json").is_file()), log
    assert "run 2 was replaced after" in log and proc.proc.poll() is None
    ex.remove_node(other)
    other.destroy_node()
    assert proc.stop() == 0


def _t_clock(msg):
    return msg.clock.sec + msg.clock.nanosec * 1e-9
