"""lip_node: plans a 3D-LIP walk and publishes it, latched (reliable, transient_local, depth 1).

Topics (all in the plan's frame `frame_id` and units; the task sequence in Watschel's SI units):
  footsteps               geometry_msgs/PoseArray: p^(0..N) (reference), then p*^(0..N) (modified)
  com_path                nav_msgs/Path: the gCoM every T_sup/50 at height z_c; each pose's stamp
                          is its time from the start of the plan
  task_keyframe_sequence  trajectory_msgs/JointTrajectory, joint_names [hip_z, alpha,
                          stepp_diff_1, stepp_diff_2] (m, rad, m, m), time_from_start = keyframe time
Parameters: those of config/lip_*.yaml (t_sup, z_c, g, a, b, step_x, step_y, com, com_velocity,
foot, frame_id, mapping.hip_z, mapping.keyframes_per_phase, mapping.time_scale, mapping.x_scale),
read with --params-file; `config_file` names the file whose values are the defaults (default:
lip_paper.yaml beside watschel.yaml). Integer literals are accepted where a number is meant
(`t_sup:=1`); a value outside its range (docs/lip.md, "Accepted ranges") at start is one line and
exit status 2. A parameter change is validated (an invalid plan is refused with the reason, the
node keeps its old values) and everything is republished. A plan Watschel cannot reach is logged
with the keyframe and reason; its footsteps and path are still published, the sequence is not.
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import Pose, PoseArray, PoseStamped
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from watschel_core.config import load_geometry, load_servos
from watschel_core.messages import split_seconds, trajectory_msg
from watschel_core.names import TASK_TOPIC
from watschel_core.ros import declare_checked, guard_parameters, parameter_values, run_node, sequence_qos
from watschel_core.sequence import SequenceError

from .config import PARAMETERS, LipConfig, LipConfigError, default_config, from_parameters, load_config
from .mapping import MappingError, TaskKeyframes

FOOTSTEPS_TOPIC = "footsteps"
COM_PATH_TOPIC = "com_path"
PATH_SAMPLES_PER_PHASE = 50


def _value(cfg: LipConfig, name: str):
    kind, field = PARAMETERS[name]
    v = getattr(cfg, field)
    return list(v) if kind in ("pair", "float_list", "optional_list") else v


def footsteps_msg(plan, frame_id: str) -> PoseArray:
    msg = PoseArray()
    msg.header.frame_id = frame_id
    for p in list(plan.reference) + list(plan.modified):
        pose = Pose()
        pose.position.x, pose.position.y = float(p[0]), float(p[1])
        msg.poses.append(pose)
    return msg


def com_path_msg(plan, frame_id: str) -> PathMsg:
    msg = PathMsg()
    msg.header.frame_id = frame_id
    s = plan.sample(plan.t_sup / PATH_SAMPLES_PER_PHASE)
    for t, x, y, z in zip(s.t, s.x, s.y, s.z):
        ps = PoseStamped()
        ps.header.frame_id = frame_id
        ps.header.stamp.sec, ps.header.stamp.nanosec = split_seconds(t)
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = float(x), float(y), float(z)
        msg.poses.append(ps)
    return msg


def task_sequence_msg(tk: TaskKeyframes) -> JointTrajectory:
    return trajectory_msg(tk.times, tk.poses, tk.names)


class LipNode(Node):
    def __init__(self):
        super().__init__("lip_node")
        self.geometry, self.servos = load_geometry(), load_servos()
        default_file = str(default_config())
        path = self.declare_parameter("config_file", default_file).value or default_file
        base = load_config(path)
        # Overrides (--params-file, -p) of names never declared would be ignored silently.
        unknown = sorted(set(self._parameter_overrides) - set(PARAMETERS)
                         - {"config_file", "use_sim_time"})
        if unknown:
            raise LipConfigError(f"unknown parameter(s) {unknown}; known: "
                                 f"{sorted(PARAMETERS)}")
        # Dynamic typing: `t_sup:=1` (an integer) is a number like 1.0; from_parameters checks types
        # and ranges. An empty optional list is declared unset.
        declare_checked(self, {name: (_value(base, name) if _value(base, name) != [] else None)
                               for name in PARAMETERS})
        qos = sequence_qos()
        self.pub_steps = self.create_publisher(PoseArray, FOOTSTEPS_TOPIC, qos)
        self.pub_path = self.create_publisher(PathMsg, COM_PATH_TOPIC, qos)
        self.pub_task = self.create_publisher(JointTrajectory, TASK_TOPIC, qos)
        self.cfg = self._config(parameter_values(self, PARAMETERS))  # LipConfigError: exit 2
        self.add_on_set_parameters_callback(self._refuse_config_file)
        guard_parameters(self, PARAMETERS, self._config, self._apply)
        self.publish_plan()

    @staticmethod
    def _config(values: dict) -> LipConfig:
        return from_parameters(values, source="lip_node parameters")

    def _refuse_config_file(self, parameters):
        if any(p.name == "config_file" for p in parameters):
            return SetParametersResult(successful=False, reason="config_file is read once at start-up")
        return SetParametersResult(successful=True)

    def _apply(self, cfg: LipConfig) -> None:
        self.cfg = cfg
        self.publish_plan()

    def publish_plan(self) -> None:
        cfg = self.cfg
        try:
            plan = cfg.plan()
            steps, path = footsteps_msg(plan, cfg.frame_id), com_path_msg(plan, cfg.frame_id)
        except ValueError as e:  # checked when the parameters were taken: only a bug gets here
            self.get_logger().error(f"plan not published: {e}")
            return
        self.pub_steps.publish(steps)
        self.pub_path.publish(path)
        try:
            tk = cfg.task_keyframes(self.geometry, self.servos)
            task = task_sequence_msg(tk)
        except (MappingError, SequenceError) as e:  # unreachable keyframe; times outside the contract
            self.get_logger().error(f"plan not reachable by Watschel, no {TASK_TOPIC} published: {e}")
            return
        self.pub_task.publish(task)
        self.get_logger().info(
            f"published {plan.n_steps} steps, {len(plan.modified)} placements and {len(tk)} "
            f"task keyframes over {tk.times[-1]:.3f} s")


def main(args=None):
    return run_node(LipNode, args, name="lip_node")


if __name__ == "__main__":
    sys.exit(main())
