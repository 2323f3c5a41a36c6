"""twin_node: the digital twin as a ROS 2 node (headless by default).

Subscribes  keyframe_sequence (trajectory_msgs/JointTrajectory, transient_local): each new valid
            sequence starts playing at once, from the target held so far; an invalid one is logged
            and ignored, the current motion continues. A sequence that replaces one still playing is
            logged with both (keyframes, duration, header stamp/frame_id, publish time) and the
            publishers on the topic: the last one wins.
Publishes   joint_states (sensor_msgs/JointState: every hinge joint, mimic ones included; effort of
            the four servos), /clock (rosgraph_msgs/Clock, sim time), gcom (geometry_msgs/PointStamped,
            ground projection of the CoM, z = 0), base_pose (geometry_msgs/PoseStamped, hip centre),
            all stamped with sim time in frame `frame_id`.
            imu (sensor_msgs/Imu, frame_id base_link: the MPU-6050 at the hip bar's centre, its axes the
            bar's; watschel_sim.imu's model with the datasheet's noise and bias; angular velocity and
            linear acceleration with their noise covariances, no orientation: orientation_covariance[0]
            = -1, REP 145), one sample per publish.
            walk_report (std_msgs/String, transient_local: the summary.json of the last walk, when
            report_dir is set).
Parameters  (PARAMETERS below, watschel_core.ros.declare_checked/guard_parameters: integers are
            accepted where a number is meant, NaN and inf are not; a bad value at start exits 2, a bad
            runtime change is refused with the reason and the node keeps its old value)
            foot (design of config/feet.yaml, '' = default; start only), servo_speed (deg/s, 0 = the twin's
            servo: nominal or identified; else within config/twin.yaml servo.ranges; start only), rate (sim seconds per wall
            second, 1.0 = real time), publish_rate (Hz), frame_id, viewer (open MuJoCo's passive viewer;
            only if a display exists; start only); report_dir ('' = none): record each sequence from its
            start to `settle` s after its end (at most report_max_s s), then write the walk report there
            (watschel_sim.report: gcom.csv, summary.json, Figs. 14-16, MP4 when `video` and MUJOCO_GL
            allow); a sequence replaced while it is recorded gets its report in report_dir/run_<n>_replaced;
            report_gait and report_profile name the gait and timing profile the sequence was made from, so
            the report knows its cycles and can lay out the matched LIP reference ('' = metrics only).
            A fall is logged once; one after the recorded window is added to that run's report.
            record ('' = off; start only): a folder; the node writes a rosbag2 MCAP bag
            record/twin_node_<UTC time> of keyframe_sequence, task_keyframe_sequence, joint_states, gcom,
            base_pose and /diagnostics (watschel_core.bag, bounded; closed when the node stops).
"""
from __future__ import annotations

import datetime
import json
import math
import os
import sys
import tempfile
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from watschel_core.bag import BagRecorder, new_bag_path
from watschel_core.messages import split_seconds
from watschel_core.names import TASK_TOPIC, TOPIC
from watschel_core.numbers import flag, number
from watschel_core.ros import declare_checked, guard_parameters, parameter_values, record_topics, run_node, sequence_qos
from watschel_core.sequence import KeyframeSequence
from watschel_keyframes.gait import gait_path, load_gait

from .report import Recording, add_late_fall, report_recording
from .twin import Twin
from .walk import sweep_servo

MAX_CATCH_UP = 0.1  # s of wall time one tick catches up at most, so a stalled process never spirals
MAX_RATE = 100.0    # sim seconds per wall second: twice what one core reaches (~50x); bounds one tick's steps
QUEUE = 10          # sequences the subscription keeps until they are taken (sequence_qos() keeps 1)


def _text(value, name):
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    return value


def _num(**bounds):
    return lambda value, name: number(value, name, **bounds)


def _folder(value, name):
    """'' (none), or a folder that exists (created here) and takes a file."""
    path = _text(value, name)
    if path:
        try:
            os.makedirs(path, exist_ok=True)
            with tempfile.TemporaryFile(dir=path):
                pass
        except OSError as e:
            raise ValueError(f"{name}: cannot write into {path}: {e.strerror}") from None
    return path


def _servo_speed(value, name):
    """0 (the twin's servo: nominal, or config/servo_identified.yaml), or a speed in deg/s inside twin.yaml's range."""
    v = number(value, name, low=0)
    if v > 0:
        sweep_servo(v, f"{name} (deg/s)")   # ValueError naming the parameter and the range
    return v


