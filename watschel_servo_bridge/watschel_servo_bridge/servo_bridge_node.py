"""servo_bridge_node: keyframe sequences from ROS to the firmware, state on /diagnostics.

Subscribes `keyframe_sequence` (trajectory_msgs/JointTrajectory, reliable + transient_local);
each message is validated (joint limits, capacity, pulse limits) and uploaded, then played when
`autoplay` is set. A sequence that fails is logged with the reason and nothing is sent, so the
robot keeps its pose. The link itself (reconnecting with backoff, noticing a chip reset and acting
per `on_reset`) is watschel_servo_bridge.link.Link; this node wraps it. Publishes
diagnostic_msgs/DiagnosticArray on /diagnostics every diagnostics_period s and after each change.

Parameters (link.PARAMETERS; watschel_bringup/config/servo_bridge.yaml): port, baud, timeout,
retries, repeat (0 = forever), autoplay, diagnostics_period, reconnect_min, reconnect_max, on_reset.
Integers are taken where a number of seconds is meant; NaN, inf and values out of range are
refused with one line naming the parameter (at start: exit 2; at runtime: the old value stays).
"""
from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from watschel_core.config import load_geometry, load_servos
from watschel_core.names import TOPIC
from watschel_core.ros import run_node, sequence_qos
from watschel_core.sequence import KeyframeSequence, SequenceError

from .link import PARAMETERS, Link, ParameterError, settings

NAME = "servo_bridge"
LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}


class ServoBridgeNode(Node):
    def __init__(self):
        super().__init__("servo_bridge_node")
        unknown = sorted(set(self._parameter_overrides) - set(PARAMETERS) - {"use_sim_time"})
        if unknown:
            raise ParameterError(f"unknown parameter(s) {unknown}; known: {sorted(PARAMETERS)}")
        for name, (default, text) in PARAMETERS.items():   # any type: settings() checks each value
            self.declare_parameter(name, default, ParameterDescriptor(description=text, dynamic_typing=True))
        self.settings = settings({n: self.get_parameter(n).value for n in PARAMETERS})
        self.geometry = load_geometry()
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.link = Link(self.settings, load_servos(), notify=self.publish_diagnostics, log=self.log)
        self.sub = self.create_subscription(JointTrajectory, TOPIC, self.on_sequence, sequence_qos())
        self.create_timer(0.05, self.link.tick)
        self.poll_timer = self.create_timer(self.settings.diagnostics_period, self.link.poll)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._after_set)

    def log(self, level: str, text: str) -> None:
        logger = self.get_logger()   # one call site per severity (rclpy's logger insists)
        if level == "error":
            logger.error(text)
        elif level == "warn":
            logger.warning(text)
        else:
            logger.info(text)

    def on_sequence(self, msg: JointTrajectory) -> None:
        try:
            seq = KeyframeSequence.from_msg(msg).validate(self.geometry)
        except SequenceError as e:
            self.link.reject(str(e))
            return
        if self.link.submit(seq):
            self.link.tick()

    # --- runtime parameter changes: all checked together, applied only when valid ---
    def _on_set(self, parameters) -> SetParametersResult:
        values = {n: getattr(self.settings, n) for n in PARAMETERS}
        values.update({p.name: p.value for p in parameters})
        try:
            self._next = settings(values)
        except ParameterError as e:
            self.get_logger().warning(f"parameter change rejected, keeping the old values: {e}")
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _after_set(self, parameters) -> None:
        old, self.settings = self.settings, self._next
        self.link.reconfigure(self.settings)
        if self.settings.diagnostics_period != old.diagnostics_period:
            self.destroy_timer(self.poll_timer)
            self.poll_timer = self.create_timer(self.settings.diagnostics_period, self.link.poll)
        self.get_logger().info("parameters now: " + ", ".join(f"{p.name}={p.value!r}" for p in parameters))

    def publish_diagnostics(self) -> None:
        link = self.link
        st = DiagnosticStatus(name=f"{self.get_name()}: {NAME}", hardware_id=str(link.s.port))
        st.level = LEVELS[link.level] if link.bridge is not None or link.level == "error" else DiagnosticStatus.WARN
        st.message = f"{link.state}: {link.message}"
        st.values = [KeyValue(key=k, value=str(v)) for k, v in link.values().items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def destroy_node(self):
        self.link.close()
        return super().destroy_node()


def main(args=None):
    try:
        return run_node(ServoBridgeNode, args)
    except ParameterError as e:
        print(f"servo_bridge_node: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
