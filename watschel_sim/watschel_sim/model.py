"""The MuJoCo model the twin runs (MuJoCo 4.0.1): which file to load, and the twin's own parameters.

urdf/generate.py writes the model once (watschel_sim.mjcf, Menagerie layout): urdf/watschel.xml, the
robot with the default foot design of config/feet.yaml, urdf/scene.xml (floor and light, includes
it) and, for every other design, urdf/feet/<design>.xml with urdf/feet/scene_<design>.xml. Choosing
a foot design is choosing a file: `load_spec(foot)` reads that scene, nothing is rebuilt.

config/twin.yaml holds what only the twin adds to the robot (solver, servo model and its plausible
ranges, armature, mimic stiffness, standing pose, fall thresholds). The generator writes its physics
into the files through `apply_config`; `Twin(config=...)` applies another config the same way. Units:
SI, unscaled (docs/sim.md explains why the paper's x100 scaling is not needed).

The hobby servo is `ServoModel` (speed and torque limit, gain, damping, deadband, latency): its nominal
values come from twin.yaml and config/watschel.yaml, replaced by config/servo_identified.yaml where
`watschel-sim identify` wrote one (`load_servo`); `ServoRanges` holds twin.yaml's plausible range of
each parameter, `servo_setpoints` is its command path step by step (shared by the twin and the
identification rig), `apply_servo` writes its actuator part into a compiled model.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from watschel_core.config import ConfigError, Geometry, config_dir, get, load_geometry, read_yaml
from watschel_core.names import POSE_NAMES
from watschel_core.numbers import flag, number
from watschel_ik.kinematics import inverse

from .description import description_dir, get_vector, load_feet

TWIN_FILE = "twin.yaml"
IDENTIFIED_FILE = "servo_identified.yaml"   # written by watschel-sim identify, read by load_servo when present
ROBOT_XML = "watschel.xml"
SCENE_XML = "scene.xml"
FEET_DIR = "feet"          # urdf/feet/: the model variants of the non-default foot designs
BASE = "base_link"
FREE_JOINT = "floating_base"


# ----------------------------------------------------------------------------- the servo
SERVO_PARAMS = ("speed", "torque", "kp", "kv", "deadband", "latency_frames")
SERVO_UNITS = {"speed": "rad/s", "torque": "N m", "kp": "N m/rad", "kv": "N m s/rad", "deadband": "us",
               "latency_frames": "frames"}


def _servo_number(value, param: str, name: str, error=ValueError):
    """One ServoModel parameter, checked: speed, torque, kp > 0; kv, deadband >= 0; latency_frames an integer >= 0."""
    if param in ("speed", "torque", "kp"):
        return number(value, name, low=0, low_open=True, error=error)
    return number(value, name, low=0, integer=param == "latency_frames", error=error)


@dataclass(frozen=True)
class ServoModel:
    """A hobby position servo (the same for every joint); docs/sim.md "Servo model".

    Every physics step the servo receives the pulse of servo frame n - latency_frames (the pulse takes
    effect that many 20 ms frames late), ignores a pulse that differs by less than `deadband` µs from
    the one it acts on, moves its set point toward that pulse's angle by at most speed * timestep, and
    its motor applies torque = clamp(kp (set point - q) - kv q̇, ±torque). No backlash: nothing
    measured on Watschel's servos says how much, and a horn step response cannot identify it.
    """

    speed: float               # rad/s, speed limit of the set point (config/watschel.yaml servo_model.max_speed)
    torque: float              # N m, actuator force limit (servo_model.max_torque)
    kp: float                  # N m / rad, position gain
    kv: float                  # N m s / rad, velocity damping of the motor
    deadband: float = 0.0      # µs, pulse changes smaller than this are ignored
    latency_frames: int = 0    # servo frames (config/servos.yaml frame_period) a pulse takes effect late
    source: str = field(default="", compare=False)   # where the values came from

    def __post_init__(self):
        for p in SERVO_PARAMS:
            object.__setattr__(self, p, _servo_number(getattr(self, p), p, f"servo {p} ({SERVO_UNITS[p]})"))

    def replace(self, source: str | None = None, **values) -> "ServoModel":
        """This servo with some parameters replaced (checked like the constructor's)."""
        unknown = set(values) - set(SERVO_PARAMS)
        if unknown:
            raise ValueError(f"unknown servo parameter(s) {sorted(unknown)}; have {list(SERVO_PARAMS)}")
        return replace(self, **values, source=self.source if source is None else source)

    def scaled(self, speed: float = 1.0, torque: float = 1.0, kp: float = 1.0, kv: float = 1.0) -> "ServoModel":
        """Factors on the continuous parameters (a perturbed twin: `twin.servo = twin.servo.scaled(speed=0.9)`)."""
        f = {"speed": speed, "torque": torque, "kp": kp, "kv": kv}
        for k, v in f.items():
            number(v, f"servo {k} factor", low=0, low_open=True)
        label = ", ".join(f"{k} x{v:g}" for k, v in f.items() if v != 1.0)
        return self.replace(**{k: getattr(self, k) * v for k, v in f.items()},
                            source=f"{self.source}, {label}" if label else self.source)

    def as_dict(self) -> dict:
        """The parameters with their units in the keys, for summary.json and reports."""
        return {"speed_rad_s": self.speed, "speed_deg_s": math.degrees(self.speed), "torque_n_m": self.torque,
                "kp_n_m_per_rad": self.kp, "kv_n_m_s_per_rad": self.kv, "deadband_us": self.deadband,
                "latency_frames": self.latency_frames, "source": self.source}


def _range_text(param: str, low: float, high: float) -> str:
    if param == "speed":
        return f"[{low:.6g}, {high:.6g}] rad/s ([{math.degrees(low):.4g}, {math.degrees(high):.4g}] deg/s)"
    return f"[{low:g}, {high:g}] {SERVO_UNITS[param]}"


def _shown(v) -> str:
    """A parameter value for a message; an integer too large for a float by its order of magnitude."""
    return f"about 1e{len(str(abs(v))) - 1}" if isinstance(v, int) and abs(v) >= 10**15 else f"{v:g}"


@dataclass(frozen=True)
class ServoRanges:
    """The plausible range [low, high] of every ServoModel parameter (twin.yaml `servo.ranges`)."""

    bounds: dict               # param -> (low, high)
    source: str = ""

    def __getitem__(self, param: str) -> tuple:
        return self.bounds[param]

    def check(self, servo: ServoModel, names: dict | None = None, error=ValueError) -> ServoModel:
        """`servo` if every parameter lies in its range, else `error` naming it (names: param -> option name)."""
        for p in SERVO_PARAMS:
            low, high = self.bounds[p]
            v = getattr(servo, p)
            if not low <= v <= high:
                shown = f"{v:.6g} rad/s ({math.degrees(v):.4g} deg/s)" if p == "speed" else _shown(v)
                raise error(f"{(names or {}).get(p, 'servo ' + p)} must be in {_range_text(p, low, high)}, the "
                            f"plausible range of {self.source or TWIN_FILE} 'servo.ranges.{p}'; got {shown}")
        return servo

    def pick(self, servo: ServoModel, names: dict | None = None, **values) -> ServoModel:
        """`servo` with `values` (None: keep) replaced, each checked against its range (CLI options:
        `ranges.pick(servo, {"speed": "--servo-speed"}, speed=math.radians(deg_s))`)."""
        given = {k: v for k, v in values.items() if v is not None}
        names = names or {}
        for k, v in given.items():   # the type first, with the option's name
            if k not in SERVO_PARAMS:
                raise ValueError(f"unknown servo parameter '{k}'; have {list(SERVO_PARAMS)}")
            _servo_number(v, k, names.get(k, f"servo {k}"))
        if not given:
            return servo
        checked = self.check(servo.replace(**given), names)   # before the label formats a huge integer
        label = ", ".join(f"{names.get(k, k)} {(math.degrees(v) if k == 'speed' else v):g}" for k, v in given.items())
        return checked.replace(source=f"{servo.source}; {label}" if servo.source else label)


def _load_ranges(d: dict, path) -> ServoRanges:
    bounds = {}
    for p in SERVO_PARAMS:
        node = get(d, f"servo.ranges.{p}", path, kind=list)
        if len(node) != 2:
            raise ConfigError(f"{path}: 'servo.ranges.{p}' must be [low, high], got {node!r}")
        low, high = (_servo_number(v, p, f"{path}: 'servo.ranges.{p}[{k}]'", ConfigError) for k, v in enumerate(node))
        if not low <= high:
            raise ConfigError(f"{path}: 'servo.ranges.{p}': low ({low:g}) must be <= high ({high:g})")
        bounds[p] = (low, high)
    return ServoRanges(bounds, source=str(path))


def nominal_servo(config: "TwinConfig | None" = None, geometry: Geometry | None = None) -> ServoModel:
    """The nominal servo: speed and torque of config/watschel.yaml, gain, damping, deadband, latency of twin.yaml."""
    cfg = config or load_twin_config()
    g = geometry or load_geometry()
    servo = ServoModel(g.max_speed, g.max_torque, cfg.kp, cfg.kv, cfg.deadband, cfg.latency_frames,
                       source=f"nominal ({Path(cfg.source).name or TWIN_FILE}, {Path(g.source).name or 'watschel.yaml'})")
    return cfg.servo_ranges.check(servo, {p: f"nominal servo {p}" for p in SERVO_PARAMS}, error=ConfigError)


def load_servo(config: "TwinConfig | None" = None, geometry: Geometry | None = None,
               identified: str | os.PathLike | None = None) -> ServoModel:
    """The servo the twin uses: nominal_servo(), with the values of config/servo_identified.yaml (`identified`)
    replacing the nominal ones when that file exists. Each value is range-checked; errors name file and key."""
    cfg = config or load_twin_config()
    servo = nominal_servo(cfg, geometry)
    path = Path(identified) if identified is not None else config_dir() / IDENTIFIED_FILE
    if identified is None and not path.is_file():
        return servo
    values = read_identified(path, cfg.servo_ranges)
    return cfg.servo_ranges.check(servo.replace(**values, source=f"identified ({path})"), error=ConfigError)


def read_identified(path: str | os.PathLike, ranges: ServoRanges) -> dict:
    """The `servo:` values (a subset of SERVO_PARAMS) of an identified-servo file, each checked against `ranges`."""
    d = read_yaml(path)
    node = get(d, "servo", path, kind=dict)
    unknown = set(node) - set(SERVO_PARAMS)
    if unknown:
        raise ConfigError(f"{path}: 'servo' has unknown key(s) {sorted(unknown)}; have {list(SERVO_PARAMS)}")
    values = {k: _servo_number(node[k], k, f"{path}: 'servo.{k}'", ConfigError) for k in SERVO_PARAMS if k in node}
    for k, v in values.items():
        low, high = ranges[k]
        if not low <= v <= high:
            raise ConfigError(f"{path}: 'servo.{k}' = {v:g} is outside the plausible range {_range_text(k, low, high)} "
                              f"of {ranges.source} 'servo.ranges.{k}'")
    return values


def servo_setpoints(pulses, servo: ServoModel, timestep: float, to_angle, held, ctrl):
    """The servo's command path over n steps: deadband, then the speed limit (the latency is the caller's,
    a shift of the pulse signal by latency_frames frames).

    pulses (n, J) µs: the pulse each step receives; held (J,): the pulse the servo acted on before;
    ctrl (J,) rad: its set point before; to_angle: pulses -> rad. Returns (set points (n, J) rad,
    the pulses acted on (n, J), the last set point (J,)).
    """
    pulses = np.asarray(pulses, float)
    acted = pulses.copy()
    if servo.deadband > 0:
        db = servo.deadband
        for j in range(pulses.shape[1]):   # joint by joint, on Python floats: the loop is the cost
            h, col = float(held[j]), pulses[:, j].tolist()
            for k, p in enumerate(col):
                if abs(p - h) >= db:   # a change of less than the deadband is ignored
                    h = p
                col[k] = h
            acted[:, j] = col
    goal = np.asarray(to_angle(acted), float)
    d = servo.speed * timestep
    out = np.empty_like(goal)
    last = np.empty(goal.shape[1])
    for j in range(goal.shape[1]):
        c, col = float(ctrl[j]), goal[:, j].tolist()
        for k, g in enumerate(col):
            e = g - c
            c += d if e > d else (-d if e < -d else e)   # at most speed * timestep per step
            col[k] = c
        out[:, j] = col
        last[j] = c
    return out, acted, last


def apply_servo(model: mujoco.MjModel, servo: ServoModel, joint_names) -> None:
    """Write the servo's actuator part (kp, kv, torque limit) into a compiled model, for `joint_names`' actuators."""
    for name in joint_names:
        a = model.actuator(f"{name}_act").id
        j = model.joint(name).id
        model.actuator_gainprm[a, 0] = servo.kp          # torque = kp ctrl - kp q - kv qdot
        model.actuator_biasprm[a, :3] = [0.0, -servo.kp, -servo.kv]
        model.actuator_forcerange[a] = [-servo.torque, servo.torque]
        model.jnt_actfrcrange[j] = [-servo.torque, servo.torque]


@dataclass(frozen=True)
class TwinConfig:
    timestep: float
    integrator: str
    cone: str
    iterations: int
    ls_iterations: int
    islands: bool            # constraint island discovery (MuJoCo's mjDSBL_ISLAND when false)
    equality_solref: tuple
    equality_solimp: tuple
    kp: float
    kv: float
    deadband: float
    latency_frames: int
    servo_ranges: "ServoRanges"
    servo_armature: float
    servo_damping: float
    mimic_armature: float
    mimic_damping: float
    standing: tuple  # [hip_z, alpha, stepp_diff_1, stepp_diff_2]
    fall_tilt: float
    fall_height: float
    source: str = ""


INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


def _choice(d: dict, key: str, path, choices: dict) -> str:
    value = get(d, key, path, kind=str)
    if value not in choices:
        raise ConfigError(f"{path}: '{key}' is '{value}', not one of {sorted(choices)}")
    return value


def load_twin_config(path: str | os.PathLike | None = None) -> TwinConfig:
    """config/twin.yaml (found by watschel_core.config.config_dir()); errors name the file and the key."""
    path = Path(path) if path is not None else config_dir() / TWIN_FILE
    d = read_yaml(path)
    timestep = get(d, "physics.timestep", path, positive=True)
    eq_solref = get_vector(d, "physics.equality_solref", path, 2)
    if eq_solref[0] < 2 * timestep:
        raise ConfigError(f"{path}: 'physics.equality_solref[0]' ({eq_solref[0]} s) must be >= 2 timesteps "
                          f"({2 * timestep} s), or MuJoCo silently softens it")
    positive = {k: get(d, k, path, positive=True) for k in (
        "servo.kp", "servo.kv", "servo.armature", "servo.damping", "mimic.armature", "mimic.damping",
        "fall_tilt", "fall_height")}
    deadband = _servo_number(get(d, "servo.deadband", path), "deadband", f"{path}: 'servo.deadband'", ConfigError)
    latency = _servo_number(get(d, "servo.latency_frames", path, kind=int), "latency_frames",
                            f"{path}: 'servo.latency_frames'", ConfigError)
    ranges = _load_ranges(d, path)
    for k, v in (("kp", positive["servo.kp"]), ("kv", positive["servo.kv"]), ("deadband", deadband),
                 ("latency_frames", latency)):
        low, high = ranges[k]
        if not low <= v <= high:
            raise ConfigError(f"{path}: 'servo.{k}' = {v:g} is outside its plausible range 'servo.ranges.{k}' "
                              f"{_range_text(k, low, high)}")
    return TwinConfig(
        timestep=timestep, integrator=_choice(d, "physics.integrator", path, INTEGRATORS),
        cone=_choice(d, "physics.cone", path, CONES),
        iterations=get(d, "physics.iterations", path, kind=int, positive=True),
        ls_iterations=get(d, "physics.ls_iterations", path, kind=int, positive=True),
        islands=flag(get(d, "physics.islands", path, kind=object), f"{path}: 'physics.islands'", ConfigError),
        equality_solref=eq_solref, equality_solimp=get_vector(d, "physics.equality_solimp", path, 5),
        kp=positive["servo.kp"], kv=positive["servo.kv"], deadband=deadband, latency_frames=latency,
        servo_ranges=ranges,
        servo_armature=positive["servo.armature"], servo_damping=positive["servo.damping"],
        mimic_armature=positive["mimic.armature"], mimic_damping=positive["mimic.damping"],
        standing=tuple(get(d, f"standing.{k}", path) for k in POSE_NAMES),
        fall_tilt=positive["fall_tilt"], fall_height=positive["fall_height"], source=str(path))


# ----------------------------------------------------------------------------- the files
def scene_path(foot: str | None = None) -> Path:
    """The scene of one foot design (default: config/feet.yaml's `default`), in the description folder."""
    feet = load_feet()
    design = feet[feet.default if foot is None else foot].name  # unknown designs: one error naming feet.yaml
    if design == feet.default:
        return description_dir() / SCENE_XML
    return description_dir() / FEET_DIR / f"scene_{design}.xml"


def load_spec(foot: str | None = None) -> mujoco.MjSpec:
    """The MjSpec of one foot design's scene, read from the generated MJCF (compile it, or edit it first)."""
    path = scene_path(foot)
    if not path.is_file():
        raise ConfigError(f"{path}: missing; run urdf/generate.py")
    return mujoco.MjSpec.from_file(str(path))


def apply_config(spec: mujoco.MjSpec, cfg: TwinConfig, geometry: Geometry) -> None:
    """Write twin.yaml's physics into a spec: solver options, joint armature and damping, mimic stiffness, servo gain.

    The spec must have its actuators; the standing keyframe is not updated (Twin.reset computes the pose itself).
    """
    o = spec.option
    o.timestep = cfg.timestep
    o.integrator = INTEGRATORS[cfg.integrator]
    o.cone = CONES[cfg.cone]
    o.iterations = cfg.iterations
    o.ls_iterations = cfg.ls_iterations
    island = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    o.disableflags = (o.disableflags & ~island) if cfg.islands else (o.disableflags | island)
    servo_joints = set(geometry.joint_names)
    for joint in spec.joints:
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        if joint.name in servo_joints:
            joint.armature, joint.damping = cfg.servo_armature, [cfg.servo_damping, 0, 0]
        else:
            joint.armature, joint.damping = cfg.mimic_armature, [cfg.mimic_damping, 0, 0]
    for eq in spec.equalities:  # the URDF <mimic> joints, as joint equality constraints
        eq.solref = cfg.equality_solref
        eq.solimp = cfg.equality_solimp
    for act in spec.actuators:  # torque = kp (target - q) - kv qdot (the nominal servo; Twin applies its own)
        act.set_to_position(kp=cfg.kp, kv=cfg.kv)


# ----------------------------------------------------------------------------- poses
STAND_DECIMALS = 12  # rad: 1e-12, far below a servo pulse (1e-3 rad), far above 1 ulp (1e-16)


def standing_joints(config: TwinConfig | None = None, geometry: Geometry | None = None) -> np.ndarray:
    """Joint angles (4,) of the standing keyframe (twin.yaml `standing`, through the IK), rounded to STAND_DECIMALS.

    Rounded because numpy's arccos/arctan2 may differ in the last bit between CPUs (SIMD dispatch): the
    generated MJCF keyframe (urdf/*.xml) must be the same on every machine that regenerates it."""
    cfg = config or load_twin_config()
    q = inverse(np.array(cfg.standing), geometry or load_geometry(), method="analytic")
    return np.round(np.asarray(q, float), STAND_DECIMALS)


def hinge_map(model: mujoco.MjModel):
    """(names, qpos addresses) of every hinge joint, and the mimic coupling (joint1 <- c0 + c1 * joint2)."""
    names, adr = [], []
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            names.append(model.joint(j).name)
            adr.append(model.jnt_qposadr[j])
    mimic = []
    for e in range(model.neq):
        if model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT:
            j1, j2 = model.eq_obj1id[e], model.eq_obj2id[e]
            mimic.append((model.jnt_qposadr[j1], model.jnt_qposadr[j2], model.eq_data[e, 0], model.eq_data[e, 1]))
    return names, np.array(adr), mimic


def set_joints(model: mujoco.MjModel, qpos: np.ndarray, q4, joint_names) -> np.ndarray:
    """Write the 4 servo angles and the mimic joints they imply into qpos (in place)."""
    for name, v in zip(joint_names, q4):
        qpos[model.jnt_qposadr[model.joint(name).id]] = v
    _, _, mimic = hinge_map(model)
    for a1, a2, c0, c1 in mimic:  # servo joints first, so masters are set before their mimics
        qpos[a1] = c0 + c1 * qpos[a2]
    return qpos


def lowest_sole_point(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Lowest world z over the vertices of all collision meshes (after mj_kinematics)."""
    low = math.inf
    for gid in range(model.ngeom):
        if model.geom_type[gid] != mujoco.mjtGeom.mjGEOM_MESH or model.geom_contype[gid] == 0:
            continue
        mid = model.geom_dataid[gid]
        v = model.mesh_vert[model.mesh_vertadr[mid]:model.mesh_vertadr[mid] + model.mesh_vertnum[mid]]
        world = v @ data.geom_xmat[gid].reshape(3, 3).T + data.geom_xpos[gid]
        low = min(low, float(world[:, 2].min()))
    return low


def free_joint_qpos(model: mujoco.MjModel) -> int | None:
    """qpos address of the hip's free joint, None in a fixed-base variant (tests, servo identification)."""
    try:
        return int(model.jnt_qposadr[model.joint(FREE_JOINT).id])
    except KeyError:
        return None


def stand_qpos(model: mujoco.MjModel, q4, xy=(0.0, 0.0), joint_names=None) -> np.ndarray:
    """qpos with the servo angles q4, hip upright, and the lowest sole point exactly on the floor."""
    names = joint_names or [model.actuator(a).name[:-4] for a in range(model.nu)]
    data = mujoco.MjData(model)
    qpos = model.qpos0.copy()
    set_joints(model, qpos, q4, names)
    a = free_joint_qpos(model)
    if a is None:  # fixed base: nothing to place
        return qpos
    qpos[a:a + 7] = [xy[0], xy[1], 0.0, 1, 0, 0, 0]
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    qpos[a + 2] = -lowest_sole_point(model, data)
    return qpos