# name: (default, check(value, name) -> value, may change at runtime)
PARAMETERS = {
    "foot": ("", _text, False),
    "servo_speed": (0.0, _servo_speed, False),
    "rate": (1.0, _num(low=0, low_open=True, high=MAX_RATE), True),
    "publish_rate": (100.0, _num(low=0, low_open=True, high=1000), True),
    "frame_id": ("world", _text, True),
    "viewer": (False, flag, False),
    "report_dir": ("", _folder, True),
    "report_gait": ("", _text, True),
    "report_profile": ("real", _text, True),
    "settle": (0.5, _num(low=0, high=60), True),
    "report_max_s": (120.0, _num(low=0, low_open=True, high=600), True),
    "video": (True, flag, True),
    "record": ("", _folder, False),
}
RECORDED = {TOPIC: JointTrajectory, TASK_TOPIC: JointTrajectory, "joint_states": JointState, "gcom": PointStamped,
            "base_pose": PoseStamped, "imu": Imu, "/diagnostics": DiagnosticArray}
IMU_FRAME = "base_link"   # the sensor sits at the hip bar's centre, the origin of base_link (watschel_sim.imu)


def stamp(t: float) -> Time:
    sec, nanosec = split_seconds(t)
    return Time(sec=sec, nanosec=nanosec)


def describe(seq: KeyframeSequence, msg: JointTrajectory, info: dict | None) -> str:
    """A sequence as the log names it: size, header stamp and frame_id if set, the publisher's send time."""
    parts = [f"{len(seq)} keyframes, {seq.duration:.3f} s"]
    st = msg.header.stamp
    if st.sec or st.nanosec:
        parts.append(f"stamp {st.sec}.{st.nanosec:09d}")
    if msg.header.frame_id:
        parts.append(f"frame_id '{msg.header.frame_id}'")
    ts = (info or {}).get("source_timestamp")
    if ts:
        parts.append("sent " + datetime.datetime.fromtimestamp(ts / 1e9).strftime("%H:%M:%S.%f"))
    return ", ".join(parts)


def _publisher(info) -> str:
    """A publisher on the topic: its node's name, or (before discovery has told the name) its endpoint gid."""
    if info.node_name and not info.node_name.startswith("_NODE_NAME_UNKNOWN"):
        return f"{info.node_namespace.rstrip('/')}/{info.node_name}"
    return "gid " + "".join(f"{b:02x}" for b in info.endpoint_gid)


def _report_gait(gait: str, profile: str):
    """The gait a report matches sequences against (None for ''); ValueError naming the parameter."""
    if not gait:
        return None
    g = load_gait(gait_path(gait))  # GaitError (a ValueError) names the file
    if profile not in g.profiles:
        raise ValueError(f"parameter 'report_profile': {g.source} has no profile '{profile}'")
    return g


