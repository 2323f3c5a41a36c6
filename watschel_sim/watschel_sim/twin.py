"""Twatschel, the headless digital twin: play a joint-space KeyframeSequence in MuJoCo and record it.

    from watschel_keyframes.gait import load_gait
    from watschel_sim.twin import Twin
    twin = Twin(foot="tpu_mat")
    run = twin.play(load_gait("config/gaits/paper.yaml").joint_sequence("sim"))
    run.gcom, run.fell, run.summary()

The model is the generated MJCF of the foot design (urdf/scene.xml, urdf/feet/scene_<design>.xml;
watschel_sim.model.load_spec): building a Twin reads a file and compiles it, nothing is rebuilt.

The servos get what the firmware sends (targets="frames", the default): the sequence's integer-µs
keyframe pulses (config/servos.yaml), each servo frame's pulse by the firmware's integer interpolation
and rounding, held for its 20 ms (watschel_core.frames.FramePlayback, docs/frames.md). With
targets="continuous" they get `KeyframeSequence.sample(t)` every step instead (for comparison). With
targets="firmware" the real firmware plays it: the ELF on an emulated ATmega328P in lockstep with the
physics (watschel_sim.firmware, docs/sim.md "Firmware in the loop"), the sequence sent as the bridge's
UPLOAD and PLAY frames, each servo's pulse measured on its pin; MuJoCo then advances one step at a time.
The servo model (`Twin.servo`, watschel_sim.model.ServoModel) then delays the pulse by its latency,
ignores changes within its deadband, limits the set point's speed, and its actuator's gain, damping
and torque limit act on the joint. That command path is open loop: `Twin._command` computes it for any
number of steps without the physics. Stepping (`stepping`) runs in C (mujoco.rollout) in chunks, so a
run is fast and a fall or blow-up ends it early; stepping="python" calls mj_step from Python every step
with the same controls (the reference path, equal to the chunked one bit for bit, tests/test_batch.py)
and is the closed-loop path: `advance(seconds, feedback=f)` lets f change every step's actuator controls
from the live MjData. Many open-loop episodes at once: watschel_sim.batch.

Besides the model's own sensors, a Twin adds one `geomdist` sensor per foot to its model (sole
collision mesh to the floor plane, `add_clearance_sensors`), so the rollout records each sole's
lowest point above the floor every step (`Run.clearance`) at no Python cost.
"""
from __future__ import annotations

import math
import time as _time
from collections import deque
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco import rollout

from watschel_core.config import Geometry, ServoCalibration, load_geometry, load_servos
from watschel_core.frames import FramePlayback, hold_pulses
from watschel_core.names import LEG_NAMES

from .description import load_feet
from .firmware import Lockstep
from .model import (
    ServoModel,
    TwinConfig,
    apply_config,
    apply_servo,
    free_joint_qpos,
    hinge_map,
    load_servo,
    load_spec,
    load_twin_config,
    servo_setpoints,
    stand_qpos,
    standing_joints,
)

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
TARGETS = ("frames", "continuous", "firmware")   # servo targets: the firmware's frames (Python), sample(t),
                                                # or the emulated chip's pins (firmware in the loop)
STEPPING = ("native", "python")      # advance steps in C (mujoco.rollout), or mj_step from Python each step
FLOOR_GEOM = "floor"                 # the scene's floor plane (urdf/scene.xml)
CLEARANCE_CUTOFF = 0.2               # m, geomdist sensors report at most this (the robot is 0.135 m tall)
_INSTABILITY = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                  mujoco.mjtWarning.mjWARN_BADQACC)]


def _instability_count(data: mujoco.MjData) -> int:
    """How often MuJoCo found NaN/Inf/huge qpos, qvel or qacc (it then resets the data)."""
    return int(data.warning.number[_INSTABILITY].sum())


def blow_up_rows(states: np.ndarray, warned: bool) -> int | None:
    """The twin's blow-up rule on the rows (time, qpos, qvel, ...: mjSTATE_FULLPHYSICS) of one advanced chunk:
    None if it ran clean, else how many leading rows a run keeps. Blown up: a non-finite value, or MuJoCo's
    bad qpos/qvel/qacc warning during the chunk (`warned`; MuJoCo then resets the data, so time goes back,
    and mujoco.rollout stops stepping, so the rows repeat). Kept: the rows before the first non-finite one
    and up to the first that does not move forward in time, at least one."""
    finite = np.all(np.isfinite(states), axis=1)
    if finite.all() and not warned:
        return None
    n = len(states)
    back = np.flatnonzero(np.diff(states[:, 0]) <= 0)  # MuJoCo's reset sends time back to 0
    bad = min(int(np.argmin(finite)) if not finite.all() else n, int(back[0]) + 1 if len(back) else n)
    return max(1, bad)


