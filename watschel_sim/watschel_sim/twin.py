"""Twatschel, the headless digital twin: play a joint-space KeyframeSequence in MuJoCo and record it.

    from watschel_keyframes.gait import load_gait
    from watschel_sim.twin import Twin
    twin = Twin(foot="tpu_mat")
    run = twin.play(load_gait("config/gaits/paper.yaml").joint_sequence("sim"))
    run.gcom, run.fell, run.summary()

The model is the generated MJCF of the foot design (urdf/scene.xml, urdf/feet/scene_<design>.xml;
watschel_sim.model.load_spec): building a Twin reads a file and compiles it, nothing is rebuilt.
Servo targets are exactly `KeyframeSequence.sample(t)`; the servo model then limits the target's
rate to max_speed (50 deg/s, config/watschel.yaml) and the actuator force to max_torque (0.2 N m).
Stepping runs in C (mujoco.rollout) in chunks, so a run is fast and a fall or blow-up ends it early.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco import rollout

from watschel_core.config import Geometry, load_geometry

from .description import load_feet
from .model import TwinConfig, apply_config, free_joint_qpos, hinge_map, load_spec, load_twin_config, stand_qpos, standing_joints

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
_INSTABILITY = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)


def _instability_count(data: mujoco.MjData) -> int:
    """How often MuJoCo found NaN/Inf/huge qpos, qvel or qacc (it then resets the data)."""
    return sum(data.warning[w].number for w in _INSTABILITY)


@dataclass
class Run:
    """What one playback recorded, one row per physics step (SI units, world frame: x forward, z up)."""

    time: np.ndarray        # (N,) s since playback start
    target: np.ndarray      # (N, 4) sample(t): servo targets, JOINT_NAMES order
    ctrl: np.ndarray        # (N, 4) targets after the servo's speed limit (the actuator set points)
    joints: np.ndarray      # (N, 4) servo joint angles
    joint_vel: np.ndarray   # (N, 4) servo joint velocities (rad/s)
    hinges: np.ndarray      # (N, H) every hinge joint (mimic ones included), hinge_names order
    gcom: np.ndarray        # (N, 2) ground projection of the whole-body CoM (x, y)
    com_z: np.ndarray       # (N,) CoM height
    base_pos: np.ndarray    # (N, 3) hip-centre position
    base_quat: np.ndarray   # (N, 4) hip orientation (w, x, y, z)
    contacts: np.ndarray    # (N, 2) bool, right / left foot touches the floor
    torque: np.ndarray      # (N, 4) actuator torques (N m)
    hinge_names: list = field(default_factory=list)
    foot: str = ""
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
        last = runs[-1]
        return Run(**arrays, hinge_names=first.hinge_names, foot=first.foot, fell=any(r.fell for r in runs),
                   fall_time=next((r.fall_time for r in runs if r.fell), None), blew_up=any(r.blew_up for r in runs),
                   message=next((r.message for r in runs if r.message != "ok"), last.message),
                   wall_time=sum(r.wall_time for r in runs))


def tilt_of(quat) -> np.ndarray:
    q = np.asarray(quat, float)
    c = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)  # z-axis of the body in world z
    return np.arccos(np.clip(c, -1.0, 1.0))


class Twin:
    """The twin of one foot design. Headless; `model`/`data` are plain MuJoCo objects.

    foot: a design of config/feet.yaml (default: its `default`); its generated scene is loaded.
    config: twin.yaml's parameters (default: config/twin.yaml, which the files were generated from);
        one given here is applied to the loaded model (watschel_sim.model.apply_config).
    geometry: the robot sequences are checked against, and its servo speed limit.
    spec: an MjSpec to compile instead (e.g. `load_spec()` edited into a fixed-base rig).
    """

    def __init__(self, foot: str | None = None, config: TwinConfig | None = None,
                 geometry: Geometry | None = None, spec: mujoco.MjSpec | None = None):
        self.config = config or load_twin_config()
        self.geometry = geometry or load_geometry()
        self.foot = foot or load_feet().default
        if spec is None:
            spec = load_spec(self.foot)
            if config is not None:
                apply_config(spec, config, self.geometry)
        self.spec = spec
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
        self.max_step = self.geometry.max_speed * m.opt.timestep  # rad per step (servo speed limit)
        self.standing = standing_joints(self.config, self.geometry)
        self._seq = None
        self._seq_t0 = 0.0
        self._seq_start = None
        self._target = self.standing.copy()
        self._ctrl = self.standing.copy()
        self.reset()

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, q=None, xy=(0.0, 0.0)) -> None:
        """Stand still at servo angles q (default: the standing keyframe), lowest sole point on the floor."""
        q = self.standing if q is None else np.asarray(q, float).reshape(4)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = stand_qpos(self.model, q, xy, self.joint_names)
        self._target = q.copy()
        self._ctrl = q.copy()
        self.data.ctrl[self._act] = q
        self._seq = None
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
    def start(self, seq, start=None) -> None:
        """Begin playing `seq` now: target(t) = seq.sample(t - now, start), start = the target held so far."""
        seq.validate(self.geometry)
        self._seq = seq
        self._seq_t0 = self.time
        self._seq_start = self._target.copy() if start is None else np.asarray(start, float).reshape(4)

    @property
    def playing(self) -> bool:
        return self._seq is not None and self.time - self._seq_t0 < self._seq.duration

    def targets(self, times) -> np.ndarray:
        """Servo targets (n, 4) at absolute sim times: sample(t) of the current sequence, else the held target."""
        times = np.asarray(times, float)
        if self._seq is None:
            return np.broadcast_to(self._target, times.shape + (4,)).copy()
        return self._seq.sample(times - self._seq_t0, start=self._seq_start)

    def _rate_limit(self, targets: np.ndarray) -> np.ndarray:
        """The servo speed limit: each set point moves at most max_speed * timestep per step."""
        d = self.max_step
        c = [float(v) for v in self._ctrl]
        out = np.empty_like(targets)
        for k, row in enumerate(targets.tolist()):
            for j in range(4):
                e = row[j] - c[j]
                c[j] += d if e > d else (-d if e < -d else e)
            out[k] = c
        return out

    def advance(self, seconds: float) -> Run:
        """Step `seconds` of sim time (rounded to whole steps) and record every step."""
        m, d = self.model, self.data
        n = max(1, int(round(seconds / m.opt.timestep)))
        wall = _time.perf_counter()
        times = self.time + m.opt.timestep * np.arange(n)  # ctrl of step k is applied from times[k]
        target = self.targets(times)
        ctrl = self._rate_limit(target)
        full = np.tile(d.ctrl, (n, 1))
        full[:, self._act] = ctrl
        state0 = np.empty(self._nstate)
        mujoco.mj_getState(m, d, state0, STATE)
        bad_before = _instability_count(d)
        states, sens = rollout.rollout(m, d, state0[None], full[None], initial_warmstart=d.qacc_warmstart[None])
        states, sens = states[0], sens[0]
        blew = (not np.all(np.isfinite(states))) or _instability_count(d) > bad_before
        if blew:
            finite = np.all(np.isfinite(states), axis=1)
            back = np.flatnonzero(np.diff(states[:, 0]) <= 0)  # MuJoCo's reset sends time back to 0
            bad = min(int(np.argmin(finite)) if not finite.all() else n, int(back[0]) + 1 if len(back) else n)
            n = max(1, bad)
            states, sens, target, ctrl = states[:n], sens[:n], target[:n], ctrl[:n]
        else:
            mujoco.mj_setState(m, d, states[-1], STATE)
            mujoco.mj_forward(m, d)
        self._target = target[-1].copy()
        self._ctrl = ctrl[-1].copy()
        qpos = states[:, 1:1 + m.nq]
        qvel = states[:, 1 + m.nq:1 + m.nq + m.nv]
        s = self._sens
        run = Run(time=states[:, 0] - (self._seq_t0 if self._seq is not None else 0.0), target=target, ctrl=ctrl,
                  joints=qpos[:, self._qadr], joint_vel=qvel[:, self._vadr], hinges=qpos[:, self.hinge_qadr],
                  gcom=sens[:, s["com"]][:, :2], com_z=sens[:, s["com"]][:, 2], base_pos=sens[:, s["base_pos"]],
                  base_quat=sens[:, s["base_quat"]],
                  contacts=np.column_stack([sens[:, s["right_foot_touch"]][:, 0] > 0,
                                            sens[:, s["left_foot_touch"]][:, 0] > 0]),
                  torque=np.column_stack([sens[:, s[f"{j}_torque"]][:, 0] for j in self.joint_names]),
                  hinge_names=list(self.hinge_names), foot=self.foot)
        if blew:
            run.blew_up = True
            run.message = f"numerical blow-up (non-finite state or bad accelerations) at t = {self.time:.4f} s"
            self.reset()
        else:
            fallen = (run.tilt > self.config.fall_tilt) | (run.base_pos[:, 2] < self.config.fall_height)
            if fallen.any():
                k = int(np.argmax(fallen))
                run.fell, run.fall_time = True, float(run.time[k])
                run.message = (f"fell at t = {run.fall_time:.3f} s: tilt {run.tilt[k]:.2f} rad, "
                               f"hip height {run.base_pos[k, 2]:.4f} m")
        run.wall_time = _time.perf_counter() - wall
        return run

    def play(self, seq, duration: float | None = None, reset: bool = True, settle: float = 0.0,
             chunk: float = 0.25, stop_on_fall: bool = True) -> Run:
        """Reset to stand (optionally), play `seq` from the standing pose, run `settle` s after its end.

        Returns the Run; a fall (stop_on_fall) or a blow-up ends it early and is reported in the Run.
        """
        if reset:
            self.reset()
        self.start(seq, start=self._target)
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
        """Hold servo angles q (default: the current target) for `seconds`."""
        if q is not None:
            self._target = np.asarray(q, float).reshape(4)
        self._seq = None
        runs, done = [], 0.0
        while done < seconds - 1e-12:
            step = min(0.5, seconds - done)
            runs.append(self.advance(step))
            done += step
            if runs[-1].blew_up or runs[-1].fell:
                break
        return Run.concat(runs)