class TwinNode(Node):
    def __init__(self):
        super().__init__("twin_node")
        declare_checked(self, {name: default for name, (default, _, _) in PARAMETERS.items()})
        self.p = self._checked(parameter_values(self, PARAMETERS))
        self.report_gait = _report_gait(self.p["report_gait"], self.p["report_profile"])
        self.twin = Twin(self.p["foot"] or None)
        if self.p["servo_speed"] > 0:
            self.twin.servo = sweep_servo(self.p["servo_speed"])
        self.viewer = self._viewer() if self.p["viewer"] else None
        self._rec = None        # the Recording in progress
        self._reported = None   # the summary of the last report, until the next sequence starts
        self._playing = None    # (description, twin time it started, duration s) of the last sequence
        self._count, self._fallen = 0, False
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        self.pub_gcom = self.create_publisher(PointStamped, "gcom", 10)
        self.pub_base = self.create_publisher(PoseStamped, "base_pose", 10)
        self.pub_imu = self.create_publisher(Imu, "imu", 10)
        self._imu_cov = self.twin.imu.covariances()
        self.pub_report = self.create_publisher(String, "walk_report", sequence_qos())
        queue = sequence_qos()
        queue.depth = QUEUE  # every publisher's latched sequence arrives and is logged: none is dropped unseen
        self.sub = self.create_subscription(JointTrajectory, TOPIC, self.on_sequence, queue)
        self.bag = self._recorder(queue) if self.p["record"] else None
        guard_parameters(self, PARAMETERS, self._check_change, self._apply_change)
        self._last_wall = time.monotonic()
        self.timer = self.create_timer(1.0 / self.p["publish_rate"], self.tick)
        self.get_logger().info(f"twin_node ready: foot '{self.twin.foot}', servo "
                               f"{math.degrees(self.twin.servo.speed):g} deg/s ({self.twin.servo.source}), "
                               f"rate {self.p['rate']}x, timestep {self.twin.model.opt.timestep} s")

    def _recorder(self, latched) -> BagRecorder:
        """The bag of this run (parameter `record`), fed by raw subscriptions on RECORDED."""
        bag = BagRecorder(new_bag_path(self.p["record"], self.get_name()))  # BagError (a ValueError): exit 2
        self._bag_subs = record_topics(self, bag, RECORDED, {TOPIC: latched, TASK_TOPIC: latched})
        for key, value in (("foot", self.twin.foot), ("targets", self.twin.target_source),
                           ("servo", json.dumps(self.twin.servo.as_dict(), sort_keys=True))):
            bag.describe(f"watschel.{key}", value)   # metadata.yaml custom_data: what drove this run
        self.get_logger().info(f"recording {', '.join(RECORDED)} to the bag {bag.path}")
        return bag

    def _viewer(self):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            self.get_logger().warning("viewer requested but no display: running headless")
            return None
        import mujoco.viewer  # only with a display

        return mujoco.viewer.launch_passive(self.twin.model, self.twin.data)

    # ------------------------------------------------------------------ parameters
    @staticmethod
    def _checked(values: dict) -> dict:
        """Every value checked (PARAMETERS); ValueError naming the first bad one and its accepted range."""
        return {n: PARAMETERS[n][1](v, f"parameter '{n}'") for n, v in values.items()}

    def _check_change(self, values: dict):
        """A runtime change (watschel_core.ros.guard_parameters): the new (parameters, report gait), or ValueError."""
        new = self._checked(values)
        fixed = [n for n in PARAMETERS if not PARAMETERS[n][2] and new[n] != self.p[n]]
        if fixed:
            raise ValueError(f"parameter '{fixed[0]}' is read at start only")
        gait = self.report_gait
        if (new["report_gait"], new["report_profile"]) != (self.p["report_gait"], self.p["report_profile"]):
            gait = _report_gait(new["report_gait"], new["report_profile"])
        return new, gait

    def _apply_change(self, state) -> None:
        new, gait = state
        if new["publish_rate"] != self.p["publish_rate"]:
            self.timer.cancel()
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(1.0 / new["publish_rate"], self.tick)
        self.p, self.report_gait = new, gait

    # ------------------------------------------------------------------ sequences
    def on_sequence(self, msg: JointTrajectory, info: dict) -> None:
        """A new sequence (info: rclpy's MessageInfo, with the publisher's source_timestamp)."""
        try:
            seq = KeyframeSequence.from_msg(msg)
            self.twin.start(seq)  # validates (limits, order, size)
        except ValueError as e:
            self.get_logger().error(f"invalid keyframe_sequence ignored, current motion continues: {e}")
            return
        self._count += 1
        label = f"#{self._count} ({describe(seq, msg, info)})"
        if self._rec is not None or self._still_playing():
            self._log_replacement(label)
        if self._rec is not None:  # its report, up to now, beside the others
            rec, self._rec = self._rec, None
            self._write_report(rec, os.path.join(self.p["report_dir"], f"run_{rec.number}_replaced"), label)
        self._playing, self._reported, self._fallen = (label, self.twin.time, seq.duration), None, False
        self.get_logger().info(f"playing {len(seq)} keyframes ({seq.duration:.3f} s) from sim time "
                               f"t0 = {self.twin.time:.6f} s: sequence {label}")
        if self.p["report_dir"]:
            self._rec = Recording(self._count, seq, self.twin.time, float(self.twin.sensor("com")[2]),
                                  self.p["settle"], self.p["report_max_s"], label)

    def _still_playing(self) -> bool:
        """Whether the last sequence had not ended yet (asked before the new one is recorded as playing)."""
        return self._playing is not None and self.twin.time < self._playing[1] + self._playing[2] - 1e-9

    def _log_replacement(self, label: str) -> None:
        old, t0, _ = self._playing
        pubs = [_publisher(i) for i in self.get_publishers_info_by_topic(TOPIC)]
        self.get_logger().warning(
            f"sequence {label} replaced sequence {old} {self.twin.time - t0:.3f} s (sim) after it started; "
            f"{len(pubs)} publisher(s) on {TOPIC}: {', '.join(pubs) or 'none left'}; the last sequence wins")

    # ------------------------------------------------------------------ stepping
    def tick(self) -> None:
        now = time.monotonic()
        dt = min(now - self._last_wall, MAX_CATCH_UP) * self.p["rate"]
        self._last_wall = now
        step = self.twin.model.opt.timestep
        steps = int(dt / step)
        if steps > 0:
            rec = self._rec
            if rec is not None:  # stop exactly at the end of the recording
                steps = max(1, min(steps, rec.steps_left(self.twin.time, step)))
            run = self.twin.advance(steps * step)
            self._watch(run)
            if rec is not None and rec.add(run, self.twin.time):
                self._rec = None
                self._write_report(rec, self.p["report_dir"])
        self.publish()
        if self.viewer is not None and self.viewer.is_running():
            self.viewer.sync()

    def _watch(self, run) -> None:
        """Log a blow-up, and a fall once (not at every tick while the twin lies); a fall after the recorded
        window of the last report is added to that report."""
        if run.blew_up:
            self.get_logger().warning(run.message + "; reset to standing")
            self._fallen = False
            return
        if not run.fell:
            self._fallen = False
            return
        if self._fallen:
            return
        self._fallen = True
        what = f"sequence {self._playing[0]}" if self._playing else "standing, no sequence played yet"
        self.get_logger().warning(f"{run.message} ({what})")
        if self._reported is not None and self._rec is None:
            s = add_late_fall(self._reported, run.fall_time, run.message)
            self._reported = None
            self.pub_report.publish(String(data=json.dumps(s)))
            self.get_logger().warning(f"the fall came after the recorded window of run {s['run']}: its report in "
                                      f"{s['report_dir']} now says fell: true (fell_after_window)")

    def _write_report(self, rec: Recording, out: str, replaced_by: str = "") -> None:
        """The walk report of one recording (watschel_sim.report), announced on walk_report (a replaced
        one's only in the log)."""
        if not rec.runs:
            self.get_logger().warning(f"run {rec.number} was replaced before the twin stepped it: nothing to report")
            return
        if rec.truncated:
            self.get_logger().warning(f"run {rec.number}: recorded the first {rec.seconds:g} s only "
                                      f"(parameter report_max_s) of the {rec.seq.duration:.3f} s sequence")
        try:
            s, notes = report_recording(rec, out, self.twin.foot, self.report_gait, self.p["report_profile"],
                                        video=self.p["video"], replaced_by=replaced_by)
        except (ValueError, OSError) as e:
            self.get_logger().error(f"could not write the walk report of run {rec.number} to '{out}': {e}")
            return
        for note in notes:
            self.get_logger().warning(note)
        if replaced_by:
            self.get_logger().warning(f"run {rec.number} was replaced after {s['duration_s']:.2f} s: its report is "
                                      f"in {out}")
            return
        self._reported = s
        self.pub_report.publish(String(data=json.dumps(s)))
        self.get_logger().info(f"walk report written to {out}: {s['distance_m'] * 100:.2f} cm in "
                               f"{s['duration_s']:.2f} s, fell: {s['fell']}")

    def publish(self) -> None:
        t = self.twin.time
        st = stamp(t)
        frame = self.p["frame_id"]
        self.pub_clock.publish(Clock(clock=st))
        js = JointState()
        js.header.stamp, js.header.frame_id = st, frame
        js.name = list(self.twin.hinge_names)
        js.position = self.twin.hinge_positions().tolist()
        js.velocity = self.twin.hinge_velocities().tolist()
        torque = dict(zip(self.twin.joint_names, (self.twin.sensor(f"{j}_torque")[0] for j in self.twin.joint_names)))
        js.effort = [float(torque.get(n, 0.0)) for n in js.name]
        self.pub_joints.publish(js)
        g = PointStamped()
        g.header.stamp, g.header.frame_id = st, frame
        g.point.x, g.point.y = (float(v) for v in self.twin.gcom())
        self.pub_gcom.publish(g)
        p = PoseStamped()
        p.header.stamp, p.header.frame_id = st, frame
        pos, quat = self.twin.sensor("base_pos"), self.twin.sensor("base_quat")
        p.pose.position.x, p.pose.position.y, p.pose.position.z = (float(v) for v in pos)
        p.pose.orientation.w, p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z = (
            float(v) for v in quat)
        self.pub_base.publish(p)
        accel, gyro = self.twin.imu.sample(self.twin.data)
        m = Imu()
        m.header.stamp, m.header.frame_id = st, IMU_FRAME
        m.orientation_covariance[0] = -1.0   # no orientation estimate (REP 145)
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (float(v) for v in gyro)
        m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (float(v) for v in accel)
        m.angular_velocity_covariance, m.linear_acceleration_covariance = self._imu_cov
        self.pub_imu.publish(m)

    def destroy_node(self):
        if self.viewer is not None:
            self.viewer.close()
        if self.bag is not None:
            self.bag.close()
            self.get_logger().info(f"bag closed: {self.bag.summary()}")
        return super().destroy_node()


def main(args=None) -> int:
    return run_node(TwinNode, args, name="twin_node")  # a bad parameter at start: one line, exit 2


if __name__ == "__main__":
    sys.exit(main())
