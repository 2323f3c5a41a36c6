"""The MuJoCo model the twin runs (MuJoCo 4.0.1): which file to load, and the twin's own parameters.

urdf/generate.py writes the model once (watschel_sim.mjcf, Menagerie layout): urdf/watschel.xml, the
robot with the default foot design of config/feet.yaml, urdf/scene.xml (floor and light, includes
it) and, for every other design, urdf/feet/<design>.xml with urdf/feet/scene_<design>.xml. Choosing
a foot design is choosing a file: `load_spec(foot)` reads that scene, nothing is rebuilt.

config/twin.yaml holds what only the twin adds to the robot (solver, servo gain and armature, mimic
stiffness, standing pose, fall thresholds). The generator writes its physics into the files through
`apply_config`; `Twin(config=...)` applies another config the same way. Units: SI, unscaled
(docs/sim.md explains why the paper's x100 scaling is not needed).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from watschel_core.config import ConfigError, Geometry, config_dir, get, load_geometry, read_yaml
from watschel_core.names import POSE_NAMES
from watschel_ik.kinematics import inverse

from .description import description_dir, get_vector, load_feet

TWIN_FILE = "twin.yaml"
ROBOT_XML = "watschel.xml"
SCENE_XML = "scene.xml"
FEET_DIR = "feet"          # urdf/feet/: the model variants of the non-default foot designs
BASE = "base_link"
FREE_JOINT = "floating_base"


@dataclass(frozen=True)
class TwinConfig:
    timestep: float
    integrator: str
    cone: str
    iterations: int
    ls_iterations: int
    equality_solref: tuple
    equality_solimp: tuple
    kp: float
    dampratio: float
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
        "servo.kp", "servo.dampratio", "servo.armature", "servo.damping", "mimic.armature", "mimic.damping",
        "fall_tilt", "fall_height")}
    return TwinConfig(
        timestep=timestep, integrator=_choice(d, "physics.integrator", path, INTEGRATORS),
        cone=_choice(d, "physics.cone", path, CONES),
        iterations=get(d, "physics.iterations", path, kind=int, positive=True),
        ls_iterations=get(d, "physics.ls_iterations", path, kind=int, positive=True),
        equality_solref=eq_solref, equality_solimp=get_vector(d, "physics.equality_solimp", path, 5),
        kp=positive["servo.kp"], dampratio=positive["servo.dampratio"],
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
    for act in spec.actuators:  # torque = kp (target - q) - kv qdot; kv from dampratio at compile time
        act.set_to_position(kp=cfg.kp, dampratio=cfg.dampratio)


# ----------------------------------------------------------------------------- poses
def standing_joints(config: TwinConfig | None = None, geometry: Geometry | None = None) -> np.ndarray:
    """Joint angles (4,) of the standing keyframe (twin.yaml `standing`, through the IK)."""
    cfg = config or load_twin_config()
    return np.asarray(inverse(np.array(cfg.standing), geometry or load_geometry(), method="analytic"), float)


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
