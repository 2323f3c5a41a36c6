"""Menagerie-style model test of the twin: compiles, steps clean, mimic joints, feet, servo model (issue 4)."""
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from watschel_core.config import ConfigError, config_dir, load_geometry, load_servos
from watschel_core.frames import FramePlayback, hold_pulses
from watschel_core.sequence import KeyframeSequence
from watschel_sim.description import URDF_NAME, description_dir, load_feet, load_parts
from watschel_sim.mjcf import robot_spec
from watschel_sim.model import FREE_JOINT, TWIN_FILE, hinge_map, load_spec, load_twin_config, lowest_sole_point, scene_path
from watschel_sim.twin import Twin

ROOT = Path(__file__).resolve().parents[1]
FEET = load_feet()
DESIGNS = sorted(FEET.designs)
G = load_geometry()
NAMES = ("names", "paths", "mesh_pathadr")  # where a file's model name and folder show; not physics


def _numbers(model: mujoco.MjModel) -> dict:
    """Every numeric array of a compiled model and every scalar of its options, names left out."""
    out = {k: getattr(model, k) for k in dir(model) if not k.startswith(("_", "name_")) and k not in NAMES
           and isinstance(getattr(model, k), np.ndarray)}
    for group in ("opt", "stat", "vis.global_", "vis.map", "vis.headlight"):
        obj = model
        for part in group.split("."):
            obj = getattr(obj, part)
        out.update({f"{group}.{k}": np.asarray(getattr(obj, k)) for k in dir(obj) if not k.startswith("_")
                    and isinstance(getattr(obj, k), (int, float, np.ndarray))})
    return out


def _assert_same_model(a: mujoco.MjModel, b: mujoco.MjModel) -> None:
    na, nb = _numbers(a), _numbers(b)
    assert na.keys() == nb.keys()
    differ = [k for k in na if na[k].shape != nb[k].shape or not np.array_equal(na[k], nb[k], equal_nan=True)]
    assert not differ, f"models differ in {differ}"


@pytest.mark.parametrize("foot", DESIGNS)
def test_each_designs_mjcf_is_the_generated_model_bit_for_bit(foot):
    """The file the twin loads is exactly what the generator builds: every number survives the MJCF text."""
    parts = load_parts()
    built = robot_spec(FEET[foot], load_twin_config(), G, parts, description_dir() / URDF_NAME).compile()
    folder = description_dir() if foot == FEET.default else description_dir() / "feet"
    name = "watschel.xml" if foot == FEET.default else f"{foot}.xml"
    _assert_same_model(mujoco.MjModel.from_xml_path(str(folder / name)), built)


def test_scenes_hold_the_robot_the_floor_and_a_servo_per_joint():
    for foot in DESIGNS:
        model = load_spec(foot).compile()
        assert [model.actuator(k).name for k in range(model.nu)] == [f"{j}_act" for j in G.joint_names]
        assert model.neq == 12  # six mimic joints per leg
        assert model.geom("floor").id == 0 and model.nkey == 1
        meshes = {model.mesh(model.geom_dataid[model.geom(f"{side}_foot_collision").id]).name for side in ("right", "left")}
        assert meshes == {f"right_foot_{foot}", f"left_foot_{foot}"}
        friction = model.geom_friction[model.geom("right_foot_collision").id]
        np.testing.assert_array_equal(friction, FEET[foot].friction)
    assert scene_path() == description_dir() / "scene.xml"


def test_a_config_given_to_the_twin_is_applied_to_the_loaded_model():
    cfg = load_twin_config()
    _assert_same_model(Twin(config=cfg).model, Twin().model)  # the files hold twin.yaml's physics
    other = Twin(config=type(cfg)(**{**cfg.__dict__, "timestep": 0.0005, "kp": 2.0}))
    assert other.model.opt.timestep == 0.0005 and other.model.actuator_gainprm[0, 0] == 2.0
    assert other.max_step == pytest.approx(G.max_speed * 0.0005)


def test_unknown_or_missing_designs_are_one_clear_error(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="unknown foot design 'steel'"):
        Twin("steel")
    (tmp_path / "parts.yaml").write_text((description_dir() / "parts.yaml").read_text())
    monkeypatch.setenv("WATSCHEL_DESCRIPTION_DIR", str(tmp_path))
    with pytest.raises(ConfigError, match="scene.xml: missing; run urdf/generate.py"):
        Twin()


def _random_sequence(rng, n=20, dt=0.1):
    q = rng.uniform(G.lower, G.upper, size=(n, 4))
    return KeyframeSequence(dt * np.arange(1, n + 1), q)


