"""The MuJoCo model of Watschel, built from urdf/watschel.urdf with mujoco.MjSpec (MuJoCo 4.0.1).

build_spec() adds to the URDF import: a free joint on the hip, the servo model (one position
actuator `<joint>_act` per servo, 0.2 N m force limit; the 50 deg/s limit is applied to the target by
`Twin`, since MuJoCo ignores URDF velocity), joint armature and damping, stiff mimic (joint equality)
constraints, Menagerie default classes `visual`/`collision`, per-design foot meshes and contact
parameters (config/feet.yaml), sensors, a standing keyframe and, for the scene, floor and light.
write_mjcf() writes watschel.xml and scene.xml next to the URDF. Units: SI, unscaled (docs/sim.md
explains why the paper's x100 scaling is not needed).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from watschel_core.config import ConfigError, Geometry, get, load_geometry, read_yaml
from watschel_core.names import POSE_NAMES
from watschel_ik.kinematics import inverse

from .description import SIDES, URDF_NAME, Feet, FootDesign, description_dir, foot_inertial, load_feet, load_parts

TWIN_CONFIG = Path(__file__).resolve().parent.parent / "config" / "twin.yaml"
ROBOT_XML = "watschel.xml"
SCENE_XML = "scene.xml"
BASE = "base_link"
FREE_JOINT = "floating_base"
FLOOR = "floor"
VISUAL_GROUP, COLLISION_GROUP = 2, 3


def twin_config_path() -> Path:
    if os.environ.get("WATSCHEL_TWIN_CONFIG"):
        return Path(os.environ["WATSCHEL_TWIN_CONFIG"])
    if TWIN_CONFIG.is_file():
        return TWIN_CONFIG
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("watschel_sim")) / "config" / "twin.yaml"
    except Exception:
        return TWIN_CONFIG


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


def load_twin_config(path: str | os.PathLike | None = None) -> TwinConfig:
    path = Path(path) if path is not None else twin_config_path()
    d = read_yaml(path)

    def vec(key, n):
        v = get(d, key, path, kind=list)
        if len(v) != n or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                                  for x in v):
            raise ConfigError(f"{path}: '{key}' must be a list of {n} finite numbers, got {v!r}")
        return tuple(float(x) for x in v)

    integrator = get(d, "physics.integrator", path, kind=str)
    if integrator not in INTEGRATORS:
        raise ConfigError(f"{path}: 'physics.integrator' is '{integrator}', not one of {sorted(INTEGRATORS)}")
    timestep = get(d, "physics.timestep", path, positive=True)
    cone = get(d, "physics.cone", path, kind=str)
    if cone not in CONES:
        raise ConfigError(f"{path}: 'physics.cone' is '{cone}', not one of {sorted(CONES)}")
    eq_solref = vec("physics.equality_solref", 2)
    if eq_solref[0] < 2 * timestep:
        raise ConfigError(f"{path}: 'physics.equality_solref[0]' ({eq_solref[0]} s) must be >= 2 timesteps "
                          f"({2 * timestep} s), or MuJoCo silently softens it")
    standing = tuple(get(d, f"standing.{k}", path) for k in POSE_NAMES)
    return TwinConfig(
        timestep=timestep, integrator=integrator, cone=cone,
        iterations=get(d, "physics.iterations", path, kind=int, positive=True),
        ls_iterations=get(d, "physics.ls_iterations", path, kind=int, positive=True),
        equality_solref=eq_solref, equality_solimp=vec("physics.equality_solimp", 5),
        kp=get(d, "servo.kp", path, positive=True), dampratio=get(d, "servo.dampratio", path, positive=True),
        servo_armature=get(d, "servo.armature", path, positive=True),
        servo_damping=get(d, "servo.damping", path, positive=True),
        mimic_armature=get(d, "mimic.armature", path, positive=True),
        mimic_damping=get(d, "mimic.damping", path, positive=True),
        standing=standing, fall_tilt=get(d, "fall_tilt", path, positive=True),
        fall_height=get(d, "fall_height", path, positive=True), source=str(path))


def _foot_design(foot, feet: Feet) -> FootDesign:
    if foot is None:
        return feet[feet.default]
    if isinstance(foot, FootDesign):
        return foot
    return feet[foot]


def build_spec(foot: str | FootDesign | None = None, scene: bool = True, config: TwinConfig | None = None,
               geometry: Geometry | None = None, urdf: str | os.PathLike | None = None) -> mujoco.MjSpec:
    """MjSpec of the twin with one foot design (default: config/feet.yaml's `default`)."""
    cfg = config or load_twin_config()
    g = geometry or load_geometry()
    parts = load_parts()
    feet = load_feet(densities=parts["density"])
    design = _foot_design(foot, feet)
    urdf = Path(urdf) if urdf is not None else description_dir() / URDF_NAME
    if not urdf.is_file():
        raise ConfigError(f"{urdf}: missing; run urdf/generate.py")
    spec = mujoco.MjSpec.from_file(str(urdf))
    spec.modelname = "watschel"
    spec.meshdir = str(urdf.parent / "meshes")

    o = spec.option
    o.timestep = cfg.timestep
    o.integrator = INTEGRATORS[cfg.integrator]
    o.cone = CONES[cfg.cone]
    o.iterations = cfg.iterations
    o.ls_iterations = cfg.ls_iterations
    spec.compiler.autolimits = True

    # Menagerie default classes: visual geoms never collide, collision geoms hit only the floor.
    main = spec.default
    main.geom.condim = 3
    visual = spec.add_default("visual", main)
    visual.geom.contype, visual.geom.conaffinity, visual.geom.group = 0, 0, VISUAL_GROUP
    visual.geom.density = 0
    collision = spec.add_default("collision", main)
    collision.geom.contype, collision.geom.conaffinity, collision.geom.group = 1, 0, COLLISION_GROUP
    foot_cls = spec.add_default("foot", collision)
    foot_cls.geom.priority = 1  # foot-floor contacts use the foot design's parameters (feet.yaml)
    foot_cls.geom.friction = design.friction
    foot_cls.geom.solref = design.solref
    foot_cls.geom.solimp = design.solimp

    base = spec.body(BASE)
    base.add_freejoint(name=FREE_JOINT)
    base.add_site(name="imu", pos=[0, 0, 0], size=[0.004, 0, 0], group=4)

    for side in SIDES:  # swap in the chosen sole (the URDF carries the default design's)
        mesh_name = f"{side}_foot_{design.name}"
        if spec.mesh(mesh_name) is None:
            spec.add_mesh(name=mesh_name, file=f"{mesh_name}.stl")
        body = spec.body(f"{side}_foot")
        for geom in body.geoms:
            geom.meshname = mesh_name
        inertial = foot_inertial(design, side, parts)
        body.mass = inertial.mass
        body.ipos = inertial.com
        body.fullinertia = [inertial.inertia[0, 0], inertial.inertia[1, 1], inertial.inertia[2, 2],
                            inertial.inertia[0, 1], inertial.inertia[0, 2], inertial.inertia[1, 2]]
        body.explicitinertial = True
        body.add_site(name=f"{side}_foot_site", pos=[0, 0, 0], size=[0.003, 0, 0], group=4)
        # touch sensor volume: a box around the sole
        body.add_site(name=f"{side}_sole_site", type=mujoco.mjtGeom.mjGEOM_BOX, group=5,
                      pos=[0, 0, -design.height / 2],
                      size=[design.length / 2 + 0.002, design.width / 2 + 0.002, design.height / 2 + 0.003],
                      rgba=[0, 1, 0, 0.2])

    counts: dict[str, int] = {}
    for geom in spec.geoms:
        body = geom.parent.name
        is_visual = geom.contype == 0 and geom.conaffinity == 0
        kind = "visual" if is_visual else "collision"
        k = counts.get(body + kind, 0)
        counts[body + kind] = k + 1
        geom.name = f"{body}_{kind}" + (f"_{k}" if k else "")
        cls = visual if is_visual else (foot_cls if body.endswith("_foot") else collision)
        geom.classname = cls
        geom.contype, geom.conaffinity, geom.group = cls.geom.contype, cls.geom.conaffinity, cls.geom.group
        if is_visual:
            geom.density = 0
        else:
            geom.rgba = [0.5, 0.5, 0.5, 0.5]
            geom.priority = cls.geom.priority
            geom.friction, geom.solref, geom.solimp = cls.geom.friction, cls.geom.solref, cls.geom.solimp

    servo_joints = set(g.joint_names)
    for joint in spec.joints:
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        if joint.name in servo_joints:
            joint.armature, joint.damping = cfg.servo_armature, [cfg.servo_damping, 0, 0]
        else:
            joint.armature, joint.damping = cfg.mimic_armature, [cfg.mimic_damping, 0, 0]
    for eq in spec.equalities:  # URDF <mimic> became joint equality constraints
        eq.solref = cfg.equality_solref
        eq.solimp = cfg.equality_solimp
        eq.name = f"{eq.name1}_mimic"

    for name, lo, hi in zip(g.joint_names, g.lower, g.upper):
        act = spec.add_actuator(name=f"{name}_act", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=cfg.kp, dampratio=cfg.dampratio)
        act.ctrlrange = [lo, hi]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-g.max_torque, g.max_torque]  # the servo's 0.2 N m peak (paper II-E)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE

    sensor = mujoco.mjtSensor
    obj = mujoco.mjtObj
    spec.add_sensor(name="com", type=sensor.mjSENS_SUBTREECOM, objtype=obj.mjOBJ_BODY, objname=BASE)
    spec.add_sensor(name="base_pos", type=sensor.mjSENS_FRAMEPOS, objtype=obj.mjOBJ_XBODY, objname=BASE)
    spec.add_sensor(name="base_quat", type=sensor.mjSENS_FRAMEQUAT, objtype=obj.mjOBJ_XBODY, objname=BASE)
    for side in SIDES:
        spec.add_sensor(name=f"{side}_foot_touch", type=sensor.mjSENS_TOUCH, objtype=obj.mjOBJ_SITE,
                        objname=f"{side}_sole_site")
    for name in g.joint_names:
        spec.add_sensor(name=f"{name}_torque", type=sensor.mjSENS_ACTUATORFRC, objtype=obj.mjOBJ_ACTUATOR,
                        objname=f"{name}_act")

    if scene:
        add_scene(spec)
    q_stand = standing_joints(cfg, g)
    model = spec.compile()
    qpos = stand_qpos(model, q_stand)
    spec.add_key(name="stand", qpos=qpos, ctrl=q_stand)
    return spec


