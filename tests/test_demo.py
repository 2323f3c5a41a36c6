"""`make demo` end to end (issue 5): LIP plan -> keyframes -> IK -> keyframe_sequence over DDS ->
twin_node (its own process, faster than real time) walks it -> report folder; real processes, bounded time."""
import json
import subprocess
import sys
import time

import imageio.v2 as imageio
import numpy as np
import pytest
from std_msgs.msg import String
from test_record import TYPES, read_both
from trajectory_msgs.msg import JointTrajectory

from conftest import ROOT, spin_for
from watschel_bringup.demo import DEMO_SERVO_SPEED
from watschel_core.names import TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence
from watschel_keyframes.gait import DEFAULT_GAIT
from watschel_sim.twin import Twin
from watschel_sim.walk import PAPER_DISTANCE_M


def test_demo_runs_the_main_job_end_to_end(tmp_path):
    out = tmp_path / "demo"
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "watschel_bringup.demo", "--out", str(out), "--timeout", "90"],
                       capture_output=True, text=True, cwd=ROOT, timeout=170)
    wall = time.monotonic() - t0
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert wall < 150
    text = p.stdout
    # 1. the LIP footstep table, 2. the keyframe table received over DDS, 3. the twin's report
    assert "3D-LIP footsteps of" in text and "received keyframe_sequence over DDS from keyframe_publisher" in text
    assert "lean_left" in text and "swing_right" in text
    assert f"report: {out}" in text and "cm/s" in text and "y amplitude twin" in text
    # the default gait with the profile tuned for the demo's servo speed, the assumption said in the output
    assert f"gait '{DEFAULT_GAIT}'" in text and f"servo {DEMO_SERVO_SPEED:g} deg/s (assumed, not measured" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["foot"] == "tpu_mat" and s["profile"] == f"speed_{DEMO_SERVO_SPEED:g}" and not s["fell"]
    assert s["servo"]["speed_deg_s"] == pytest.approx(DEMO_SERVO_SPEED)   # twin_node's servo_speed parameter
    assert s["speed_m_s"] == pytest.approx(s["distance_m"] / s["duration_s"])
    # the gait played over ROS walks (start, >= 5 s of cycles, end, settle): at least the paper's 5 s distance,
    # by steps: every move reached to 80 %, every swing foot 2 mm up (the constraints, met on this twin)
    assert s["duration_s"] >= 5.0 and s["distance_m"] >= PAPER_DISTANCE_M
    assert s["keyframe_reach"]["min"] >= 0.8 and s["foot_clearance_m"]["min_m"] >= 0.002
    assert "meets the constraints" in text
    assert len(s["step_lengths_m"]) >= 3
    assert s["lip_comparison"]["y_period_twin_s"] > 0
    for name in ("fig14_gcom_xy.png", "fig15_gcom_y.png", "fig16_com_z.png"):
        assert imageio.imread(out / name).std() > 10, name
    assert (out / "walk.mp4").stat().st_size > 10_000
    rows = (out / "gcom.csv").read_text().splitlines()
    assert len(rows) == round(s["duration_s"] * 1000) + 1  # every 1 ms step of the twin, recorded in the node
    # the run's rosbag2 MCAP bag (twin_node's `record`), closed when the demo stopped the twin: both readers
    bags = list((out / "bag").iterdir())
    assert len(bags) == 1, bags
    a, b = read_both(bags[0])
    assert {t: v[0] for t, v in a.items()} == {t: v[0] for t, v in b.items()} == TYPES
    assert len(a["/keyframe_sequence"][1]) == 1 and len(a["/gcom"][1]) > 10 * s["duration_s"]  # 100 Hz wall, rate 5


def test_demo_rejects_bad_arguments(tmp_path):
    for args, message in ((["--cycles", "-1"], "argument --cycles: must be an integer >= 0"),
                          (["--rate", "0"], "argument --rate: must be > 0"),
                          (["--profile", "fast"], "no profile 'fast'"),
                          (["--servo-speed", "5000"], "argument --servo-speed: must be in [0.872665, 10.472] rad/s"),
                          (["--servo-speed", "-1"], "argument --servo-speed: must be >= 0"),
                          (["--gait", str(tmp_path / "no.yaml")], "argument --gait: ")):
        p = subprocess.run([sys.executable, "-m", "watschel_bringup.demo", "--out", str(tmp_path / "x")] + args,
                           capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert p.returncode == 2 and message in p.stderr, (args, p.stderr)
        assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, (args, p.stderr)


def test_twin_node_reports_a_foreign_sequence_without_lip(start_node, ros_node, tmp_path):
    """report_dir without report_gait: the node still reports what it walked, over ROS, without cycles or LIP."""
    node, _, ex = ros_node
    got = []
    node.create_subscription(String, "walk_report", lambda m: got.append(json.loads(m.data)), sequence_qos())
    twin = start_node("watschel_sim.twin_node", {"rate": 4.0, "report_dir": str(tmp_path / "r"), "video": "false",
                                                  "settle": 0.2})
    stand = Twin().standing
    seq = KeyframeSequence([0.3, 0.6], np.array([stand, stand + [0.0, 0.05, 0.0, 0.05]]))
    pub = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
    pub.publish(seq.to_msg())
    assert spin_for(ex, lambda: bool(got), 60.0), twin.output()
    s = got[0]
    assert s["duration_s"] == pytest.approx(0.8, abs=2e-3) and not s["fell"]
    assert s["cycles_played"] == 0 and s["lip_comparison"] == {}
    assert (tmp_path / "r" / "summary.json").is_file() and (tmp_path / "r" / "fig15_gcom_y.png").is_file()
    assert not (tmp_path / "r" / "walk.mp4").exists()


def test_twin_node_rejects_a_bad_report_gait(start_node, tmp_path):
    n = start_node("watschel_sim.twin_node", {"report_dir": str(tmp_path), "report_gait": str(tmp_path / "no.yaml")})
    assert n.proc.wait(60) == 2
    assert "no.yaml" in n.output()
    n = start_node("watschel_sim.twin_node", {"report_gait": "paper", "report_profile": "fast"})
    assert n.proc.wait(60) == 2
    assert "no profile 'fast'" in n.output()


def test_twin_node_servo_speed_parameter(start_node):
    """servo_speed: 0 keeps the twin's servo; a speed outside twin.yaml's range exits 2 naming it."""
    n = start_node("watschel_sim.twin_node", {"servo_speed": 5000.0})
    assert n.proc.wait(60) == 2
    assert "parameter 'servo_speed' (deg/s) must be in [0.872665, 10.472] rad/s" in n.output()
    assert "Traceback" not in n.output()
