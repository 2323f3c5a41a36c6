"""The keyframe studio's web page: a viser server with the robot in 3D and the editing controls.

All state lives in editing.py (PoseState, GaitDocument) and body.py (RobotBody); this module turns
widget events into calls on them and their state into widgets and scene nodes. Every refused request (an
unreachable pose, a file that does not load, a save that would produce an invalid gait) shows its
reason in the status line and as a notification, and changes nothing.
"""
from __future__ import annotations

import math
import threading
import time
import traceback
from pathlib import Path

import numpy as np
import viser
from viser.extras import ViserUrdf

from watschel_core.config import load_geometry, load_servos
from watschel_core.names import JOINT_NAMES, POSE_NAMES, TOPIC
from watschel_ik.kinematics import forward
from watschel_keyframes.gait import DEFAULT_GAIT
from watschel_sim.description import load_feet
from watschel_sim.twin import Twin

from .body import RobotBody, quat_to_matrix
from .calibrate_page import CalibrationPage
from .editing import JOINT_SYMBOLS, GaitDocument, PoseState, StudioError, pose_ranges

FPS = 30.0  # Hz, preview frame rate
IK_UNITS = {"hip_z": "m", "alpha": "rad", "stepp_diff_1": "m", "stepp_diff_2": "m"}
IK_STEPS = {"hip_z": 1e-4, "alpha": 1e-3, "stepp_diff_1": 1e-4, "stepp_diff_2": 1e-4}  # m, rad per slider tick
JOINT_STEP = 1e-3  # rad per slider tick (about one servo pulse)
COLORS = {"gcom": (220, 30, 30), "com": (240, 120, 20), "support": (20, 150, 60), "trail": (40, 90, 220)}


def _fmt(x: float, unit: str) -> str:
    return f"{x * 1000:.2f} mm" if unit == "m" else f"{x:.4f} rad ({math.degrees(x):.2f}°)"


