"""urdf/: one geometry source, the parallel-link kinematics and mass properties (issue 4)."""
from pathlib import Path

import numpy as np
import pytest
import yaml
import yourdfpy
from stl import mesh as stl_mesh

from watschel_core.config import ConfigError, load_geometry
from watschel_ik.kinematics import forward
from watschel_sim import description as D
from watschel_sim.mjcf import write_mjcf

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "urdf" / "watschel.urdf"
SIDES = ("right", "left")


@pytest.fixture(scope="module")
def geometry():
    return load_geometry()


@pytest.fixture(scope="module")
def robot():
    return yourdfpy.URDF.load(str(URDF), load_meshes=False, build_collision_scene_graph=False)


def test_committed_files_are_the_generator_output(tmp_path):
    written = D.generate(tmp_path) + write_mjcf(tmp_path)
    committed = ROOT / "urdf"
    names = sorted(p.relative_to(tmp_path).as_posix() for p in written)
    have = sorted([p.relative_to(committed).as_posix() for p in (committed / "meshes").glob("*.stl")]
                  + [p.relative_to(committed).as_posix() for p in (committed / "feet").glob("*.xml")]
                  + [n for n in ("watschel.urdf", "watschel.xml", "scene.xml") if (committed / n).exists()])
    assert names == have, "urdf/ differs from the generator's file list: run urdf/generate.py"
    for rel in names:
        assert (tmp_path / rel).read_bytes() == (committed / rel).read_bytes(), f"{rel} is stale: run urdf/generate.py"


def test_joint_structure_two_servos_and_six_mimics_per_leg(robot, geometry):
    assert robot.actuated_joint_names == list(geometry.joint_names)
    for side in SIDES:
        mimics = [j for j in robot.robot.joints if j.name.startswith(side) and j.mimic is not None]
        assert len(mimics) == 6
        assert sum("support" in j.name or "pin" in j.name for j in mimics) == 4
    for name, lo, hi in zip(geometry.joint_names, geometry.lower, geometry.upper):
        j = robot.joint_map[name]
        assert j.type == "revolute"
        np.testing.assert_allclose([j.limit.lower, j.limit.upper], [lo, hi])
        assert j.limit.effort == pytest.approx(geometry.max_torque)
        assert j.limit.velocity == pytest.approx(geometry.max_speed)
        np.testing.assert_allclose(j.axis, [0, 1, 0])  # positive δ moves the foot toward -x (authors' sign)


def test_feet_follow_forward_kinematics_and_stay_parallel(robot, geometry):
    """Hip end relative to its foot = (stepp_diff_i, 0, l_i), l_i from forward() via eqs. 6 and 9; the knees
    point to +x (forward) for every angle inside the limits, as on the authors' robot (docs/sequence.md)."""
    rng = np.random.default_rng(4)
    offset = np.array(D.load_parts()["support_offset"])
    for q in rng.uniform(geometry.lower, geometry.upper, size=(50, 4)):
        robot.update_cfg(dict(zip(geometry.joint_names, q)))
        hip_z, alpha, s1, s2 = forward(q, geometry)
        l1 = (hip_z - geometry.l3 / 2 * np.sin(alpha)) / np.cos(alpha)  # eq. (6)
        l2 = geometry.l3 * np.tan(alpha) + l1  # eq. (9)
        for side, sign, step, length in (("right", -1, s1, l1), ("left", 1, s2, l2)):
            foot = robot.get_transform(f"{side}_foot", "base_link")
            hip_end = np.array([0.0, sign * geometry.l3 / 2, 0.0])
            np.testing.assert_allclose(hip_end - foot[:3, 3], [step, 0.0, length], atol=1e-9)
            np.testing.assert_allclose(foot[:3, :3], np.eye(3), atol=1e-9)  # parallel to the hip bar
            knee = robot.get_transform(f"{side}_knee_link", "base_link")
            np.testing.assert_allclose(knee[:3, :3], np.eye(3), atol=1e-9)
            # the knee lies ahead of the hip-end-to-foot line (upper link leans forward, lower link back)
            t = (knee[2, 3] - hip_end[2]) / (foot[2, 3] - hip_end[2])
            assert knee[0, 3] >= hip_end[0] + t * (foot[0, 3] - hip_end[0]) - 1e-12
            # the cut parallelograms close: each pin sits on the support pivot of the next body
            pin = robot.get_transform(f"{side}_upper_pin", "base_link")
            np.testing.assert_allclose(pin[:3, 3], knee[:3, 3] + offset, atol=1e-9)
            pin = robot.get_transform(f"{side}_lower_pin", "base_link")
            np.testing.assert_allclose(pin[:3, 3], foot[:3, 3] + offset, atol=1e-9)


