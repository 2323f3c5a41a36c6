"""keyframe_publisher: loads a gait, solves the IK in-process, publishes `keyframe_sequence` (latched).

Parameters: gait (name in config/gaits or a path), profile (timing profile), cycles (-1 = the
gait file's count), method (grid | analytic). Republishes when a parameter changes.
"""
import sys

from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory

from watschel_core.names import TOPIC
from watschel_core.ros import run_node, sequence_qos

from .gait import load_gait


class KeyframePublisher(Node):
    def __init__(self):
        super().__init__("keyframe_publisher")
        self.declare_parameter("gait", "paper")
        self.declare_parameter("profile", "real")
        self.declare_parameter("cycles", -1)
        self.declare_parameter("method", "grid")
        self.pub = self.create_publisher(JointTrajectory, TOPIC, sequence_qos())
        self.add_post_set_parameters_callback(self._on_params)
        self.publish_gait()

    def _on_params(self, params: list[Parameter]) -> None:
        self.publish_gait()

    def publish_gait(self) -> bool:
        p = {n: self.get_parameter(n).value for n in ("gait", "profile", "cycles", "method")}
        try:
            gait = load_gait(p["gait"])
            cycles = None if p["cycles"] < 0 else p["cycles"]
            seq = gait.joint_sequence(p["profile"], cycles, method=p["method"])
        except ValueError as e:  # GaitError, UnreachableError, SequenceError
            self.get_logger().error(f"not publishing: {e}")
            return False
        self.pub.publish(seq.to_msg())
        self.get_logger().info(
            f"published gait '{gait.name}' profile '{p['profile']}': {len(seq)} keyframes, {seq.duration:.3f} s")
        return True


def main(args=None):
    return run_node(KeyframePublisher, args)


if __name__ == "__main__":
    sys.exit(main())
