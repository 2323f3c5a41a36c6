"""servo_bridge_node across processes: a sequence published over DDS reaches the emulated chip and is
played pulse by pulse; a bad one is rejected and the robot keeps its pose; the port vanishing and
coming back is survived. Plus the watschel-bridge command line against the emulated chip."""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

from conftest import set_parameters, spin_for
from conftest_firmware import EmulatedChip, reference_pulses
from watschel_core.names import TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence


def test_cli_against_the_chip(chip, servos):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", *args, "--port", chip.port, "--reset-wait", "0"],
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
                            {"port": str(link), "reset_wait": 0, "repeat": 1, "diagnostics_period": 0.2, "reconnect_max": 0.5})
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


def _set(node, ex, **params):
    return set_parameters(node, ex, "/servo_bridge_node/set_parameters", params)


def test_node_parameters(tmp_path, start_node, ros_node):
    """Item 9: integers where seconds are meant; NaN, inf, out of range and unknown names refused with one
    line (exit 2 at start), at runtime rejected with the reason while the node keeps its old values."""
    for bad, text in [({"timeout": ".nan"}, "parameter 'timeout' must be a finite number in (0, 60] s, got nan"),
                      ({"reconnect_min": ".nan"}, "parameter 'reconnect_min' must be a finite number"),
                      ({"timeout": ".inf"}, "parameter 'timeout' must be a finite number in (0, 60] s, got inf"),
                      ({"retries": -1}, "parameter 'retries' must be an integer in [0, 100], got -1"),
                      ({"on_reset": "reboot"}, "parameter 'on_reset' must be one of 'report', 'upload'"),
                      ({"timout": 1.0}, "unknown parameter(s) ['timout']")]:
        proc = start_node("watschel_servo_bridge.servo_bridge_node", {"port": "/dev/nonexistent", **bad})
        assert proc.proc.wait(30) == 2, proc.output()
        out = proc.output().strip()
        assert out.startswith("servo_bridge_node: error: ") and text in out, out
        assert "Traceback" not in out and len(out.splitlines()) == 1, out
    node, _, ex = ros_node
    link = tmp_path / "ttyWATSCHEL"
    chip = EmulatedChip(tmp_path, link=link)
    try:
        proc = start_node("watschel_servo_bridge.servo_bridge_node",
                          {"port": str(link), "reset_wait": 0, "timeout": 1, "reconnect_min": 1, "diagnostics_period": 1})
        assert proc.wait_for_output(", capacity ", 20), proc.output()
        results = _set(node, ex, timeout=float("nan"))
        assert not results[0].successful and "'timeout' must be a finite number" in results[0].reason
        results = _set(node, ex, reconnect_max=0.5)        # below reconnect_min (1)
        assert not results[0].successful and "'reconnect_max' must be in [1, 3600] s" in results[0].reason
        results = _set(node, ex, timeout=2, diagnostics_period=0.5)   # an integer for seconds: fine
        assert results[0].successful and results[1].successful, results
        assert proc.wait_for_output("settings now: Settings(", 10), proc.output()
        line = [ln for ln in proc.output().splitlines() if "settings now" in ln][-1]
        assert "timeout=2.0" in line and "diagnostics_period=0.5" in line, line
        assert proc.proc.poll() is None and "Traceback" not in proc.output()
        assert "rejected parameter change {'timeout': nan}: parameter 'timeout' must be a finite" in proc.output()
        assert "keeping timeout = 1" in proc.output()
    finally:
        chip.stop()


def test_node_notices_a_chip_reset_and_resumes(tmp_path, start_node, ros_node, geometry):
    """Item 6: a brown-out during a 4 s playback is reported as a reset (not as "played, holding its last
    pose"), with its cause; on_reset:=resume uploads the sequence again and plays it."""
    from diagnostic_msgs.msg import DiagnosticArray
    from trajectory_msgs.msg import JointTrajectory
    node, _, ex = ros_node
    link = tmp_path / "ttyWATSCHEL"
    chip = EmulatedChip(tmp_path, link=link, speed=1)
    try:
        diags = []
        node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.append(diag_values(m)), 10)
        pub = node.create_publisher(JointTrajectory, TOPIC, sequence_qos())
        proc = start_node("watschel_servo_bridge.servo_bridge_node",
                          {"port": str(link), "reset_wait": 0, "diagnostics_period": 0.2, "on_reset": "resume"})
        assert spin_for(ex, lambda: any(d.get("state") == "connected" for d in diags), 20), proc.output()
        rng = np.random.default_rng(5)
        seq = KeyframeSequence(0.2 + 0.2 * np.arange(20), rng.uniform(geometry.lower, geometry.upper, (20, 4)))
        pub.publish(seq.to_msg())
        assert spin_for(ex, lambda: "playing sequence" in proc.output(), 20), proc.output()
        assert spin_for(ex, lambda: diags and diags[-1].get("player") == "playing", 5)
        chip.reset()
        assert spin_for(ex, lambda: any("chip reset (brown-out) while playing" in d.get("_message", "")
                                        for d in diags), 10), proc.output()
        assert not any("played, holding" in d.get("_message", "") for d in diags)
        assert any(d["_level"] == b"\x02" and d.get("resets") == "1" for d in diags)
        assert spin_for(ex, lambda: proc.output().count("playing sequence") == 2, 10), proc.output()
        assert spin_for(ex, lambda: diags[-1].get("player") == "playing", 5)
    finally:
        chip.stop()


def test_cli_refused_while_the_node_holds_the_port(tmp_path, start_node, ros_node):
    """Item 7: `watschel-bridge status` on the node's port: refused with one line, the node notices nothing."""
    node, _, ex = ros_node
    link = tmp_path / "ttyWATSCHEL"
    chip = EmulatedChip(tmp_path, link=link)
    try:
        proc = start_node("watschel_servo_bridge.servo_bridge_node", {"port": str(link), "reset_wait": 0, "diagnostics_period": 0.2})
        assert proc.wait_for_output(", capacity ", 20), proc.output()
        for _ in range(3):
            r = subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", "status", "--port", str(link), "--reset-wait", "0"],
                               capture_output=True, text=True, timeout=60)
            assert r.returncode == 2 and "is in use" in r.stderr and len(r.stderr.strip().splitlines()) == 1
        time.sleep(1.0)
        out = proc.output()
        assert "port lost" not in out and "multiple access" not in out and out.count(", capacity ") == 1, out
    finally:
        chip.stop()