class Studio:
    """One studio: a gait file open for editing, served on http://host:port."""

    def __init__(self, gait: str | Path = DEFAULT_GAIT, host: str = "127.0.0.1", port: int = 8080,
                 urdf: str | Path | None = None, foot: str | None = None):
        self.geometry = load_geometry()
        self.servos = load_servos()
        self.doc = GaitDocument(gait, self.geometry, self.servos)  # StudioError if it does not load
        self.body = RobotBody(urdf)
        self.pose = PoseState(self.geometry, self.servos)
        self.foot = foot
        self._lock = threading.RLock()
        self._stop_play = threading.Event()
        self._player: threading.Thread | None = None
        self._publishing = False
        self.last_message = ""
        self.feet = foot_designs()  # ConfigError if config/feet.yaml is broken
        if foot and foot not in self.feet:
            raise StudioError(f"--foot: unknown foot design '{foot}'; config/feet.yaml has {sorted(self.feet)}")
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.configure_theme(control_width="large", dark_mode=False, show_logo=False,
                                         show_share_button=False)
        self._build_scene()
        self._build_gui()
        try:
            self.pose.set_pose(self.doc.pose_of(0))
        except StudioError as e:
            self.message(f"keyframe '{self.doc.entry(0)[1]}': {e}", error=True)
        self._refresh_all()
        if not self.last_message:
            self.message(f"opened {self.doc.path}")

    # ------------------------------------------------------------------ scene
    def _build_scene(self) -> None:
        s = self.server.scene
        s.set_up_direction("+z")
        s.add_grid("/floor", width=0.4, height=0.4, cell_size=0.01, section_size=0.05)
        self.robot_frame = s.add_frame("/robot", show_axes=False)
        self.urdf = ViserUrdf(self.server, self.body.urdf, root_node_name="/robot")
        self.gcom_node = s.add_icosphere("/gcom", radius=0.003, color=COLORS["gcom"])
        self.com_node = s.add_icosphere("/com", radius=0.002, color=COLORS["com"])
        self.trail_node = None

        @self.server.on_client_connect
        def _(client: viser.ClientHandle) -> None:
            client.camera.near = 0.001
            client.camera.position = (0.17, -0.21, 0.12)
            client.camera.look_at = (0.0, 0.0, 0.045)

    def draw(self, frame) -> None:
        """Put the robot, CoM, gCoM and support lines of a BodyFrame into the scene."""
        s = self.server.scene
        with self.server.atomic():
            self.robot_frame.wxyz = frame.base_wxyz
            self.robot_frame.position = frame.base_position
            self.gcom_node.position = (frame.gcom[0], frame.gcom[1], 0.0005)
            self.com_node.position = frame.com
            segs = [np.array([[frame.com[0], frame.com[1], frame.com[2]], [frame.gcom[0], frame.gcom[1], 0.0]])]
            s.add_line_segments("/com_drop", np.array(segs), COLORS["com"], thickness=0.0006)
            lines = list(frame.support)
            if len(lines) == 2:  # the support area between the two contact lines
                (a0, a1), (b0, b1) = lines
                lines += [np.array([a0, b0]), np.array([a1, b1])]
            if lines:
                s.add_line_segments("/support", np.array(lines) + [0, 0, 0.0003], COLORS["support"], thickness=0.0012)
            else:
                s.add_line_segments("/support", np.zeros((1, 2, 3)), COLORS["support"], thickness=0.0, visible=False)

    def _draw_pose(self):
        self.urdf.update_cfg(self.body.cfg(self.pose.joints))
        frame = self.body.stand(self.pose.joints, self.pose.pose[1], self.geometry)
        self.draw(frame)
        return frame

    # ------------------------------------------------------------------ gui
    def _build_gui(self) -> None:
        gui = self.server.gui
        self.title = gui.add_markdown("")
        self.status = gui.add_markdown("")
        tabs = gui.add_tab_group()
        with tabs.add_tab("Pose", viser.Icon.ADJUSTMENTS):
            self._build_pose_tab(gui)
        with tabs.add_tab("Keyframes", viser.Icon.LIST):
            self._build_keyframes_tab(gui)
        with tabs.add_tab("Play", viser.Icon.PLAYER_PLAY):
            self._build_play_tab(gui)
        with tabs.add_tab("Calibrate", viser.Icon.RULER):
            self.calibration = CalibrationPage(gui, self.geometry, self.message)

    def _build_pose_tab(self, gui) -> None:
        """IK variable and joint angle sliders, and the readout of joints, pulses and gCoM."""
        ranges = pose_ranges(self.geometry)
        self.ik_sliders = []
        with gui.add_folder("IK variables (paper Fig. 4)"):
            for i, name in enumerate(POSE_NAMES):
                step = IK_STEPS[name]
                lo = math.floor(ranges[i, 0] / step) * step
                hi = math.ceil(ranges[i, 1] / step) * step
                sl = gui.add_slider(f"{name} [{IK_UNITS[name]}]", min=round(lo, 6), max=round(hi, 6), step=step,
                                    initial_value=round((lo + hi) / 2, 6),
                                    hint=_IK_HINTS[name])
                sl.on_update(self._on_ik(i))
                self.ik_sliders.append(sl)
        self.joint_sliders = []
        with gui.add_folder("Joint angles (δ_ij, paper Fig. 3)"):
            for j, name in enumerate(JOINT_NAMES):
                lo, hi = float(self.geometry.lower[j]), float(self.geometry.upper[j])
                sl = gui.add_slider(f"{JOINT_SYMBOLS[j]} [rad]", min=lo, max=hi, step=JOINT_STEP,
                                    initial_value=(lo + hi) / 2, hint=name)
                sl.on_update(self._on_joint(j))
                self.joint_sliders.append(sl)
        self.readout = gui.add_markdown("")

    def _build_keyframes_tab(self, gui) -> None:
        """The timeline: selection, edits, undo/redo, durations per profile, cycles, open/save."""
        self.kf_dropdown = gui.add_dropdown("keyframe", self.doc.labels() or ["-"])
        self.kf_dropdown.on_update(self._on_select)
        self.kf_name = gui.add_text("new name", "", hint="name for Add / Duplicate (empty: automatic)")
        self.kf_edit = gui.add_button_group("edit", ("Add", "Duplicate", "Delete"))
        self.kf_edit.on_click(self._on_edit)
        self.kf_order = gui.add_button_group("order", ("Earlier", "Later", "Store pose"))
        self.kf_order.on_click(self._on_edit)
        self.kf_history = gui.add_button_group("history", ("Undo", "Redo"))
        self.kf_history.on_click(self._on_edit)
        self.profile = gui.add_dropdown("timing profile", self.doc.profiles)
        self.profile.on_update(lambda e: e.client is not None and self._guarded(self._refresh_keyframes))
        self.duration = gui.add_number("segment into it [s]", 0.3, min=0.001, max=60.0, step=0.001,
                                       hint="time to move from the previous keyframe into this one")
        self.duration.on_update(self._on_duration)
        self.cycles = gui.add_number("cycles", self.doc.draft.cycles, min=0, max=1000, step=1)
        self.cycles.on_update(self._on_cycles)
        self.timeline_md = gui.add_markdown("")
        with gui.add_folder("Gait file"):
            self.file_path = gui.add_text("path", str(self.doc.path))
            self.file_buttons = gui.add_button_group("file", ("Open", "Save"))
            self.file_buttons.on_click(self._on_file)

    def _build_play_tab(self, gui) -> None:
        """Kinematic and physics previews, and publishing on a ROS 2 topic."""
        gui.add_markdown("Plays the edited gait with the **timing profile** of the Keyframes tab.")
        self.play_cycles = gui.add_number("cycles to play", min(self.doc.draft.cycles, 2), min=0, max=1000,
                                          step=1)
        self.foot_dropdown = gui.add_dropdown("foot design (twin)", self.feet,
                                              initial_value=self.foot or None)
        self.play_buttons = gui.add_button_group("preview", ("Kinematic", "Physics", "Stop"))
        self.play_buttons.on_click(self._on_play)
        self.play_result = gui.add_markdown("")
        gui.add_markdown("---\n**Publish** the sequence on a ROS 2 topic (to the twin node or the servo bridge).")
        self.topic = gui.add_text("topic", TOPIC)
        self.publish_button = gui.add_button("Publish", icon=viser.Icon.SEND)
        self.publish_button.on_click(self._on_publish)
        self.publish_result = gui.add_markdown("")

    # ------------------------------------------------------------------ messages
    def message(self, text: str, error: bool = False) -> None:
        self.last_message = ("error: " if error else "") + text
        self.status.content = (f"<span style='color:#c0392b'>**⚠ {text}**</span>" if error
                               else f"<span style='color:#1e7b34'>{text}</span>")
        if error:
            for client in self.server.get_clients().values():
                client.add_notification("Refused", text, color="red", auto_close_seconds=8.0)

    def _guarded(self, fn, *args) -> None:
        """Run a handler under the lock; StudioError becomes a visible message, anything else too."""
        with self._lock:
            try:
                fn(*args)
            except StudioError as e:
                self.message(str(e), error=True)
                self._refresh_all()
            except Exception as e:  # a bug must not kill the page: show it
                traceback.print_exc()
                self.message(f"internal error: {type(e).__name__}: {e}", error=True)

    # ------------------------------------------------------------------ refresh widgets from the model
    def _refresh_all(self) -> None:
        self._refresh_pose()
        self._refresh_keyframes()

    def _refresh_pose(self, moved: str | None = None) -> None:
        """Widgets from the model. `moved` ('ik' or 'joints'): the group the user is dragging, left alone
        so a stale value never overwrites a newer one still arriving from the browser."""
        if self.trail_node is not None:  # the last physics preview's gCoM path belongs to that run only
            self.trail_node.remove()
            self.trail_node = None
        with self.server.atomic():
            if moved != "ik":
                for sl, v in zip(self.ik_sliders, self.pose.pose):
                    sl.value = float(np.clip(v, sl.min, sl.max))
            if moved != "joints":
                for sl, v in zip(self.joint_sliders, self.pose.joints):
                    sl.value = float(v)
            frame = self._draw_pose()
            self.readout.content = self._readout(frame)

    def _readout(self, frame) -> str:
        p, q, pulses = self.pose.pose, self.pose.joints, self.pose.pulses
        rows = ["| joint | δ [rad] | δ [°] | pulse [µs] |", "|---|---:|---:|---:|"]
        for j in range(4):
            rows.append(f"| {JOINT_SYMBOLS[j]} {JOINT_NAMES[j].replace('_joint', '')} | {q[j]:+.4f} | "
                        f"{math.degrees(q[j]):+.2f} | {int(pulses[j])} |")
        rows += ["", "| IK variable | value |", "|---|---:|"]
        rows += [f"| {n} | {_fmt(v, IK_UNITS[n])} |" for n, v in zip(POSE_NAMES, p)]
        feet = ", ".join(n for n, low in zip(("right", "left"), frame.feet_low) if low < self.body.CONTACT_TOL)
        rows += ["", f"gCoM (x, y) = ({frame.gcom[0] * 1000:+.1f}, {frame.gcom[1] * 1000:+.1f}) mm; "
                     f"CoM z = {frame.com[2] * 1000:.1f} mm; feet on the floor: {feet or 'none'}"]
        return "\n".join(rows)

    def _refresh_keyframes(self) -> None:
        d = self.doc
        labels = d.labels()
        with self.server.atomic():
            self.kf_dropdown.options = labels
            self.kf_dropdown.value = labels[d.selected]
            if list(self.profile.options) != d.profiles:
                self.profile.options = d.profiles
            _, name = d.entry()
            self.duration.value = float(d.draft.durations[self.profile.value].get(name, 0.3))
            self.cycles.value = d.draft.cycles
            self.file_path.value = str(d.path)
            star = " (modified)" if d.dirty else ""
            self.title.content = f"**Watschel keyframe studio** · gait `{d.name}` · `{d.path.name}`{star}"
            head = "| # | part | keyframe | " + " | ".join(d.profiles) + " |"
            rows = [head, "|---|---|---|" + "---:|" * len(d.profiles)]
            for i, (sec, n) in enumerate(d.timeline()):
                mark = "**▶**" if i == d.selected else str(i)
                rows.append(f"| {mark} | {sec} | {n} | " + " | ".join(f"{d.draft.durations[p].get(n, float('nan')):.3f}"
                                                                       for p in d.profiles) + " |")
            try:
                seq = d.sequence(self.profile.value)
                rows.append(f"\n{len(seq.times)} keyframes, {seq.duration:.2f} s with {d.draft.cycles} cycle(s) "
                            f"({self.profile.value})")
            except StudioError as e:
                rows.append(f"\n<span style='color:#c0392b'>⚠ as it stands the gait is invalid: {e}</span>")
            self.timeline_md.content = "\n".join(rows)

    # ------------------------------------------------------------------ handlers: pose
    def _on_ik(self, i: int):
        def cb(event) -> None:
            if event.client is None:  # our own programmatic update
                return
            self._guarded(lambda: self._set_ik(i, float(event.target.value)))  # the latest value, read under the lock
        return cb

    def _set_ik(self, i: int, value: float) -> None:
        self.pose.set_ik(i, value)
        self.message(f"{POSE_NAMES[i]} = {_fmt(value, IK_UNITS[POSE_NAMES[i]])}: IK solved")
        self._refresh_pose(moved="ik")

    def _on_joint(self, j: int):
        def cb(event) -> None:
            if event.client is None:
                return
            self._guarded(lambda: self._set_joint(j, float(event.target.value)))
        return cb

    def _set_joint(self, j: int, value: float) -> None:
        self.pose.set_joint(j, value)
        self.message(f"{JOINT_SYMBOLS[j]} = {value:+.4f} rad: FK updated the IK variables")
        self._refresh_pose(moved="joints")

    # ------------------------------------------------------------------ handlers: keyframes
    def _on_select(self, event) -> None:
        if event.client is None:
            return
        self._guarded(self._select, event.target.value)

    def _select(self, label: str) -> None:
        labels = self.doc.labels()
        if label not in labels:
            raise StudioError(f"no keyframe '{label}'")
        i = labels.index(label)
        _, name = self.doc.select(i)
        self._refresh_keyframes()
        try:
            self.pose.set_pose(self.doc.pose_of(i))
        except StudioError as e:
            raise StudioError(f"keyframe '{name}' cannot be shown: {e}") from None
        self.message(f"selected '{name}'")
        self._refresh_pose()

    def _on_edit(self, event) -> None:
        self._guarded(self._edit, event.target.value)

    def _edit(self, action: str) -> None:
        d = self.doc
        new = self.kf_name.value.strip() or None
        if action == "Add":
            name = d.add(self.pose.pose, new)
            text = f"added '{name}' (the current pose) after the selected keyframe"
        elif action == "Duplicate":
            name = d.duplicate(new)
            text = f"duplicated as '{name}'"
        elif action == "Delete":
            text = f"deleted '{d.delete()}'"
        elif action in ("Earlier", "Later"):
            sec, name = d.move(-1 if action == "Earlier" else 1)
            text = f"moved '{name}' to position {d.selected} ({sec})"
        elif action == "Store pose":
            text = f"stored the current pose in '{d.set_pose(self.pose.pose)}'"
        elif action == "Undo":
            text = f"undid: {d.undo()}"
        elif action == "Redo":
            text = f"redid: {d.redo()}"
        else:
            raise StudioError(f"unknown action {action!r}")
        if action in ("Add", "Duplicate"):
            self.kf_name.value = ""
        self._refresh_keyframes()
        if action in ("Delete", "Undo", "Redo", "Earlier", "Later", "Duplicate"):
            try:
                self.pose.set_pose(d.pose_of())
            except StudioError:
                pass  # keep the current pose; the timeline says what is wrong
            self._refresh_pose()
        self.message(text)

    def _on_duration(self, event) -> None:
        if event.client is None:
            return
        self._guarded(self._set_duration, event.target.value)

    def _set_duration(self, value) -> None:
        name = self.doc.set_duration(self.profile.value, value)
        self.message(f"'{name}': segment {float(value):.3f} s in profile '{self.profile.value}'")
        self._refresh_keyframes()

    def _on_cycles(self, event) -> None:
        if event.client is None:
            return
        self._guarded(self._set_cycles, event.target.value)

    def _set_cycles(self, value) -> None:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        self.message(f"cycles = {self.doc.set_cycles(value)}")
        self._refresh_keyframes()

    def _on_file(self, event) -> None:
        self._guarded(self._file, event.target.value)

    def _file(self, action: str) -> None:
        path = self.file_path.value.strip()
        if not path:
            raise StudioError("give a gait file path")
        if action == "Open":
            doc = GaitDocument(path, self.geometry, self.servos)  # StudioError: the current one stays open
            lost = " (unsaved edits of the previous file discarded)" if self.doc.dirty else ""
            self.doc = doc
            self._refresh_keyframes()
            try:
                self.pose.set_pose(doc.pose_of(0))
            except StudioError as e:
                self._refresh_pose()
                raise StudioError(f"opened {doc.path}, but keyframe '{doc.entry(0)[1]}': {e}") from None
            self._refresh_pose()
            self.message(f"opened {doc.path}{lost}")
        elif action == "Save":
            out = self.doc.save(path)
            self._refresh_keyframes()
            self.message(f"saved {out} (validated: loads, every profile reachable)")

    # ------------------------------------------------------------------ play
    def _on_play(self, event) -> None:
        action = event.target.value
        if action == "Stop":
            self._stop_play.set()
            return
        self._guarded(self._start_play, action)

    def _start_play(self, action: str) -> None:
        if self._player is not None and self._player.is_alive():
            raise StudioError("a preview is playing: press Stop first")
        cycles = self.play_cycles.value
        if not float(cycles).is_integer() or cycles < 0:
            raise StudioError(f"cycles to play must be an integer >= 0, got {cycles}")
        profile = self.profile.value
        seq = self.doc.sequence(profile, int(cycles))  # StudioError: invalid gait, nothing plays
        self._stop_play.clear()
        target = self._play_kinematic if action == "Kinematic" else self._play_physics
        self._player = threading.Thread(target=self._run_player, args=(target, seq, profile), daemon=True)
        self._player.start()

    def _run_player(self, target, seq, profile) -> None:
        keep = False
        try:
            keep = bool(target(seq, profile))
        except StudioError as e:
            self.message(str(e), error=True)
        except Exception as e:
            traceback.print_exc()
            self.message(f"preview failed: {type(e).__name__}: {e}", error=True)
        finally:
            if not keep:  # back to the edited pose; a finished physics run stays where it ended
                with self._lock:
                    self._draw_pose()

    def _animate(self, duration: float, show) -> float:
        """Call show(t) at FPS in real time for `duration` s or until Stop; returns the time reached."""
        t0 = time.monotonic()
        t = 0.0
        while not self._stop_play.is_set():
            t = min(time.monotonic() - t0, duration)
            show(t)
            if t >= duration:
                break
            time.sleep(max(0.0, 1.0 / FPS - (time.monotonic() - t0 - t)))
        return t

    def _play_kinematic(self, seq, profile) -> None:
        start = self.pose.joints.copy()
        self.play_result.content = f"kinematic preview, profile '{profile}', {seq.duration:.2f} s"

        def show(t):
            q = seq.sample(t, start=start)
            alpha = float(forward(q, self.geometry)[1])  # eq. (4)
            with self._lock:  # the URDF's FK state is shared with the handlers
                self.urdf.update_cfg(self.body.cfg(q))
                self.draw(self.body.stand(q, alpha, self.geometry))
            self.message(f"kinematic preview: t = {t:.2f} / {seq.duration:.2f} s")

        t = self._animate(seq.duration, show)
        self.message(f"kinematic preview {'done' if t >= seq.duration else 'stopped'} at t = {t:.2f} s")

    def _play_physics(self, seq, profile) -> None:
        foot = self.foot_dropdown.value
        self.message(f"physics preview: simulating {seq.duration:.2f} s in the MuJoCo twin ({foot}) ...")
        wall = time.perf_counter()
        run = Twin(foot=foot, geometry=self.geometry).play(seq, settle=1.0)
        wall = time.perf_counter() - wall
        s = run.summary()
        verdict = (f"<span style='color:#c0392b'>**fell** at t = {run.fall_time:.2f} s</span>" if run.fell else
                   f"<span style='color:#c0392b'>**blew up**: {run.message}</span>" if run.blew_up else
                   "**stayed up**")
        self.play_result.content = (
            f"Twin, foot `{foot}`, profile '{profile}': {verdict} over {s['duration_s']:.2f} s "
            f"(1 s settling after the sequence).  \n"
            f"Walked **{s['distance_x_m'] * 1000:+.1f} mm** in x (hip centre); max tilt "
            f"{math.degrees(s['max_tilt_rad']):.1f}°; simulated in {wall:.2f} s.")
        trail = np.column_stack([run.gcom, np.full(len(run.gcom), 0.0004)])[::20]
        if len(trail) >= 2:
            self.trail_node = self.server.scene.add_line_segments(
                "/gcom_trail", np.stack([trail[:-1], trail[1:]], axis=1), COLORS["trail"], thickness=0.0008)

        def show(t):
            k = min(int(np.searchsorted(run.time, t)), len(run.time) - 1)
            q = run.joints[k]
            with self._lock:
                self.urdf.update_cfg(self.body.cfg(q))
                self.draw(self.body.frame(q, quat_to_matrix(run.base_quat[k]), run.base_pos[k]))
            self.message(f"physics preview: t = {t:.2f} / {run.duration:.2f} s")

        t = self._animate(run.duration, show)
        self.message(f"physics preview {'done' if t >= run.duration else 'stopped'} at t = {t:.2f} s "
                     "(the robot stays where the twin left it until the next edit): "
                     + ("fell" if run.fell else "blew up" if run.blew_up else "stayed up")
                     + f", walked {s['distance_x_m'] * 1000:+.1f} mm")
        return not run.blew_up

    # ------------------------------------------------------------------ publish
    def _on_publish(self, event) -> None:
        self._guarded(self._start_publish)

    def _start_publish(self) -> None:
        if self._publishing:
            raise StudioError("a publish is in progress")
        topic = self.topic.value.strip()
        if not topic or any(c.isspace() for c in topic):
            raise StudioError(f"topic {topic!r} is not a valid ROS topic name")
        profile = self.profile.value
        seq = self.doc.sequence(profile)  # StudioError: nothing is sent
        self._publishing = True
        self.publish_result.content = f"publishing on `{topic}` ..."
        threading.Thread(target=self._publish, args=(seq, topic, profile), daemon=True).start()

    def _publish(self, seq, topic: str, profile: str) -> None:
        try:
            n = self.publish(seq, topic)
            text = (f"sent {len(seq.times)} keyframes ({seq.duration:.2f} s, profile '{profile}') on `{topic}` "
                    f"to {n} subscriber(s)")
            if n == 0:
                text += ": **nobody listened** (start the twin node or the servo bridge first)"
            self.publish_result.content = text
            self.message(text.replace("**", ""), error=n == 0)
        except StudioError as e:
            self.publish_result.content = f"⚠ {e}"
            self.message(str(e), error=True)
        finally:
            self._publishing = False

    @staticmethod
    def publish(seq, topic: str = TOPIC, timeout: float = 3.0) -> int:
        """Send `seq` on `topic` (watschel_keyframes.ros.publish_sequence); matched subscribers."""
        try:
            # Imported here, not at the top: it loads rclpy and the DDS middleware, which the studio does not
            # otherwise need. Without a ROS 2 stack everything but "Publish" keeps working.
            from watschel_keyframes.ros import publish_sequence
        except ImportError as e:
            raise StudioError(f"publish unavailable: ROS 2 (rclpy) does not load: {e}") from None
        try:
            return publish_sequence(seq, topic=topic, wait_for_subscribers=1, timeout=timeout,
                                    node_name="watschel_studio")
        except Exception as e:
            raise StudioError(f"publish failed: {type(e).__name__}: {e}") from None

    # ------------------------------------------------------------------ lifecycle
    @property
    def url(self) -> str:
        host = self.server.get_host()
        host = "localhost" if host in ("0.0.0.0", "127.0.0.1", "::") else host
        return f"http://{host}:{self.server.get_port()}"

    def stop(self) -> None:
        self.calibration.stop()
        self._stop_play.set()
        if self._player is not None:
            self._player.join(timeout=2.0)
        self.server.stop()


def foot_designs() -> list[str]:
    """The foot designs of config/feet.yaml, its default first (the physics preview's dropdown)."""
    feet = load_feet()
    return [feet.default] + sorted(n for n in feet.designs if n != feet.default)


_IK_HINTS = {
    "hip_z": "height of the hip centre above the feet (= CoM_z, eq. 5)",
    "alpha": "roll of the hip bar about +x; > 0 leans the body right, over the right foot (eq. 4)",
    "stepp_diff_1": "x of the right hip end minus x of the right foot; > 0 = foot behind (eq. 2)",
    "stepp_diff_2": "x of the left hip end minus x of the left foot; > 0 = foot behind (eq. 3)",
}