def fall_index(tilt: np.ndarray, height: np.ndarray, config: TwinConfig) -> int | None:
    """The first row where the hip bar tilts past config.fall_tilt or its centre is below fall_height, or None."""
    fallen = (tilt > config.fall_tilt) | (height < config.fall_height)
    return int(np.argmax(fallen)) if fallen.any() else None


def fall_message(t: float, tilt: float, height: float) -> str:
    return f"fell at t = {t:.3f} s: tilt {tilt:.2f} rad, hip height {height:.4f} m"


def blow_up_message(t: float) -> str:
    return f"numerical blow-up (non-finite state or bad accelerations) at t = {t:.4f} s"


@dataclass
class Run:
    """What one playback recorded, one row per physics step (SI units, world frame: x forward, z up)."""

    time: np.ndarray        # (N,) s since playback start
    target: np.ndarray      # (N, 4) servo targets sent (frames: the held frame pulse as an angle), JOINT_NAMES order
    ctrl: np.ndarray        # (N, 4) set points after the servo's latency, deadband and speed limit
    joints: np.ndarray      # (N, 4) servo joint angles
    joint_vel: np.ndarray   # (N, 4) servo joint velocities (rad/s)
    hinges: np.ndarray      # (N, H) every hinge joint (mimic ones included), hinge_names order
    gcom: np.ndarray        # (N, 2) ground projection of the whole-body CoM (x, y)
    com_z: np.ndarray       # (N,) CoM height
    base_pos: np.ndarray    # (N, 3) hip-centre position
    base_quat: np.ndarray   # (N, 4) hip orientation (w, x, y, z)
    contacts: np.ndarray    # (N, 2) bool, right / left foot touches the floor
    torque: np.ndarray      # (N, 4) actuator torques (N m)
    clearance: np.ndarray | None = None  # (N, 2) m, right / left sole's lowest point above the floor (< 0: sunk in)
    hinge_names: list = field(default_factory=list)
    foot: str = ""
    servo: ServoModel | None = None   # the servo model it ran with
    target_source: str = ""           # "frames", "continuous" or "firmware"
    fell: bool = False
    fall_time: float | None = None
    blew_up: bool = False
    message: str = "ok"
    wall_time: float = 0.0

    @property
    def duration(self) -> float:
        return float(self.time[-1]) if len(self.time) else 0.0

    @property
    def real_time_factor(self) -> float:
        return self.duration / self.wall_time if self.wall_time > 0 else math.inf

    @property
    def tilt(self) -> np.ndarray:
        """(N,) angle (rad) between the hip's z axis and the world's z axis."""
        return tilt_of(self.base_quat)

    def summary(self) -> dict:
        return {"foot": self.foot, "duration_s": self.duration, "fell": self.fell, "fall_time_s": self.fall_time,
                "blew_up": self.blew_up, "message": self.message,
                "distance_x_m": float(self.base_pos[-1, 0] - self.base_pos[0, 0]) if len(self.time) else 0.0,
                "max_tilt_rad": float(self.tilt.max()) if len(self.time) else 0.0,
                "real_time_factor": self.real_time_factor}

    @staticmethod
    def concat(runs: list["Run"]) -> "Run":
        first = runs[0]
        arrays = {k: np.concatenate([getattr(r, k) for r in runs]) for k in
                  ("time", "target", "ctrl", "joints", "joint_vel", "hinges", "gcom", "com_z", "base_pos",
                   "base_quat", "contacts", "torque")}
        arrays["clearance"] = (np.concatenate([r.clearance for r in runs])
                               if all(r.clearance is not None for r in runs) else None)
        last = runs[-1]
        return Run(**arrays, hinge_names=first.hinge_names, foot=first.foot, servo=first.servo,
                   target_source=first.target_source, fell=any(r.fell for r in runs),
                   fall_time=next((r.fall_time for r in runs if r.fell), None), blew_up=any(r.blew_up for r in runs),
                   message=next((r.message for r in runs if r.message != "ok"), last.message),
                   wall_time=sum(r.wall_time for r in runs))


