"""servo_bridge_node: keyframe sequences from ROS to the firmware, state on /diagnostics.

Subscribes `keyframe_sequence` (trajectory_msgs/JointTrajectory, reliable + transient_local);
each message is validated (joint limits, capacity, pulse limits) and uploaded, then played when
`autoplay` is set. A sequence that fails is logged with the reason and nothing is sent, so the
robot keeps its pose. The link itself (reconnecting with backoff, noticing a chip reset and acting
per `on_reset`) is watschel_servo_bridge.link.Link; this node wraps it. Publishes
diagnostic_msgs/DiagnosticArray on /diagnostics every diagnostics_period s and after each change.

Parameters (link.PARAMETERS; watschel_bringup/config/servo_bridge.yaml): port, baud, timeout,
retries, repeat (0 = forever), autoplay, diagnostics_period, reconnect_min, reconnect_max, on_reset,
reset_wait (s of silence after opening the port: a Nano resets and its bootloader listens first);
and record ('' = off; start only): a folder; the node writes a rosbag2 MCAP bag
record/servo_bridge_node_<UTC time> of keyframe_sequence and /diagnostics (the firmware's STATUS)
(watschel_core.bag, bounded; closed when the node stops).
Integers are taken where a number of seconds is meant; NaN, inf and values out of range are
refused with one line naming the parameter (at start: exit 2; at runtime the change is refused with
the reason and the old values stay: watschel_core.ros.guard_parameters).
"""
from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from watschel_core.bag import BagRecorder, new_bag_path
from watschel_core.config import load_geometry, load_servos
from watschel_core.names import TOPIC
from watschel_core.ros import declare_checked, guard_parameters, parameter_values, record_topics, run_node, sequence_qos
from watschel_core.sequence import KeyframeSequence, SequenceError

from .link import PARAMETERS, Link, ParameterError, settings

NAME = "servo_bridge"
RECORD = {"record": ("", "folder for a rosbag2 MCAP bag of keyframe_sequence and /diagnostics; '' = off; "
                     "start only")}
RECORDED = {TOPIC: JointTrajectory, "/diagnostics": DiagnosticArray}
LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}


def _record_folder(value) -> str:
    if not isinstance(value, str):
        raise ParameterError(f"parameter 'record' must be a folder path string ('' = off), got {value!r}")
    return value


def _start_only(value, at_start: str) -> None:
    if _record_folder(value) != at_start:
        raise ParameterError("parameter 'record' is read at start only")


class ServoBridgeNode(Node):
    def __init__(self):
        super().__init__("servo_bridge_node")
        unknown = sorted(set(self._parameter_overrides) - set(PARAMETERS) - set(RECORD) - {"use_sim_time"})
        if unknown:
            raise ParameterError(f"unknown parameter(s) {unknown}; known: {sorted({**PARAMETERS, **RECORD})}")
        declare_checked(self, {n: d for n, (d, _) in RECORD.items()}, {n: t for n, (_, t) in RECORD.items()})
        record = _record_folder(self.get_parameter("record").value)   # ParameterError: one line, exit 2
        declare_checked(self, {n: d for n, (d, _) in PARAMETERS.items()}, {n: t for n, (_, t) in PARAMETERS.items()})
        self.settings = settings(parameter_values(self, PARAMETERS))   # ParameterError: one line, exit 2
        self.geometry = load_geometry()
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.link = Link(self.settings, load_servos(), notify=self.publish_diagnostics, log=self.log)
        self.sub = self.create_subscription(JointTrajectory, TOPIC, self.on_sequence, sequence_qos())
        self.create_timer(0.05, self.link.tick)
        self.poll_timer = self.create_timer(self.settings.diagnostics_period, self.link.poll)
        guard_parameters(self, PARAMETERS, settings, self._apply)   # all checked together, old kept if refused
        guard_parameters(self, RECORD, lambda v: _start_only(v["record"], record), lambda _: None)
        self.bag = None
        if record:
            self.bag = BagRecorder(new_bag_path(record, self.get_name()))   # BagError (a ValueError): exit 2
            self._bag_subs = record_topics(self, self.bag, RECORDED, {TOPIC: sequence_qos()})
            self.get_logger().info(f"recording {', '.join(RECORDED)} to the bag {self.bag.path}")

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

    def _apply(self, new) -> None:
        old, self.settings = self.settings, new
        self.link.reconfigure(new)
        if new.diagnostics_period != old.diagnostics_period:
            self.destroy_timer(self.poll_timer)
            self.poll_timer = self.create_timer(new.diagnostics_period, self.link.poll)
        self.get_logger().info(f"settings now: {new}")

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
        if self.bag is not None:
            self.bag.close()
            self.get_logger().info(f"bag closed: {self.bag.summary()}")
        return super().destroy_node()


def main(args=None):
    return run_node(ServoBridgeNode, args, name="servo_bridge_node")


if __name__ == "__main__":
    sys.exit(main())