@pytest.mark.parametrize("foot", DESIGNS)
def test_random_targets_step_clean_and_mimics_hold(foot):
    twin = Twin(foot)
    seq = _random_sequence(np.random.default_rng(DESIGNS.index(foot)))
    run = twin.play(seq, duration=2.0, stop_on_fall=False)
    assert not run.blew_up, run.message
    assert [w.number for w in twin.data.warning] == [0] * len(twin.data.warning), "MuJoCo warning"
    assert run.duration == pytest.approx(2.0)
    # mimic constraints: joint1 = c0 + c1 * joint2 within 1e-3 rad at every step
    names, adr, mimic = hinge_map(twin.model)
    col = {a: k for k, a in enumerate(adr)}
    worst = max(np.abs(run.hinges[:, col[a1]] - (c0 + c1 * run.hinges[:, col[a2]])).max() for a1, a2, c0, c1 in mimic)
    assert worst < 1e-3
    # each foot stays parallel to the hip bar: hip + knee_parallel + knee + foot_parallel angles sum to 0
    for side in ("right", "left"):
        chain = [names.index(f"{side}_{j}_joint") for j in ("hip", "knee_parallel", "knee", "foot_parallel")]
        assert np.abs(run.hinges[:, chain].sum(axis=1)).max() < 2e-3


def test_standing_keyframe_stands_for_ten_seconds_with_feet_flat():
    twin = Twin()
    run = twin.hold(10.0)
    assert not run.fell and not run.blew_up, run.message
    assert run.duration == pytest.approx(10.0)
    assert run.tilt.max() < 0.02
    assert abs(run.base_pos[-1, 2] - run.base_pos[0, 2]) < 0.002  # sags < 2 mm
    assert np.linalg.norm(run.base_pos[-1, :2] - run.base_pos[0, :2]) < 0.002  # does not creep
    assert run.contacts[-1].all()
    for side in ("right", "left"):  # foot z axis along world z: the sole lies flat
        z_axis = twin.data.xmat[twin.model.body(f"{side}_foot").id].reshape(3, 3)[:, 2]
        assert z_axis[2] > np.cos(0.01)


def test_reset_puts_the_lowest_sole_point_on_the_floor():
    twin = Twin()
    assert lowest_sole_point(twin.model, twin.data) == pytest.approx(0.0, abs=1e-9)


def _fixed_base_twin(obstacle=None):
    """The twin with the hip bolted 0.3 m above the floor (servo identification rig)."""
    spec = load_spec()
    spec.delete(spec.joint(FREE_JOINT))
    spec.delete(spec.key("stand"))
    spec.body("base_link").pos = [0, 0, 0.3]
    if obstacle is not None:
        spec.worldbody.add_geom(name="obstacle", type=mujoco.mjtGeom.mjGEOM_BOX, pos=obstacle[0], size=obstacle[1],
                                contype=1, conaffinity=1)
    return Twin(spec=spec)


def test_servo_step_moves_no_faster_than_50_deg_per_s():
    twin = _fixed_base_twin()
    q0 = np.array([0.0, 0.0, 0.0, 0.0])
    twin.reset(q0)
    twin.hold(0.3)
    target = q0.copy()
    target[0] = G.lower[0]  # right hip: a 45 degree step
    run = twin.hold(1.5, q=target)
    vmax = G.max_speed
    assert np.abs(run.joint_vel[:, 0]).max() <= vmax * 1.02
    assert np.abs(run.joint_vel[:, 0]).max() >= vmax * 0.9  # it does use the speed it has
    k = np.searchsorted(run.time, run.time[0] + 0.45)
    assert run.joints[k, 0] - q0[0] == pytest.approx(-vmax * 0.45, abs=0.05)  # half-way after 0.45 s
    assert run.joints[-1, 0] == pytest.approx(target[0], abs=0.02)
    assert np.abs(np.diff(run.ctrl[:, 0])).max() <= vmax * twin.model.opt.timestep + 1e-12


def test_servo_stops_at_the_torque_limit_against_an_obstacle():
    # right hip at its lower limit (the block's reaction presses it into the limit, not into its servo),
    # knee straight: the right foot hangs behind its hip end; a block 8 mm in front of its toe
    q0 = np.array([G.lower[0], 0.0, 0.0, 0.0])
    foot_x = G.l11 * np.sin(q0[0])
    foot_z = 0.3 - G.l11 * np.cos(q0[0]) - G.l12
    toe = foot_x + load_feet()[load_feet().default].length / 2
    twin = _fixed_base_twin(obstacle=([toe + 0.008 + 0.01, -G.l3 / 2, foot_z], [0.01, 0.02, 0.02]))
    twin.reset(q0)
    run = twin.hold(2.0, q=[q0[0], G.upper[1], 0.0, 0.0])  # drive the right knee forward, into the block
    assert np.abs(run.torque).max() <= G.max_torque + 1e-9
    assert run.torque[-1, 1] == pytest.approx(G.max_torque, rel=1e-6)  # saturated
    assert run.joints[-1, 1] < 0.25  # stopped at the block (contact after about 0.16 rad), target 0.785
    assert np.abs(run.joint_vel[-500:, 1]).max() < 1e-2  # and stays there
    obstacle = twin.model.geom("obstacle").id
    assert any(obstacle in (c.geom1, c.geom2) for c in twin.data.contact[:twin.data.ncon])