def sole_geom(side: str) -> str:
    """The collision geom of a foot's sole in the generated MJCF (watschel_sim.mjcf)."""
    return f"{side}_foot_collision"


def add_clearance_sensors(spec: mujoco.MjSpec) -> bool:
    """Add one geomdist sensor per foot (sole collision geom to the floor plane: the height of the sole's
    lowest point, as lowest_sole_point) to `spec`, once; False where it has no floor or no soles (a rig)."""
    geoms = {g.name for g in spec.geoms}
    if FLOOR_GEOM not in geoms or any(sole_geom(s) not in geoms for s in LEG_NAMES):
        return False
    have = {s.name for s in spec.sensors}
    for side in LEG_NAMES:
        if f"{side}_sole_clearance" not in have:
            spec.add_sensor(name=f"{side}_sole_clearance", type=mujoco.mjtSensor.mjSENS_GEOMDIST,
                            objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=sole_geom(side),
                            reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=FLOOR_GEOM, cutoff=CLEARANCE_CUTOFF)
    return True


def tilt_of(quat) -> np.ndarray:
    q = np.asarray(quat, float)
    c = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)  # z-axis of the body in world z
    return np.arccos(np.clip(c, -1.0, 1.0))


class _Command:
    """What the firmware sends from t0 (absolute sim time) on, as pulses (n, 4) float µs.

    pulses_of(t - t0): a sequence's pulses (its own negative times give its start pose); None: `held`
    from t0 on. Before t0 the command that came before answers (one level: the servo's latency looks
    back at most a few frames), else `held`.
    """

    def __init__(self, t0: float, held, pulses_of=None, before: "_Command | None" = None):
        self.t0, self.held, self.pulses_of, self.before = t0, np.asarray(held, float), pulses_of, before

    def detached(self) -> "_Command":
        return _Command(self.t0, self.held, self.pulses_of)

    def pulses(self, t) -> np.ndarray:
        t = np.asarray(t, float)
        if self.pulses_of is None:
            out = np.broadcast_to(self.held, t.shape + (4,)).copy()
        else:
            out = np.asarray(self.pulses_of(t - self.t0), float)
        early = t < self.t0 - 1e-9
        if self.before is not None and early.any():
            out[early] = self.before.pulses(t[early])
        return out


