"""servo_bridge_node across processes: a sequence published over DDS reaches the emulated chip and is
played pulse by pulse; a bad one is rejected and the robot keeps its pose; the port vanishing and
coming back is survived. Plus the watschel-bridge command line against the emulated chip."""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

from conftest import spin_for
from conftest_firmware import EmulatedChip, reference_pulses
from watschel_core.names import TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence


def test_cli_against_the_chip(chip, servos):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", *args, "--port", chip.port],
                              capture_output=True, text=True, timeout=60)
    r = cli("info")
    assert r.returncode == 0 and "capacity" in r.stdout, r.stderr
    r = cli("play", "--gait", "paper", "--profile", "real", "--repeat", "1")
    assert r.returncode == 0 and "playing sequence" in r.stdout, r.stderr
    r = cli("status")
    assert r.returncode == 0 and "stored:" in r.stdout
    assert cli("stop").returncode == 0
    r = cli("play")
    assert r.returncode == 2 and "--seq-id" in r.stderr
    r = cli("play", "--seq-id", "1")
    assert r.returncode == 1 and "UNKNOWN_SEQUENCE" in r.stderr
    r = cli("upload", "--gait", "no-such-gait")
    assert r.returncode == 1 and "no-such-gait" in r.stderr
    r = subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", "info", "--port", "/dev/nonexistent"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "cannot open" in r.stderr


def diag_values(msg):
    out = {}
    for st in msg.status:
        if "servo_bridge" in st.name:
            out = {kv.key: kv.value for kv in st.values}
            out["_level"] = st.level
            out["_message"] = st.message
    return out


def test_node_over_dds(tmp_path, start_node, ros_node, servos, geometry):
    from diagnostic_msgs.msg import DiagnosticArray
    from trajectory_msgs.msg import JointTrajectory
    node, ctx, ex = ros_node
    link = tmp_path / "ttyWATSCHEL"
    chip = EmulatedChip(tmp_path, link=link)
    try:
        diags = []
        node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.append(diag_values(m)), 10)
        pub = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
        bridge = start_node("watschel_servo_bridge.servo_bridge_node",
                            {"port": str(link), "repeat": 1, "diagnostics_period": 0.2, "reconnect_max": 0.5})
        assert spin_for(ex, lambda: any(d.get("state") == "connected" for d in diags), 20), bridge.output()
        rng = np.random.default_rng(4)
        seq = KeyframeSequence(0.2 + 0.1 * np.arange(12), rng.uniform(geometry.lower, geometry.upper, (12, 4)))
        pub.publish(seq.to_msg())
        assert spin_for(ex, lambda: "playing sequence" in bridge.output(), 20), bridge.output()
        line = [ln for ln in bridge.output().splitlines() if "playing sequence" in ln][-1]
        start = int(line.split("from frame ")[1].split(",")[0])
        end = start + round(seq.duration / 0.02) + 5
        assert spin_for(ex, lambda: diags and diags[-1].get("player") == "holding"
                        and int(diags[-1].get("frame", 0)) > end, 20)
        time.sleep(0.1)
        starts, widths = chip.frames()
        frames = np.arange(start, end)
        want = reference_pulses(seq, servos, start, frames, widths[start - 1])
        assert np.abs(widths[frames] - want).max() <= 1
        # a sequence past the joint limits: rejected, nothing sent, the pose stays
        n_before = len(starts)
        bad = KeyframeSequence([0.1, 0.2], np.full((2, 4), 0.5))
        pub.publish(bad.to_msg())
        assert spin_for(ex, lambda: "rejected sequence" in bridge.output(), 10), bridge.output()
        assert spin_for(ex, lambda: any(d.get("rejected") == "1" and d["_level"] == b"\x02" for d in diags), 10)
        time.sleep(0.3)
        _, widths = chip.frames()
        assert np.all(widths[n_before - 1:] == servos.to_pulse(seq.positions[-1]))
        # the port disappears (USB unplugged) and comes back
        chip.stop()
        assert spin_for(ex, lambda: diags and diags[-1].get("state") == "disconnected", 20), bridge.output()
        chip = EmulatedChip(tmp_path, link=link)
        assert spin_for(ex, lambda: diags and diags[-1].get("state") == "connected", 20), bridge.output()
        pub.publish(seq.to_msg())   # and works again
        assert spin_for(ex, lambda: bridge.output().count("playing sequence") >= 2, 20), bridge.output()
        assert bridge.stop() == 0
    finally:
        chip.stop()