def _stl_props(name, density=None):
    m = stl_mesh.Mesh.from_file(str(ROOT / "urdf" / "meshes" / name))
    assert m.is_closed()
    vol, cog, inertia = m.get_mass_properties()
    return vol, cog, inertia


def test_masses_from_mesh_volume_and_measured_parts(robot, geometry):
    parts = D.load_parts()
    pla = parts["density"]["pla"]
    base = robot.link_map["base_link"].inertial.mass
    assert base == pytest.approx(geometry.masses["hip"] + 2 * geometry.masses["servo"])
    for side in SIDES:
        vol, _, _ = _stl_props(f"{side}_upper_link.stl")
        assert robot.link_map[f"{side}_upper_link"].inertial.mass == pytest.approx(vol * pla, rel=1e-6)
        vol, cog, inertia = _stl_props(f"{side}_lower_support.stl")
        link = robot.link_map[f"{side}_lower_support"].inertial
        assert link.mass == pytest.approx(vol * pla, rel=1e-6)
        np.testing.assert_allclose(link.inertia, inertia * pla, rtol=1e-6, atol=1e-15)
        np.testing.assert_allclose(link.origin[:3, 3], cog, atol=1e-7)
        vol, _, _ = _stl_props(f"{side}_knee_bracket.stl")
        knee = robot.link_map[f"{side}_knee_link"].inertial.mass
        assert knee == pytest.approx(vol * pla + geometry.masses["servo"], rel=1e-6)
        feet = D.load_feet()
        foot = feet[feet.default]
        vol, _, _ = _stl_props(f"{side}_foot_{foot.name}.stl")
        assert robot.link_map[f"{side}_foot"].inertial.mass == pytest.approx(vol * parts["density"][foot.material],
                                                                              rel=1e-6)
    total = sum(link.inertial.mass for link in robot.robot.links)
    assert 0.20 < total < 0.30  # 172 g hip + 4 x 9 g servos + printed parts


def test_sole_has_ten_ground_facets_and_a_contact_line():
    feet = D.load_feet()
    for design in feet.designs.values():
        for side in SIDES:
            m = stl_mesh.Mesh.from_file(str(ROOT / "urdf" / "meshes" / f"{side}_foot_{design.name}.stl"))
            n = m.normals / np.linalg.norm(m.normals, axis=1, keepdims=True)
            down = np.unique(np.round(n[n[:, 2] < -1e-6], 6), axis=0)  # distinct downward faces
            assert len(down) == design.facets == 10
            z = m.vectors.reshape(-1, 3)
            low = z[np.isclose(z[:, 2], z[:, 2].min(), atol=1e-7)]
            assert np.ptp(low[:, 0]) == pytest.approx(design.length, rel=1e-6)  # the line runs along x
            assert z[:, 2].min() == pytest.approx(-design.height, abs=5e-5)  # faceting sag of the arc
            sign = -1 if side == "right" else 1
            assert np.mean(low[:, 1]) == pytest.approx(sign * design.offset, abs=design.width / design.facets)


def _write(tmp_path, data, name="feet.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["designs"]["tpu_mat"]["sole"].update(radius=0.01), "designs.tpu_mat.sole.radius"),
    (lambda d: d["designs"]["pla_table"].update(material="wood"), "designs.pla_table.material"),
    (lambda d: d["designs"]["tpu_table"]["contact"].update(friction=[0.7, 0.005]), "designs.tpu_table.contact.friction"),
    (lambda d: d["designs"]["tpu_table"]["contact"].update(solref=[-0.004, 1.0]), "designs.tpu_table.contact.solref[0]"),
    (lambda d: d["designs"]["tpu_mat"]["sole"].pop("height"), "designs.tpu_mat.sole.height"),
    (lambda d: d.update(default="steel"), "'default' is 'steel'"),
    (lambda d: d.update(facets=1), "'facets' must be an integer >= 2"),
])
def test_feet_yaml_rejections_name_the_key(tmp_path, edit, message):
    data = yaml.safe_load((ROOT / "config" / "feet.yaml").read_text())
    edit(data)
    path = _write(tmp_path, data)
    with pytest.raises(ConfigError) as e:
        D.load_feet(path, densities=D.load_parts()["density"])
    assert message in str(e.value) and str(path) in str(e.value)


def test_parts_yaml_rejections(tmp_path):
    data = yaml.safe_load((ROOT / "urdf" / "parts.yaml").read_text())
    data["support"]["offset"] = [0.0, 0.01, 0.0]
    with pytest.raises(ConfigError, match="support.offset"):
        D.load_parts(_write(tmp_path, data, "parts.yaml"))
    data = yaml.safe_load((ROOT / "urdf" / "parts.yaml").read_text())
    data["link"]["width"] = "wide"
    with pytest.raises(ConfigError, match="link.width"):
        D.load_parts(_write(tmp_path, data, "parts.yaml"))
