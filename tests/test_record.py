"""Recording runs as rosbag2 MCAP bags (issue 13, Recording): twin_node records over real DDS, two
independent readers (rosbags' Reader, the `mcap` package) read the bag back, and `watschel-sim replay`
plays the recorded sequence in the twin and walks the same distance."""
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from trajectory_msgs.msg import JointTrajectory

from conftest import set_parameters, spin_for
from watschel_core.bag import BagError, BagRecorder, read_messages
from watschel_core.config import load_geometry
from watschel_core.names import TASK_TOPIC, TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence
from watschel_keyframes.gait import gait_path, load_gait
from watschel_sim.description import load_feet

TYPES = {"/keyframe_sequence": "trajectory_msgs/msg/JointTrajectory",
         "/task_keyframe_sequence": "trajectory_msgs/msg/JointTrajectory",
         "/joint_states": "sensor_msgs/msg/JointState", "/gcom": "geometry_msgs/msg/PointStamped",
         "/base_pose": "geometry_msgs/msg/PoseStamped", "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}


def read_both(bag: Path):
    """{topic: (type, [t_ns])} from rosbags' Reader and from the mcap package's reader of the .mcap file."""
    with Reader(bag) as r:
        a = {c.topic: (c.msgtype, []) for c in r.connections}
        for c, t, _ in r.messages():
            a[c.topic][1].append(t)
    files = list(bag.glob("*.mcap"))
    assert len(files) == 1, files
    with open(files[0], "rb") as f:
        reader = make_reader(f)
        b = {ch.topic: (reader.get_summary().schemas[ch.schema_id].name, [])
             for ch in reader.get_summary().channels.values()}
        for _, ch, msg in reader.iter_messages(log_time_order=False):
            assert ch.message_encoding == "cdr"
            b[ch.topic][1].append(msg.log_time)
    return a, b


@pytest.fixture(scope="module")
def gait_seq():
    gait = load_gait(gait_path("paper"))
    return gait.joint_sequence("sim", 6, geometry=load_geometry())


def record_walk(start_node, ros_node, tmp_path, seq):
    """twin_node with `record` plays `seq` over DDS (plus one task sequence and one /diagnostics); the bag."""
    node, _, ex = ros_node
    pub = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
    task = node.create_publisher(JointTrajectory, TASK_TOPIC, sequence_qos())
    diag = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
    twin = start_node("watschel_sim.twin_node", {"rate": 4.0, "record": str(tmp_path / "bags")})
    assert twin.wait_for_output("twin_node ready", 30), twin.output()
    assert spin_for(ex, lambda: pub.get_subscription_count() >= 2 and diag.get_subscription_count() > 0, 20)
    task.publish(seq.to_msg())  # any JointTrajectory: the recorder keeps the bytes as they came
    diag.publish(DiagnosticArray(status=[DiagnosticStatus(name="test", message="ok")]))
    pub.publish(seq.to_msg())
    assert twin.wait_for_output("playing", 10), twin.output()
    spin_for(ex, lambda: False, (seq.duration + 1.5) / 4.0 + 0.5)
    assert twin.stop() == 0, twin.log.read_text()
    bags = list((tmp_path / "bags").iterdir())
    assert len(bags) == 1 and re.fullmatch(r"twin_node_\d{8}_\d{6}", bags[0].name), bags
    assert "bag closed:" in twin.log.read_text()
    return bags[0]


def test_twin_node_records_a_bag_both_readers_agree_and_replay_walks_the_same(start_node, ros_node, tmp_path,
                                                                              gait_seq):
    bag = record_walk(start_node, ros_node, tmp_path, gait_seq)
    assert (bag / "metadata.yaml").is_file()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    offered = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
               for t in meta["topics_with_message_count"]}
    assert all(offered.values()), offered                  # every topic says how it was offered
    assert "transient_local" in str(offered["/keyframe_sequence"]).lower() or \
        "durability: 1" in str(offered["/keyframe_sequence"]), offered["/keyframe_sequence"]
    assert meta["custom_data"]["watschel.foot"] == load_feet().default
    assert json.loads(meta["custom_data"]["watschel.servo"])["speed_deg_s"] > 0
    a, b = read_both(bag)
    assert set(a) == set(TYPES) and {t: v[0] for t, v in a.items()} == TYPES
    assert {t: v[0] for t, v in b.items()} == TYPES
    for topic, (_, times) in a.items():
        assert times == b[topic][1], topic                  # the same messages, the same times
        assert times == sorted(times) and len(set(times)) == len(times), topic
    counts = {t: len(v[1]) for t, v in a.items()}
    assert counts["/keyframe_sequence"] == counts["/task_keyframe_sequence"] == counts["/diagnostics"] == 1
    wall = (gait_seq.duration + 1.5) / 4.0                  # at least this long, at 100 Hz
    assert min(counts[t] for t in ("/joint_states", "/gcom", "/base_pose")) > 100 * wall * 0.8, counts
    msgs = read_messages(str(bag), {"/keyframe_sequence"})
    back = KeyframeSequence.from_msg(msgs[0][3])         # the rosbags message, duck-typed
    np.testing.assert_allclose(back.times, gait_seq.times)
    np.testing.assert_allclose(back.positions, gait_seq.positions)
    # replay: the recorded sequence, played again in the twin, walks the same distance
    out = subprocess.run([sys.executable, "-m", "watschel_sim.cli", "replay", str(bag)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    m = re.search(r"distance (-?[0-9.]+) cm \(recorded (-?[0-9.]+) cm, difference ([-+][0-9.]+) mm\)", out.stdout)
    assert m, out.stdout
    assert abs(float(m.group(1))) > 1.0, out.stdout       # it walked
    assert abs(float(m.group(3))) < 1.0, out.stdout


def test_replay_refuses_a_missing_or_corrupt_bag(tmp_path):
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "metadata.yaml").write_text("rosbag2_bagfile_information: [not a bag\n")
    rec = BagRecorder(str(tmp_path / "truncated"))        # a real bag whose .mcap lost its end
    rec.add("/x", "std_msgs/msg/String")
    rec.write("/x", bytes([0, 1, 0, 0, 4, 0, 0, 0]) + b"abc\0")
    rec.close()
    (mcap_file,) = (tmp_path / "truncated").glob("*.mcap")
    mcap_file.write_bytes(mcap_file.read_bytes()[:100])
    for path in (tmp_path / "missing", corrupt, tmp_path / "truncated"):
        out = subprocess.run([sys.executable, "-m", "watschel_sim.cli", "replay", str(path)],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr
        assert out.stderr.startswith("watschel-sim replay: error:") and str(path) in out.stderr


def test_recorder_is_bounded_and_refuses_an_existing_bag(tmp_path):
    rec = BagRecorder(str(tmp_path / "b"), max_bytes=100)
    rec.add("/x", "std_msgs/msg/String")
    data = bytes([0, 1, 0, 0, 4, 0, 0, 0]) + b"abc\0"  # CDR header + String "abc"
    assert all(rec.write("/x", data, t) for t in range(1, 9))
    assert not rec.write("/x", data, 9) and "size limit" in rec.stopped and not rec.open
    assert [m.data for *_, m in read_messages(str(tmp_path / "b"))] == ["abc"] * 8
    with pytest.raises(BagError, match="exists already"):
        BagRecorder(str(tmp_path / "b"))
    other = BagRecorder(str(tmp_path / "c"))
    with pytest.raises(BagError, match="not in the ROS 2 Jazzy typestore"):
        other.add("/y", "no_msgs/msg/Nothing")
    other.close()


def test_servo_bridge_node_records_its_diagnostics_and_record_is_start_only(start_node, ros_node, tmp_path, gait_seq):
    """No chip on the port: the bridge's /diagnostics say so, and they and the sequence it got are in its bag."""
    node, _, ex = ros_node
    pub = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
    bridge = start_node("watschel_servo_bridge.servo_bridge_node",
                        {"port": str(tmp_path / "no-tty"), "diagnostics_period": 0.2, "record": str(tmp_path / "bags")})
    assert bridge.wait_for_output("recording", 30), bridge.output()
    assert spin_for(ex, lambda: pub.get_subscription_count() >= 2, 20), bridge.output()
    pub.publish(gait_seq.to_msg())
    r = set_parameters(node, ex, "/servo_bridge_node/set_parameters", {"record": str(tmp_path / "other")})
    assert not r[0].successful and "start only" in r[0].reason
    spin_for(ex, lambda: False, 1.5)
    assert bridge.stop() == 0, bridge.log.read_text()
    (bag,) = (tmp_path / "bags").iterdir()
    assert bag.name.startswith("servo_bridge_node_")
    a, b = read_both(bag)
    assert {t: v[0] for t, v in a.items()} == {t: v[0] for t, v in b.items()} == {
        t: TYPES[t] for t in ("/keyframe_sequence", "/diagnostics")}
    assert len(a["/keyframe_sequence"][1]) == 1 and len(a["/diagnostics"][1]) >= 3
    diags = [m for *_, m in read_messages(str(bag), {"/diagnostics"})]
    assert any("servo_bridge" in st.name for m in diags for st in m.status)


def test_twin_node_refuses_a_record_folder_it_cannot_write_and_a_runtime_change(start_node, ros_node, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    n = start_node("watschel_sim.twin_node", {"record": str(blocker / "bags")})
    assert n.proc.wait(60) == 2
    out = n.output()
    assert "parameter 'record'" in out and "Traceback" not in out, out
    node, _, ex = ros_node
    twin = start_node("watschel_sim.twin_node", {"record": str(tmp_path / "bags")})
    assert twin.wait_for_output("twin_node ready", 30), twin.output()
    r = set_parameters(node, ex, "/twin_node/set_parameters", {"record": ""})
    assert not r[0].successful and "start only" in r[0].reason
    assert twin.stop() == 0
