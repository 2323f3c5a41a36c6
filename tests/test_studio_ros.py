"""Keyframe studio, publish: the edited gait goes out on keyframe_sequence exactly as joint_sequence() makes it."""
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory

from conftest import spin_for
from watschel_core.names import TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence
from watschel_studio.app import Studio
from watschel_studio.editing import GaitDocument, StudioError

ROOT = Path(__file__).resolve().parents[1]


def test_publish_from_a_worker_thread_reaches_a_subscriber(ros_node, tmp_path, geometry, servos):
    node, _, ex = ros_node
    got = []
    node.create_subscription(JointTrajectory, TOPIC, got.append, sequence_qos())
    p = tmp_path / "paper.yaml"
    shutil.copy(ROOT / "config" / "gaits" / "paper.yaml", p)
    doc = GaitDocument(p, geometry, servos)
    doc.select(3)
    doc.add([0.082, -0.1, 0.0, 0.005], "probe")
    seq = doc.sequence("sim", cycles=1)
    result = {}
    # the studio publishes from a worker thread (GUI callbacks never block): rclpy must cope
    t = threading.Thread(target=lambda: result.setdefault("n", Studio.publish(seq, TOPIC, timeout=10.0)))
    t.start()
    assert spin_for(ex, lambda: bool(got), 15.0), "no sequence arrived"
    t.join(15)
    assert result["n"] == 1
    back = KeyframeSequence.from_msg(got[0])
    np.testing.assert_allclose(back.times, seq.times, atol=1e-9)
    np.testing.assert_allclose(back.positions, seq.positions, atol=1e-12)
    assert len(seq.times) == 3 + 5 + 1


def test_invalid_gait_is_not_published(tmp_path, geometry, servos):
    p = tmp_path / "paper.yaml"
    shutil.copy(ROOT / "config" / "gaits" / "paper.yaml", p)
    doc = GaitDocument(p, geometry, servos)
    doc.set_cycles(200)  # more keyframes than sequence.max_keyframes
    with pytest.raises(StudioError, match="keyframes"):
        doc.sequence("real")
