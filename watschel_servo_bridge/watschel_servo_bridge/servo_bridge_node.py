"""servo_bridge_node: keyframe sequences from ROS to the firmware, state on /diagnostics.

Subscribes `keyframe_sequence` (trajectory_msgs/JointTrajectory, reliable + transient_local);
each message is validated (joint limits, capacity, pulse limits) and uploaded, then played when
`autoplay` is set. A sequence that fails is logged with the reason and nothing is sent, so the
robot keeps its pose. The serial port is opened at start and reopened with exponential backoff
(reconnect_min .. reconnect_max s) whenever it fails or disappears. Publishes
diagnostic_msgs/DiagnosticArray on /diagnostics every diagnostics_period s and after each change.

Parameters: port, baud, timeout, retries, repeat (0 = forever), autoplay, diagnostics_period,
reconnect_min, reconnect_max (config/servo_bridge.yaml).
"""
from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from watschel_core.config import load_geometry, load_servos
from watschel_core.names import TOPIC
from watschel_core.ros import run_node, sequence_qos
from watschel_core.sequence import KeyframeSequence, SequenceError

from . import protocol as P
from .bridge import Bridge, BridgeError, NakError, to_wire

NAME = "servo_bridge"


class ServoBridgeNode(Node):
    def __init__(self):
        super().__init__("servo_bridge_node")
        params = {
            "port": ("/dev/ttyUSB0", "serial port of the firmware"),
            "baud": (115200, "baud rate"),
            "timeout": (0.5, "s per request"),
            "retries": (3, "resends per request"),
            "repeat": (1, "playbacks per sequence, 0 = forever"),
            "autoplay": (True, "play each sequence once uploaded"),
            "diagnostics_period": (1.0, "s"),
            "reconnect_min": (0.2, "s, first reconnect delay"),
            "reconnect_max": (5.0, "s, longest reconnect delay"),
        }
        for name, (default, text) in params.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=text))
        p = {n: self.get_parameter(n).value for n in params}
        errors = []
        if not isinstance(p["port"], str) or not p["port"]:
            errors.append(f"port must be a non-empty string, got {p['port']!r}")
        for n in ("baud", "retries", "repeat"):
            if isinstance(p[n], bool) or not isinstance(p[n], int) or p[n] < (1 if n == "baud" else 0):
                errors.append(f"{n} must be an integer >= {1 if n == 'baud' else 0}, got {p[n]!r}")
        for n in ("timeout", "diagnostics_period", "reconnect_min", "reconnect_max"):
            if isinstance(p[n], bool) or not isinstance(p[n], (int, float)) or p[n] <= 0:
                errors.append(f"{n} must be a number > 0, got {p[n]!r}")
        if not isinstance(p["autoplay"], bool):
            errors.append(f"autoplay must be true or false, got {p['autoplay']!r}")
        if not errors and p["repeat"] > 0xFFFF:
            errors.append(f"repeat must be <= 65535, got {p['repeat']}")
        if errors:
            raise ValueError("servo_bridge_node parameters: " + "; ".join(errors))
        self.p = p
        self.geometry, self.servos = load_geometry(), load_servos()
        self.bridge: Bridge | None = None
        self.backoff = p["reconnect_min"]
        self.next_try = 0.0
        self.pending: KeyframeSequence | None = None
        self.state = "disconnected"
        self.message = "not connected yet"
        self.last_status: P.Status | None = None
        self.uploaded = 0
        self.rejected = 0
        self.seq_id = None
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.sub = self.create_subscription(JointTrajectory, TOPIC, self.on_sequence, sequence_qos())
        self.create_timer(0.05, self.tick)
        self.create_timer(p["diagnostics_period"], self.poll)

    # --- connection ---
    def connect(self) -> bool:
        if self.bridge is not None:
            return True
        now = time.monotonic()
        if now < self.next_try:
            return False
        b = Bridge(self.p["port"], self.p["baud"], self.p["timeout"], self.p["retries"], calibration=self.servos)
        try:
            info = b.open()
        except BridgeError as e:
            self.next_try = now + self.backoff
            self.set_state("disconnected", f"{e}; retrying in {self.backoff:.1f} s")
            self.backoff = min(2 * self.backoff, self.p["reconnect_max"])
            return False
        self.bridge, self.backoff = b, self.p["reconnect_min"]
        self.set_state("connected", f"firmware {info.fw_version[0]}.{info.fw_version[1]} on {self.p['port']}, "
                                    f"capacity {info.capacity} keyframes")
        self.get_logger().info(self.message)
        return True

    def lost(self, e: Exception) -> None:
        if self.bridge is not None:
            self.bridge.close()
        self.bridge = None
        self.next_try = time.monotonic() + self.backoff
        self.set_state("disconnected", f"port lost: {e}")
        self.get_logger().warning(self.message)

    def set_state(self, state: str, message: str) -> None:
        changed = state != self.state
        self.state, self.message = state, message
        if changed:
            self.publish_diagnostics()

    # --- sequences ---
    def on_sequence(self, msg: JointTrajectory) -> None:
        try:
            seq = KeyframeSequence.from_msg(msg).validate(self.geometry)
            to_wire(seq, self.servos, self.bridge.info if self.bridge else None)
        except (SequenceError, BridgeError) as e:
            self.rejected += 1
            self.set_state(self.state, f"rejected sequence, robot keeps its pose: {e}")
            self.get_logger().error(self.message)
            self.publish_diagnostics(level=DiagnosticStatus.ERROR)
            return
        self.pending = seq
        self.tick()

    def tick(self) -> None:
        if not self.connect():
            return
        seq = None
        try:
            if self.pending is not None:
                seq, self.pending = self.pending, None
                self.deliver(seq)
        except BridgeError as e:   # port gone, or no answer: reopen (the sequence is kept for then)
            self.pending = self.pending or seq
            self.lost(e)

    def poll(self) -> None:
        """Every diagnostics_period: the firmware's STATUS (which also notices a vanished port)."""
        if self.bridge is not None:
            try:
                self.last_status = self.bridge.status()
                if self.state == "playing" and not self.last_status.playing:
                    self.state, self.message = "connected", f"sequence {self.seq_id} played, holding its last pose"
            except BridgeError as e:
                self.lost(e)
        self.publish_diagnostics()

    def deliver(self, seq: KeyframeSequence) -> None:
        try:
            self.seq_id = self.bridge.upload(seq)
            self.uploaded += 1
            if self.p["autoplay"]:
                ack = self.bridge.play(self.seq_id, self.p["repeat"])
                text = f"playing sequence {self.seq_id} from frame {ack.start_frame}, {ack.duration_ms} ms"
            else:
                text = f"stored sequence {self.seq_id}"
        except NakError as e:
            self.rejected += 1
            self.set_state(self.state, f"firmware refused the sequence, robot keeps its pose: {e}")
            self.get_logger().error(self.message)
            self.publish_diagnostics(level=DiagnosticStatus.ERROR)
            return
        self.set_state("playing" if self.p["autoplay"] else "connected", text)
        self.get_logger().info(f"{text} ({len(seq)} keyframes)")
        self.publish_diagnostics()

    def publish_diagnostics(self, level=None) -> None:
        st = DiagnosticStatus(name=f"{self.get_name()}: {NAME}", hardware_id=str(self.p["port"]))
        s = self.last_status
        if level is None:
            level = DiagnosticStatus.OK if self.bridge is not None else DiagnosticStatus.WARN
        st.level, st.message = level, f"{self.state}: {self.message}"
        values = {"state": self.state, "port": self.p["port"], "uploaded": self.uploaded, "rejected": self.rejected,
                  "sequence_id": self.seq_id if self.seq_id is not None else ""}
        if s is not None and self.bridge is not None:
            values.update(player="playing" if s.playing else "holding", stored_id=s.stored_id,
                          keyframe=s.keyframe, cycle=s.cycle, playback_ms=s.playback_ms, frame=s.frame,
                          pulses_us=" ".join(map(str, s.pulses)), crc_errors=s.crc_errors, dropped=s.dropped,
                          naks=s.naks, last_error=P.Err(s.last_error).name if s.last_error in set(P.Err) else
                          s.last_error, stack_free=s.stack_free)
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def destroy_node(self):
        if self.bridge is not None:
            self.bridge.close()
        return super().destroy_node()


def main(args=None):
    return run_node(ServoBridgeNode, args)


if __name__ == "__main__":
    sys.exit(main())
