"""keyframe_publisher: loads a gait, solves the IK in-process, publishes `keyframe_sequence` (latched).

Parameters: gait (name in config/gaits or a path), profile (timing profile), cycles (-1 = the
gait file's count), method (grid | lattice | analytic). Republishes when a parameter changes.
A parameter of the wrong type or outside its range at start is one line and exit status 2; a gait
that does not load or play (file, profile, unreachable keyframe, more keyframes than the firmware
stores) is logged and nothing is published, the node waits for a better parameter. A change at
runtime is checked by building the whole new sequence first: if that fails, the change is refused
with the reason, the node keeps its old values and its last sequence stays published.
"""
import sys

from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from watschel_core.config import load_geometry
from watschel_core.names import TOPIC
from watschel_core.numbers import number, one_of
from watschel_core.ros import declare_checked, guard_parameters, parameter_values, run_node, sequence_qos
from watschel_core.sequence import KeyframeSequence, check_count
from watschel_ik.kinematics import METHODS

from .gait import DEFAULT_GAIT, load_gait

DEFAULTS = {"gait": DEFAULT_GAIT, "profile": "real", "cycles": -1, "method": "grid"}
DESCRIPTIONS = {"gait": "name in config/gaits or a path", "profile": "timing profile of the gait",
                "cycles": "gait cycles, -1 = the file's count", "method": " | ".join(METHODS)}


def check_parameters(p: dict) -> dict:
    """The parameters' own types and ranges (no file read): ValueError naming the parameter."""
    for name in ("gait", "profile"):
        if not isinstance(p[name], str) or not p[name]:
            raise ValueError(f"parameter '{name}' must be a non-empty string, got {p[name]!r}")
    number(p["cycles"], "parameter 'cycles'", low=-1, integer=True)
    one_of(p["method"], "parameter 'method'", METHODS)
    return p


def gait_sequence(p: dict, geometry) -> tuple[str, KeyframeSequence]:
    """(gait name, validated sequence) of the parameters `p`. Its size is checked before anything is
    built: start + cycles x cycle + end keyframes against the firmware's sequence.max_keyframes."""
    check_parameters(p)
    gait = load_gait(p["gait"])
    cycles = gait.cycles if p["cycles"] < 0 else p["cycles"]
    n = len(gait.start) + len(gait.cycle) * cycles + len(gait.end)
    check_count(n, geometry.max_keyframes, f"gait '{gait.name}' with {cycles} cycle(s)")
    return gait.name, gait.joint_sequence(p["profile"], cycles, geometry=geometry, method=p["method"])


class KeyframePublisher(Node):
    def __init__(self):
        super().__init__("keyframe_publisher")
        self.geometry = load_geometry()
        declare_checked(self, DEFAULTS, DESCRIPTIONS)
        check_parameters(parameter_values(self, DEFAULTS))  # ValueError: one line, exit 2
        self.pub = self.create_publisher(JointTrajectory, TOPIC, sequence_qos())
        guard_parameters(self, DEFAULTS, self._build, self.publish)
        try:
            state = self._build(parameter_values(self, DEFAULTS))
        except ValueError as e:  # GaitError, UnreachableError, SequenceError
            self.get_logger().error(f"not publishing: {e}")
        else:
            self.publish(state)

    def _build(self, p: dict) -> tuple:
        return (p, *gait_sequence(p, self.geometry))

    def publish(self, state) -> None:
        p, name, seq = state
        self.pub.publish(seq.to_msg())
        self.get_logger().info(
            f"published gait '{name}' profile '{p['profile']}': {len(seq)} keyframes, {seq.duration:.3f} s")


def main(args=None):
    return run_node(KeyframePublisher, args, name="keyframe_publisher")


if __name__ == "__main__":
    sys.exit(main())
