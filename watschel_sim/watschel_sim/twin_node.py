"""twin_node: the digital twin as a ROS 2 node (headless by default).

Subscribes  keyframe_sequence (trajectory_msgs/JointTrajectory, transient_local): each new valid
            sequence starts playing at once, from the target held so far; an invalid one is logged
            and ignored, the current motion continues.
Publishes   joint_states (sensor_msgs/JointState: every hinge joint, mimic ones included; effort of
            the four servos), /clock (rosgraph_msgs/Clock, sim time), gcom (geometry_msgs/PointStamped,
            ground projection of the CoM, z = 0), base_pose (geometry_msgs/PoseStamped, hip centre),
            all stamped with sim time in frame `frame_id`.
            walk_report (std_msgs/String, transient_local: the summary.json of the last walk, when
            report_dir is set).
Parameters  foot (design of config/feet.yaml, '' = default), rate (sim seconds per wall second,
            1.0 = real time), publish_rate (Hz), frame_id, viewer (open MuJoCo's passive viewer; only
            if a display exists); report_dir ('' = none): record each sequence from its start to
            `settle` s after its end, then write the walk report there (watschel_sim.walk: gcom.csv,
            summary.json, Figs. 14-16, MP4 when `video` and MUJOCO_GL allow); report_gait and
            report_profile name the gait and timing profile the sequence was made from, so the report
            knows its cycles and can lay out the matched LIP reference ('' = metrics only).
"""
from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from watschel_core.messages import split_seconds
from watschel_core.names import TOPIC
from watschel_core.ros import sequence_qos
from watschel_core.sequence import KeyframeSequence

from .report import Recording, report_recording
from .twin import Twin

MAX_CATCH_UP = 0.1  # s of wall time one tick catches up at most, so a stalled process never spirals


def stamp(t: float) -> Time:
    sec, nanosec = split_seconds(t)
    return Time(sec=sec, nanosec=nanosec)