def test_continuous_targets_are_exactly_sample_t():
    twin = Twin(targets="continuous")
    seq = _random_sequence(np.random.default_rng(7), n=8, dt=0.3)
    run = twin.play(seq, settle=0.2)
    dt = twin.model.opt.timestep
    assert run.target_source == "continuous"
    np.testing.assert_allclose(run.target, seq.sample(run.time - dt, start=twin.standing), atol=1e-12)
    assert np.abs(np.diff(run.ctrl, axis=0)).max() <= G.max_speed * dt + 1e-12


def test_frame_targets_are_the_firmwares_pulses_held_for_each_frame():
    """The default: each step's target is the pulse the firmware's player computes for that 20 ms frame."""
    twin = Twin()
    cal = load_servos()
    seq = _random_sequence(np.random.default_rng(7), n=8, dt=0.3)
    run = twin.play(seq, settle=0.2, stop_on_fall=False)
    dt = twin.model.opt.timestep
    assert run.target_source == "frames" and run.duration == pytest.approx(seq.duration + 0.2)
    play = FramePlayback.from_sequence(seq, cal, start=hold_pulses(twin.standing, cal))
    t = run.time - dt                                     # the time each step's target is applied from
    n = np.rint(t * 1000).astype(int) // 20               # its servo frame
    np.testing.assert_array_equal(cal.to_pulse_float(run.target).round(6), play.pulses_at(n))
    np.testing.assert_allclose(run.target, play.sample(t), atol=1e-15)
    # the pulse changes only at frame starts, and the last frame holds the last keyframe's pulses
    changes = np.flatnonzero(np.any(np.diff(run.target, axis=0) != 0, axis=1)) + 1
    assert np.all(n[changes] != n[changes - 1])
    np.testing.assert_array_equal(cal.to_pulse_float(run.target[-1]).round(6), play.frames()[-1])
    assert np.abs(np.diff(run.ctrl, axis=0)).max() <= G.max_speed * dt + 1e-12
    # at frame starts it is sample(t) within 1 µs (keyframe and interpolation rounding, 0.5 µs each);
    # in between it lags by up to a frame's worth of motion
    at_start = np.isclose(t * 1000 % 20, 0, atol=1e-6) | np.isclose(t * 1000 % 20, 20, atol=1e-6)
    held = np.abs(run.target - seq.sample(t, start=twin.standing)) * np.abs(cal.us_per_rad)   # µs
    assert at_start.sum() == len(t) // 20 and held[at_start].max() <= 1 + 1e-6
    assert held.max() > 10


def test_target_source_is_checked():
    with pytest.raises(ValueError, match="targets must be one of"):
        Twin(targets="sample")


def test_fall_and_blow_up_are_reported_not_hung():
    twin = Twin()
    q = np.array([np.cos(0.6), np.sin(0.6), 0.0, 0.0])  # tipped 69 degrees about x
    twin.data.qpos[3:7] = q
    run = twin.advance(1.0)
    assert run.fell and "fell at" in run.message and not run.blew_up
    twin.reset()
    twin.data.qvel[:] = 1e12
    run = twin.advance(0.2)
    assert run.blew_up and "blow-up" in run.message
    assert np.all(np.isfinite(twin.data.qpos))  # the twin reset itself and can go on
    assert not twin.hold(0.5).fell


def test_invalid_sequence_is_rejected_before_playing():
    twin = Twin()
    bad = KeyframeSequence([0.5, 1.0], np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="right_knee_joint"):
        twin.play(bad)


def test_twin_yaml_rejections_name_the_key(tmp_path):
    base = yaml.safe_load((config_dir() / TWIN_FILE).read_text())
    cases = [(("physics", "integrator"), "leapfrog", "'physics.integrator' is 'leapfrog'"),
             (("physics", "cone"), "round", "'physics.cone' is 'round'"),
             (("physics", "islands"), 0, "'physics.islands' must be true or false"),
             (("physics", "equality_solref"), [0.001, 1.0], "must be >= 2 timesteps"),
             (("servo", "kp"), -3.0, "'servo.kp' must be > 0"),
             (("standing", "alpha"), "lean", "'standing.alpha' must be a finite number"),
             (("physics", "equality_solimp"), [0.99, 0.999, float("nan"), 0.5, 2],
              "'physics.equality_solimp[2]' must be a finite number")]
    for (section, key), value, message in cases:
        data = yaml.safe_load(yaml.safe_dump(base))
        data[section][key] = value
        path = tmp_path / "twin.yaml"
        path.write_text(yaml.safe_dump(data))
        with pytest.raises(ConfigError) as e:
            load_twin_config(path)
        assert message in str(e.value) and str(path) in str(e.value)