class Twin:
    """The twin of one foot design. Headless; `model`/`data` are plain MuJoCo objects.

    foot: a design of config/feet.yaml (default: its `default`); its generated scene is loaded.
    config: twin.yaml's parameters (default: config/twin.yaml, which the files were generated from);
        one given here is applied to the loaded model (watschel_sim.model.apply_config).
    geometry: the robot sequences are checked against (joint limits, keyframe capacity).
    spec: an MjSpec to compile instead (e.g. `load_spec()` edited into a fixed-base rig).
    targets: "frames" (what the firmware plays, default), "continuous" (sample(t) every step) or
        "firmware" (the emulated chip plays it; `twin.firmware` is its watschel_sim.firmware.Lockstep,
        FirmwareMissing names the make target when the ELF or the library is not built).
    servo: the servo model (default: load_servo(), the nominal or identified one); `twin.servo = ...`
        replaces it, `twin.max_step` is its speed limit per step.
    calibration: the angle <-> pulse map (default: config/servos.yaml).
    stepping: "native" (mujoco.rollout per chunk, default) or "python" (mj_step from Python every step:
        the reference, and the closed-loop path of `advance(..., feedback=f)`); `twin.stepping` can be set.
    """

    def __init__(self, foot: str | None = None, config: TwinConfig | None = None,
                 geometry: Geometry | None = None, spec: mujoco.MjSpec | None = None, *, targets: str = "frames",
                 servo: ServoModel | None = None, calibration: ServoCalibration | None = None,
                 stepping: str = "native"):
        if targets not in TARGETS:
            raise ValueError(f"targets must be one of {list(TARGETS)}, got {targets!r}")
        self.target_source = targets
        self.stepping = stepping
        self.config = config or load_twin_config()
        self.geometry = geometry or load_geometry()
        self.calibration = calibration or load_servos()
        self.foot = foot or load_feet().default
        if spec is None:
            spec = load_spec(self.foot)
            if config is not None:
                apply_config(spec, config, self.geometry)
        self.spec = spec
        self._clearance = add_clearance_sensors(spec)   # Run.clearance, recorded by the rollout itself
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.joint_names = list(self.geometry.joint_names)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in self.joint_names])
        self._vadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in self.joint_names])
        self._act = np.array([m.actuator(f"{n}_act").id for n in self.joint_names])
        self.hinge_names, self.hinge_qadr, _ = hinge_map(m)
        self.base_qadr = free_joint_qpos(m)  # None for a fixed-base spec
        self._sens = {m.sensor(k).name: slice(m.sensor_adr[k], m.sensor_adr[k] + m.sensor_dim[k])
                      for k in range(m.nsensor)}
        self._nstate = mujoco.mj_stateSize(m, STATE)
        self._rollout = rollout.Rollout(nthread=0)   # one for the twin's life: on the calling thread, no pool
        self.servo = servo if servo is not None else load_servo(self.config, self.geometry)
        self.standing = standing_joints(self.config, self.geometry)
        self.firmware = None
        if targets == "firmware":
            self.firmware = Lockstep(self.calibration, m.opt.timestep)
        self._seq = None
        self._seq_t0 = 0.0
        self.reset()

    @property
    def stepping(self) -> str:
        """How advance steps the physics: "native" (mujoco.rollout) or "python" (mj_step each step)."""
        return self._stepping

    @stepping.setter
    def stepping(self, value: str) -> None:
        if value not in STEPPING:
            raise ValueError(f"stepping must be one of {list(STEPPING)}, got {value!r}")
        self._stepping = value

    # ------------------------------------------------------------------ the servo
    @property
    def servo(self) -> ServoModel:
        """The servo model in use; setting it writes its gain, damping and torque limit into the model."""
        return self._servo

    @servo.setter
    def servo(self, servo: ServoModel) -> None:
        if not isinstance(servo, ServoModel):
            raise TypeError(f"servo must be a ServoModel, got {type(servo).__name__}")
        apply_servo(self.model, servo, self.joint_names)
        self._servo = servo

    @property
    def max_step(self) -> float:
        """The servo speed limit per physics step (rad); setting it sets the servo's speed."""
        return self._servo.speed * self.model.opt.timestep

    @max_step.setter
    def max_step(self, value: float) -> None:
        self.servo = self._servo.replace(speed=value / self.model.opt.timestep)

    def pulses_of_pose(self, q) -> np.ndarray:
        """The pulses (4,) float µs that hold pose q (rad): integers within the hard limits with targets="frames"."""
        q = np.asarray(q, float).reshape(4)
        if self.target_source != "continuous":
            return hold_pulses(q, self.calibration).astype(float)
        return self.calibration.to_pulse_float(q)

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, q=None, xy=(0.0, 0.0)) -> None:
        """Stand still at servo angles q (default: the standing keyframe), lowest sole point on the floor."""
        q = self.standing if q is None else np.asarray(q, float).reshape(4)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = stand_qpos(self.model, q, xy, self.joint_names)
        p = self.pulses_of_pose(q)
        self._cmd = _Command(self.time, p)   # the pose's pulses, sent from now on and before
        self._sent = p.copy()                # the pulses sent in the last step
        self._acted = p.copy()               # the pulses the servo acts on (deadband state)
        self._ctrl = q.copy()                # the set point: where the servo stands
        self.data.ctrl[self._act] = q
        self._seq = None
        if self.firmware is not None:   # power-on, then the chip holds the pose (before t = 0)
            self.firmware.power_on(hold=p)
            self._late = deque()
        mujoco.mj_forward(self.model, self.data)

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._qadr].copy()

    def hinge_positions(self) -> np.ndarray:
        return self.data.qpos[self.hinge_qadr].copy()

    def hinge_velocities(self) -> np.ndarray:
        m = self.model
        return np.array([self.data.qvel[m.jnt_dofadr[m.joint(n).id]] for n in self.hinge_names])

    def recorded_qpos(self, run: Run, k: int) -> np.ndarray:
        """Full qpos of a run's recorded step k (hip pose and every hinge joint), e.g. to render it."""
        qpos = self.model.qpos0.copy()
        if self.base_qadr is not None:
            a = self.base_qadr
            qpos[a:a + 3] = run.base_pos[k]
            qpos[a + 3:a + 7] = run.base_quat[k]
        qpos[self.hinge_qadr] = run.hinges[k]
        return qpos

    def sensor(self, name: str) -> np.ndarray:
        return self.data.sensordata[self._sens[name]].copy()

    def gcom(self) -> np.ndarray:
        return self.sensor("com")[:2]

    # ------------------------------------------------------------------ playback
    def next_frame(self) -> float:
        """When a command given now takes over: frames, the next servo frame start (the firmware's frames
        count from boot, here from t = 0; PLAY starts at a frame); continuous, now. firmware: now before
        the first step (the chip takes the requests before t = 0), else the next frame start (the
        chip's PLAY starts later: after its upload, at the frame its ACK names)."""
        if self.target_source == "continuous" or (self.firmware is not None and self.firmware.origin is None):
            return self.time
        frame_us = round(self.calibration.frame_period * 1e6)
        return -(-round(self.time * 1e6) // frame_us) * frame_us * 1e-6

    def start(self, seq, start=None) -> None:
        """Play `seq` from the next frame (a PLAY now), from `start` (rad; default the pulses sent so far).

        frames: FramePlayback of seq's wire keyframes from the start pose's pulses, frame 0 at
        next_frame(); until then the previous command goes on. continuous: seq.sample(t - now, start).
        Run.time counts from now. ValueError (SequenceError) names what is wrong before anything changes.
        firmware: UPLOAD + PLAY to the chip; it plays from the pulses it holds when PLAY comes (`start`
        is not used), from the frame after the next.
        """
        seq.validate(self.geometry)
        held = self._sent.copy() if start is None else self.pulses_of_pose(start)
        cal = self.calibration
        if self.firmware is not None:
            self.firmware.play(seq)
            self._seq, self._seq_t0 = seq, self.time
            return
        if self.target_source == "frames":
            play = FramePlayback.from_sequence(seq, cal, repeat=1, start=held.astype(np.int64))

            def pulses_of(t):
                return play.sample_pulses(t).astype(float)
        else:
            start_q = cal.to_angle(held)

            def pulses_of(t):
                return cal.to_pulse_float(seq.sample(t, start=start_q))
        self._cmd = _Command(self.next_frame(), held, pulses_of, before=self._cmd.detached())
        self._seq = seq
        self._seq_t0 = self.time

    @property
    def playing(self) -> bool:
        return self._seq is not None and self.time - self._seq_t0 < self._seq.duration

    def pulses(self, times) -> np.ndarray:
        """The pulses (n, 4) float µs sent at absolute sim times (integers with targets="frames")."""
        if self.firmware is not None:
            raise ValueError("targets='firmware': the chip's pulses are known only as it runs (Run.target)")
        return self._cmd.pulses(times)

    def targets(self, times) -> np.ndarray:
        """Servo targets (n, 4) rad sent at absolute sim times: the pulses through the calibration."""
        return self.calibration.to_angle(self.pulses(times))

    def _servo_path(self, times):
        """For steps applied from `times`: (pulses sent (n, 4), pulses acted on, set points (n, 4) rad)."""
        sent = self.pulses(times)
        late = self._servo.latency_frames * self.calibration.frame_period
        received = self.pulses(times - late) if late else sent   # the pulse takes effect late
        ctrl, acted, _ = servo_setpoints(received, self._servo, self.model.opt.timestep, self.calibration.to_angle,
                                         self._acted, self._ctrl)
        return sent, acted, ctrl

    def _command(self, n: int):
        """The open-loop command of the next n steps from now, without the physics: (pulses sent (n, 4), pulses
        acted on, set points (n, 4) rad, actuator controls (n, nu)); row k is applied from time + k * timestep."""
        m, d = self.model, self.data
        times = self.time + m.opt.timestep * np.arange(n)  # ctrl of step k is applied from times[k]
        sent, acted, ctrl = self._servo_path(times)
        full = np.tile(d.ctrl, (n, 1))
        full[:, self._act] = ctrl
        return sent, acted, ctrl, full

    def _step_python(self, full: np.ndarray, feedback=None):
        """mj_step from Python, one step per row of `full` (changed in place to what `feedback` applied): the
        rows mujoco.rollout would record (state after each step, sensors of that step). As mujoco.rollout,
        it stops stepping once a warning counter rises and repeats that step's rows."""
        m, d = self.model, self.data
        n = len(full)
        states, sens = np.empty((n, self._nstate)), np.empty((n, m.nsensordata))
        warnings0 = d.warning.number.copy()
        for k in range(n):
            if feedback is not None:
                row = np.asarray(feedback(self, k, full[k].copy()), float)
                if row.shape != (m.nu,) or not np.all(np.isfinite(row)):
                    raise ValueError(f"feedback must return {m.nu} finite actuator controls, got {row!r}")
                full[k] = row
            d.ctrl[:] = full[k]
            mujoco.mj_step(m, d)
            mujoco.mj_getState(m, d, states[k], STATE)
            sens[k] = d.sensordata
            if (d.warning.number > warnings0).any():
                states[k + 1:], sens[k + 1:] = states[k], sens[k]
                break
        return states, sens

    def advance(self, seconds: float, feedback=None) -> Run:
        """Step `seconds` of sim time (rounded to whole steps) and record every step.

        feedback (stepping="python" only): f(twin, k, controls) -> the actuator controls (nu,) to apply at step
        k of this call, from the live `twin.data` (the state after step k - 1): closed loop on top of the servo
        model, whose own set points go on unchanged; Run.ctrl records what was applied.
        """
        m, d = self.model, self.data
        if feedback is not None and (self.stepping != "python" or self.firmware is not None):
            raise ValueError("feedback needs stepping='python' (the native rollout is open loop) and targets other "
                             "than 'firmware'")
        n = max(1, int(round(seconds / m.opt.timestep)))
        wall = _time.perf_counter()
        bad_before = _instability_count(d)
        if self.firmware is not None:   # the chip in the loop: one mj_step at a time whatever `stepping` says
            states, sens, sent, acted, setpoints = self._step_firmware(n)
            applied = setpoints
        else:
            sent, acted, setpoints, full = self._command(n)
            if self.stepping == "python":
                states, sens = self._step_python(full, feedback)
            else:
                state0 = np.empty((1, self._nstate))
                mujoco.mj_getState(m, d, state0[0], STATE)
                states, sens = np.empty((1, n, self._nstate)), np.empty((1, n, m.nsensordata))
                self._rollout.rollout([m], [d], state0, full[None], skip_checks=True, nstep=n,   # shapes are ours
                                      initial_warmstart=d.qacc_warmstart[None].copy(), state=states, sensordata=sens)
                states, sens = states[0], sens[0]
            applied = full[:, self._act]
        target = self.calibration.to_angle(sent)
        run, kept = self._judge(states, sens, target, applied, _instability_count(d) > bad_before)
        self._sent, self._acted, self._ctrl = sent[kept - 1].copy(), acted[kept - 1].copy(), setpoints[kept - 1].copy()
        if run.blew_up:
            self.reset()
        else:
            mujoco.mj_setState(m, d, states[-1], STATE)
            mujoco.mj_forward(m, d)
        run.wall_time = _time.perf_counter() - wall
        return run

    def _step_firmware(self, n: int):
        """n physics steps in lockstep with the chip (targets="firmware"): each step the servo gets the
        latest pulse completed on its pin (latency: that of latency_frames frames earlier), the chip runs
        the step's cycles, then MuJoCo one mj_step. Returns (states, sensors, sent, acted, set points)."""
        m, d, lock = self.model, self.data, self.firmware
        lock.begin()   # t = 0: the start of the frame PLAY starts at (no-op once running)
        late = int(round(self._servo.latency_frames * self.calibration.frame_period / m.opt.timestep))
        while len(self._late) < late:
            self._late.appendleft(self._sent.copy())
        while len(self._late) > late:
            self._late.popleft()
        states, sens = np.empty((n, self._nstate)), np.empty((n, m.nsensordata))
        sent, acted, ctrl = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
        to_angle, servo, dt, act = self.calibration.to_angle, self._servo, m.opt.timestep, self._act
        held, c = self._acted, self._ctrl
        for k in range(n):
            sent[k] = lock.latest_us                      # completed before this step (causal)
            if late:
                self._late.append(sent[k])
                received = self._late.popleft()
            else:
                received = sent[k]
            ck, ak, c = servo_setpoints(received[None], servo, dt, to_angle, held, c)
            held, acted[k], ctrl[k] = ak[0], ak[0], ck[0]
            d.ctrl[act] = c
            lock.step()                                   # hooks, then the chip's cycles of this step
            mujoco.mj_step(m, d)
            mujoco.mj_getState(m, d, states[k], STATE)
            sens[k] = d.sensordata
        lock.drain()
        return states, sens, sent, acted, ctrl

    def _judge(self, states, sens, target, ctrl, warned: bool, t0: float | None = None) -> tuple[Run, int]:
        """The Run of one advanced chunk's rows with the blow-up and fall rules applied (blow_up_rows,
        fall_index), and how many rows it kept; changes nothing on the twin (watschel_sim.batch judges with it)."""
        last = float(states[-1, 0])   # where the data stands after the chunk (a blown-up rollout stops there)
        kept = blow_up_rows(states, warned)
        if kept is not None:
            states, sens, target, ctrl = states[:kept], sens[:kept], target[:kept], ctrl[:kept]
        run = self._record(states, sens, target, ctrl, t0)
        if kept is not None:
            run.blew_up, run.message = True, blow_up_message(last)
        else:
            k = fall_index(run.tilt, run.base_pos[:, 2], self.config)
            if k is not None:
                run.fell, run.fall_time = True, float(run.time[k])
                run.message = fall_message(run.fall_time, run.tilt[k], run.base_pos[k, 2])
        return run, len(run.time)

    def _t0(self) -> float:
        """What Run.time counts from: the playing sequence's start, else sim time 0."""
        return self._seq_t0 if self._seq is not None else 0.0

    def _record(self, states, sens, target, ctrl, t0: float | None = None) -> Run:
        """The Run of rolled-out states and sensor rows (time from t0, default _t0())."""
        m, s = self.model, self._sens
        qpos = states[:, 1:1 + m.nq]
        qvel = states[:, 1 + m.nq:1 + m.nq + m.nv]
        return Run(time=states[:, 0] - (self._t0() if t0 is None else t0), target=target, ctrl=ctrl,
                   joints=qpos[:, self._qadr], joint_vel=qvel[:, self._vadr], hinges=qpos[:, self.hinge_qadr],
                   gcom=sens[:, s["com"]][:, :2], com_z=sens[:, s["com"]][:, 2], base_pos=sens[:, s["base_pos"]],
                   base_quat=sens[:, s["base_quat"]],
                   contacts=np.column_stack([sens[:, s["right_foot_touch"]][:, 0] > 0,
                                             sens[:, s["left_foot_touch"]][:, 0] > 0]),
                   torque=np.column_stack([sens[:, s[f"{j}_torque"]][:, 0] for j in self.joint_names]),
                   clearance=np.column_stack([sens[:, s[f"{side}_sole_clearance"]][:, 0] for side in LEG_NAMES])
                   if self._clearance else None,
                   hinge_names=list(self.hinge_names), foot=self.foot, servo=self._servo,
                   target_source=self.target_source)

    def play(self, seq, duration: float | None = None, reset: bool = True, settle: float = 0.0,
             chunk: float = 0.25, stop_on_fall: bool = True) -> Run:
        """Reset to stand (optionally), play `seq` from the standing pose, run `settle` s after its end.

        Returns the Run; a fall (stop_on_fall) or a blow-up ends it early and is reported in the Run.
        """
        if reset:
            self.reset()
        self.start(seq)
        total = (seq.duration if duration is None else duration) + settle
        runs, done = [], 0.0
        while done < total - 1e-12:
            step = min(chunk, total - done)
            r = self.advance(step)
            runs.append(r)
            done += step
            if r.blew_up or (r.fell and stop_on_fall):
                break
        return Run.concat(runs)

    def hold(self, seconds: float, q=None) -> Run:
        """Send the pulses of servo angles q (default: those sent now) from the next frame on, for `seconds`."""
        held = self._sent.copy() if q is None else self.pulses_of_pose(q)
        if self.firmware is not None:
            self.firmware.hold(held)
        else:
            self._cmd = _Command(self.next_frame(), held, before=self._cmd.detached())
        self._seq = None
        runs, done = [], 0.0
        while done < seconds - 1e-12:
            step = min(0.5, seconds - done)
            runs.append(self.advance(step))
            done += step
            if runs[-1].blew_up or runs[-1].fell:
                break
        return Run.concat(runs)