class TwinNode(Node):
    def __init__(self):
        super().__init__("twin_node")
        self.declare_parameter("foot", "")
        self.declare_parameter("rate", 1.0)
        self.declare_parameter("publish_rate", 100.0)
        self.declare_parameter("frame_id", "world")
        self.declare_parameter("viewer", False)
        self.declare_parameter("report_dir", "")
        self.declare_parameter("report_gait", "")
        self.declare_parameter("report_profile", "sim")
        self.declare_parameter("settle", 0.5)
        self.declare_parameter("video", True)
        rate = float(self.get_parameter("rate").value)
        hz = float(self.get_parameter("publish_rate").value)
        if not (rate > 0 and np.isfinite(rate)):
            raise ValueError(f"parameter 'rate' must be > 0, got {rate}")
        if not (0 < hz <= 1000):
            raise ValueError(f"parameter 'publish_rate' must be in (0, 1000] Hz, got {hz}")
        self.rate = rate
        self.report_dir = str(self.get_parameter("report_dir").value)
        self.settle = float(self.get_parameter("settle").value)
        if not (self.settle >= 0 and np.isfinite(self.settle)):
            raise ValueError(f"parameter 'settle' must be >= 0 s, got {self.settle}")
        self.report_gait = None
        self.report_profile = str(self.get_parameter("report_profile").value)
        gait = str(self.get_parameter("report_gait").value)
        if gait:
            from watschel_keyframes.gait import gait_path, load_gait

            self.report_gait = load_gait(gait_path(gait))  # ValueError (GaitError) names the file
            if self.report_profile not in self.report_gait.profiles:
                raise ValueError(f"parameter 'report_profile': {self.report_gait.source} has no profile "
                                 f"'{self.report_profile}'")
        self._rec = None
        self.frame_id = str(self.get_parameter("frame_id").value)
        self.twin = Twin(self.get_parameter("foot").value or None)
        self.viewer = None
        if self.get_parameter("viewer").value:
            if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
                import mujoco.viewer

                self.viewer = mujoco.viewer.launch_passive(self.twin.model, self.twin.data)
            else:
                self.get_logger().warning("viewer requested but no display: running headless")
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        self.pub_gcom = self.create_publisher(PointStamped, "gcom", 10)
        self.pub_base = self.create_publisher(PoseStamped, "base_pose", 10)
        self.pub_report = self.create_publisher(String, "walk_report", sequence_qos())
        self.sub = self.create_subscription(JointTrajectory, TOPIC, self.on_sequence, sequence_qos())
        self._last_wall = time.monotonic()
        self.timer = self.create_timer(1.0 / hz, self.tick)
        self.get_logger().info(f"twin_node ready: foot '{self.twin.foot}', "
                               f"rate {self.rate}x, timestep {self.twin.model.opt.timestep} s")

    def on_sequence(self, msg: JointTrajectory) -> None:
        try:
            seq = KeyframeSequence.from_msg(msg)
            self.twin.start(seq)  # validates (limits, order, size)
        except ValueError as e:
            self.get_logger().error(f"invalid keyframe_sequence ignored, current motion continues: {e}")
            return
        self.get_logger().info(f"playing {len(seq)} keyframes ({seq.duration:.3f} s) from sim time "
                               f"t0 = {self.twin.time:.6f} s")
        if self.report_dir:
            self._rec = {"seq": seq, "t0": self.twin.time, "runs": [], "com_z": float(self.twin.sensor("com")[2])}

    def tick(self) -> None:
        now = time.monotonic()
        dt = min(now - self._last_wall, MAX_CATCH_UP) * self.rate
        self._last_wall = now
        steps = int(dt / self.twin.model.opt.timestep)
        if steps > 0:
            rec = self._rec
            if rec is not None:  # stop exactly at the end of the recording
                left = int(round((rec["t0"] + rec["seq"].duration + self.settle - self.twin.time)
                                 / self.twin.model.opt.timestep))
                steps = max(1, min(steps, left))
            run = self.twin.advance(steps * self.twin.model.opt.timestep)
            if run.blew_up or run.fell:
                self.get_logger().warning(run.message + ("; reset to standing" if run.blew_up else ""))
            if rec is not None:
                rec["runs"].append(run)
                if run.blew_up or self.twin.time >= rec["t0"] + rec["seq"].duration + self.settle - 1e-9:
                    self._rec = None
                    self.write_report(rec)
        self.publish()
        if self.viewer is not None and self.viewer.is_running():
            self.viewer.sync()

    def write_report(self, rec) -> None:
        """The walk report of one recorded sequence (watschel_sim.report), announced on walk_report."""
        r = Recording(0, rec["seq"], rec["t0"], rec["com_z"], self.settle, float("inf"), runs=rec["runs"])
        try:
            s, notes = report_recording(r, self.report_dir, self.twin.foot, self.report_gait, self.report_profile,
                                        video=bool(self.get_parameter("video").value))
        except (ValueError, OSError) as e:
            self.get_logger().error(f"could not write the walk report to '{self.report_dir}': {e}")
            return
        for note in notes:
            self.get_logger().warning(note)
        self.pub_report.publish(String(data=json.dumps(s)))
        self.get_logger().info(f"walk report written to {self.report_dir}: {s['distance_m'] * 100:.2f} cm in "
                               f"{s['duration_s']:.2f} s, fell: {s['fell']}")

    def publish(self) -> None:
        t = self.twin.time
        st = stamp(t)
        self.pub_clock.publish(Clock(clock=st))
        js = JointState()
        js.header.stamp, js.header.frame_id = st, self.frame_id
        js.name = list(self.twin.hinge_names)
        js.position = self.twin.hinge_positions().tolist()
        js.velocity = self.twin.hinge_velocities().tolist()
        torque = dict(zip(self.twin.joint_names, (self.twin.sensor(f"{j}_torque")[0] for j in self.twin.joint_names)))
        js.effort = [float(torque.get(n, 0.0)) for n in js.name]
        self.pub_joints.publish(js)
        g = PointStamped()
        g.header.stamp, g.header.frame_id = st, self.frame_id
        g.point.x, g.point.y = (float(v) for v in self.twin.gcom())
        self.pub_gcom.publish(g)
        p = PoseStamped()
        p.header.stamp, p.header.frame_id = st, self.frame_id
        pos, quat = self.twin.sensor("base_pos"), self.twin.sensor("base_quat")
        p.pose.position.x, p.pose.position.y, p.pose.position.z = (float(v) for v in pos)
        p.pose.orientation.w, p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z = (
            float(v) for v in quat)
        self.pub_base.publish(p)


def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    try:
        node = TwinNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as e:  # bad parameter or config file
        print(f"twin_node: error: {e}", file=sys.stderr)
        return 2
    except Exception:
        if node is not None and not node.context.ok():
            pass  # SIGTERM shut the context down in the middle of a publish: a clean stop
        else:
            raise
    finally:
        if node is not None:
            if node.viewer is not None:
                node.viewer.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