def add_scene(spec: mujoco.MjSpec) -> None:
    """Floor, light, sky and camera defaults of scene.xml (the same values SCENE_TEMPLATE writes)."""
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 720
    spec.visual.global_.azimuth, spec.visual.global_.elevation = 140, -20
    spec.stat.center, spec.stat.extent = [0, 0, 0.06], 0.3
    spec.add_texture(name="skybox", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.3, 0.5, 0.7], rgb2=[0, 0, 0],
                     width=512, height=3072)
    spec.add_texture(name="groundplane", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, mark=mujoco.mjtMark.mjMARK_EDGE,
                     rgb1=[0.2, 0.3, 0.4], rgb2=[0.1, 0.2, 0.3], markrgb=[0.8, 0.8, 0.8], width=300, height=300)
    spec.add_material(name="groundplane", texrepeat=[5, 5], reflectance=0.2, texuniform=True,
                      textures=["", "groundplane"])
    spec.worldbody.add_light(name="top", pos=[0, 0, 1.5], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    spec.worldbody.add_geom(name=FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            material="groundplane", contype=1, conaffinity=1, group=0)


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


def stand_qpos(model: mujoco.MjModel, q4, xy=(0.0, 0.0), joint_names=None) -> np.ndarray:
    """qpos with the servo angles q4, hip upright, and the lowest sole point exactly on the floor."""
    names = joint_names or [model.actuator(a).name[:-4] for a in range(model.nu)]
    data = mujoco.MjData(model)
    qpos = model.qpos0.copy()
    set_joints(model, qpos, q4, names)
    try:
        a = model.jnt_qposadr[model.joint(FREE_JOINT).id]
    except KeyError:  # a fixed-base variant (tests, servo identification): nothing to place
        return qpos
    qpos[a:a + 7] = [xy[0], xy[1], 0.0, 1, 0, 0, 0]
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    qpos[a + 2] = -lowest_sole_point(model, data)
    return qpos


def build_model(foot=None, scene=True, config=None, geometry=None) -> mujoco.MjModel:
    return build_spec(foot, scene=scene, config=config, geometry=geometry).compile()


SCENE_TEMPLATE = """<!-- Generated by urdf/generate.py (watschel_sim.model.write_mjcf). Do not edit: regenerate. -->
<mujoco model="watschel scene">
  <include file="{robot}"/>

  <statistic center="0 0 0.06" extent="0.3"/>

  <visual>
    <global azimuth="140" elevation="-20" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0 1.5" dir="0 0 -1" type="directional"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane" contype="1" conaffinity="1" group="0"/>
  </worldbody>
</mujoco>
"""


def write_mjcf(out_dir: str | os.PathLike | None = None, foot=None) -> list[Path]:
    """Write watschel.xml (the robot, meshes from meshes/) and scene.xml (floor, light; includes it)."""
    out = Path(out_dir) if out_dir is not None else description_dir()
    spec = build_spec(foot, scene=False, urdf=out / URDF_NAME)
    spec.meshdir = "meshes"
    xml = spec.to_xml()
    header = ("<!-- Generated by urdf/generate.py (watschel_sim.model.write_mjcf) from watschel.urdf, "
              "config/feet.yaml and watschel_sim/config/twin.yaml. Do not edit: regenerate. -->\n")
    (out / ROBOT_XML).write_text(header + xml)
    (out / SCENE_XML).write_text(SCENE_TEMPLATE.format(robot=ROBOT_XML))
    return [out / ROBOT_XML, out / SCENE_XML]
