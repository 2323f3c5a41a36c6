"""The twin's hobby-servo model (issue 11 item 2): parameters, their plausible ranges, and what each does.

Every behaviour is measured on the real twin (MuJoCo) with the hip bolted to the world, as the horn
of a servo on the bench: speed limit, torque limit, gain and damping, deadband, latency.
"""
import math
import shutil

import numpy as np
import pytest
import yaml

from watschel_core.config import ConfigError, config_dir, load_geometry, load_servos
from watschel_sim.model import (
    FREE_JOINT,
    IDENTIFIED_FILE,
    SERVO_PARAMS,
    TWIN_FILE,
    load_servo,
    load_spec,
    load_twin_config,
    nominal_servo,
)
from watschel_sim.twin import Twin

G = load_geometry()
CAL = load_servos()
CFG = load_twin_config()
NOMINAL = nominal_servo(CFG, G)
STEPS_PER_FRAME = round(CAL.frame_period / CFG.timestep)


def _bench_twin(servo=None, targets="frames"):
    """The twin with the hip bolted 0.3 m above the floor: the legs hang free."""
    spec = load_spec()
    spec.delete(spec.joint(FREE_JOINT))
    spec.delete(spec.key("stand"))
    spec.body("base_link").pos = [0, 0, 0.3]
    return Twin(spec=spec, servo=servo or NOMINAL, targets=targets)


def _step(twin, joint=0, to=None, rest=0.3, seconds=1.0, q0=None):
    """Rest at q0 (default all 0), then command `joint` to `to` (default its lower limit): the Run of the step."""
    q0 = np.zeros(4) if q0 is None else np.asarray(q0, float)
    twin.reset(q0)
    twin.hold(rest)
    target = q0.copy()
    target[joint] = G.lower[joint] if to is None else to
    return twin.hold(seconds, q=target)


def test_nominal_servo_and_ranges_come_from_the_config():
    assert NOMINAL.speed == G.max_speed and NOMINAL.torque == G.max_torque
    assert (NOMINAL.kp, NOMINAL.kv, NOMINAL.deadband, NOMINAL.latency_frames) == (CFG.kp, CFG.kv, CFG.deadband,
                                                                                 CFG.latency_frames)
    r = CFG.servo_ranges
    assert set(r.bounds) == set(SERVO_PARAMS)
    assert r["speed"][0] <= math.radians(50) + 1e-12 and r["speed"][1] >= math.radians(600) - 1e-12
    for p in SERVO_PARAMS:
        low, high = r[p]
        assert low <= getattr(NOMINAL, p) <= high, p
    assert Twin().servo == load_servo()   # nominal, unless config/servo_identified.yaml replaces it
    twin = Twin(servo=NOMINAL)
    assert twin.max_step == pytest.approx(G.max_speed * CFG.timestep)
    m = twin.model
    for name in G.joint_names:   # the compiled model carries the servo's gain, damping and torque limit
        a = m.actuator(f"{name}_act").id
        assert m.actuator_gainprm[a, 0] == CFG.kp and m.actuator_biasprm[a, 1:3].tolist() == [-CFG.kp, -CFG.kv]
        assert m.actuator_forcerange[a].tolist() == [-G.max_torque, G.max_torque]


def test_servo_parameters_are_checked_and_named():
    for bad, word in (({"speed": 0.0}, "servo speed"), ({"torque": -1.0}, "servo torque"),
                      ({"kv": float("nan")}, "servo kv"), ({"deadband": -1}, "servo deadband"),
                      ({"latency_frames": 1.5}, "latency_frames (frames) must be an integer"),
                      ({"kp": True}, "servo kp")):
        with pytest.raises(ValueError, match=word.replace("(", r"\(").replace(")", r"\)")):
            NOMINAL.replace(**bad)
    with pytest.raises(ValueError, match="unknown servo parameter"):
        NOMINAL.replace(backlash=0.01)
    with pytest.raises(TypeError, match="ServoModel"):
        Twin().servo = {"speed": 1.0}


def test_pick_checks_options_against_the_plausible_range():
    r = CFG.servo_ranges
    names = {"speed": "--servo-speed", "latency_frames": "--latency-frames"}
    fast = r.pick(NOMINAL, names, speed=math.radians(600), latency_frames=2)
    assert fast.speed == pytest.approx(math.radians(600)) and fast.latency_frames == 2 and fast.kp == NOMINAL.kp
    assert "--servo-speed 600" in fast.source and "--latency-frames 2" in fast.source
    assert r.pick(NOMINAL, names, speed=None) is NOMINAL
    with pytest.raises(ValueError, match=r"--servo-speed must be in .*\[50, 600\] deg/s.*got .*\(700 deg/s\)"):
        r.pick(NOMINAL, names, speed=math.radians(700))
    with pytest.raises(ValueError, match=r"--latency-frames must be in \[0, 2\] frames"):
        r.pick(NOMINAL, names, latency_frames=3)
    with pytest.raises(ValueError, match="--latency-frames must be an integer"):
        r.pick(NOMINAL, names, latency_frames=1.5)


def test_scaled_servo_and_max_step_change_the_speed():
    """walk.perturbed_twin scales twin.max_step; twin.servo = twin.servo.scaled(speed=f) is the same."""
    twin = Twin(servo=NOMINAL)
    twin.max_step *= 0.9
    assert twin.servo.speed == pytest.approx(0.9 * G.max_speed) and twin.servo.kp == NOMINAL.kp
    other = Twin(servo=NOMINAL.scaled(speed=0.9, torque=1.1))
    assert other.servo.speed == pytest.approx(twin.servo.speed)
    assert other.model.actuator_forcerange[0, 1] == pytest.approx(1.1 * G.max_torque)
    assert "speed x0.9" in other.servo.source
    with pytest.raises(ValueError, match="speed factor"):
        NOMINAL.scaled(speed=0)


@pytest.mark.parametrize("deg_s", [50, 200, 600])
def test_the_joint_moves_at_the_servo_speed(deg_s):
    """Over the whole plausible range the horn's speed in a 45 degree step is the model's speed limit."""
    v = math.radians(deg_s)
    run = _step(_bench_twin(NOMINAL.replace(speed=v)), seconds=0.3 + 0.785 / v)
    w = np.abs(run.joint_vel[:, 0])
    assert w.max() <= v * 1.03 and w.max() >= v * 0.97
    assert np.abs(np.diff(run.ctrl[:, 0])).max() <= v * CFG.timestep + 1e-12
    assert run.joints[-1, 0] == pytest.approx(G.lower[0], abs=0.01)
    assert run.servo.speed == v


def test_latency_delays_the_response_by_whole_frames():
    base = _step(_bench_twin(), seconds=0.6)
    for frames in (1, 2):
        late = _step(_bench_twin(NOMINAL.replace(latency_frames=frames)), seconds=0.6)
        k = frames * STEPS_PER_FRAME
        np.testing.assert_array_equal(late.target, base.target)      # the same pulses are sent ...
        np.testing.assert_array_equal(late.ctrl[k:], base.ctrl[:-k])  # ... and act `frames` frames later
        assert np.all(late.ctrl[:k] == late.ctrl[0])
        np.testing.assert_allclose(late.joints[k:, 0], base.joints[:-k, 0], atol=1e-4)


def test_deadband_ignores_pulse_changes_smaller_than_it():
    mid = (CAL.pulse_min + CAL.pulse_max) // 2   # mid-range pulses of config/servos.yaml
    q0 = CAL.to_angle(mid.astype(float))
    moved = {}
    for db in (0, 5):
        for dp in (3, 6):
            twin = _bench_twin(NOMINAL.replace(deadband=db))
            to = CAL.to_angle(mid + np.array([dp, 0, 0, 0]))[0]
            run = _step(twin, to=to, q0=q0, seconds=0.3)
            assert np.array_equal(twin.pulses_of_pose(run.target[-1]), mid + np.array([dp, 0, 0, 0]))
            moved[db, dp] = (run.ctrl[-1, 0] - q0[0]) * CAL.us_per_rad[0]   # µs the set point moved
    assert moved[0, 3] == pytest.approx(3) and moved[0, 6] == pytest.approx(6)
    assert moved[5, 3] == 0 and moved[5, 6] == pytest.approx(6)


def test_the_torque_limit_binds_when_lifting_too_much():
    """A servo too weak for the hanging leg (1 mN m) cannot hold it; the gain acts as set."""
    q = np.array([G.lower[0] / 2, G.upper[1], 0.0, 0.0])   # right foot 16 mm behind its hip end: gravity pulls it down
    strong = _bench_twin()
    strong.reset(q)
    held = strong.hold(1.0)
    weak = _bench_twin(NOMINAL.replace(torque=0.001))
    weak.reset(q)
    sagged = weak.hold(1.0)
    assert np.abs(held.joints[-1] - q).max() < 0.01
    assert np.abs(sagged.torque).max() <= 0.001 + 1e-12 and np.abs(sagged.joints[-1] - q).max() > 0.1
    stiff = _bench_twin(NOMINAL.replace(kp=10.0))
    stiff.reset(q)
    err = np.abs(stiff.hold(1.0).joints[-1] - q).max()
    assert err < np.abs(held.joints[-1] - q).max()   # a higher gain holds the leg closer to its set point


def _config_copy(tmp_path, monkeypatch):
    folder = tmp_path / "config"
    shutil.copytree(config_dir(), folder)
    monkeypatch.setenv("WATSCHEL_CONFIG_DIR", str(folder))
    return folder


def test_an_identified_servo_file_replaces_the_nominal_values(tmp_path, monkeypatch):
    folder = _config_copy(tmp_path, monkeypatch)
    (folder / IDENTIFIED_FILE).write_text(yaml.safe_dump({"servo": {"speed": 3.5, "kv": 0.03, "latency_frames": 1}}))
    servo = load_servo()
    assert (servo.speed, servo.kv, servo.latency_frames) == (3.5, 0.03, 1)
    assert (servo.torque, servo.kp, servo.deadband) == (NOMINAL.torque, NOMINAL.kp, NOMINAL.deadband)
    assert "identified" in servo.source and Twin().servo == servo
    for bad, word in (({"speed": 20.0}, "'servo.speed' = 20 is outside the plausible range"),
                      ({"latency_frames": 0.5}, "'servo.latency_frames' must be an integer"),
                      ({"backlash": 0.1}, "unknown key(s) ['backlash']")):
        (folder / IDENTIFIED_FILE).write_text(yaml.safe_dump({"servo": bad}))
        with pytest.raises(ConfigError) as e:
            Twin()
        assert word in str(e.value) and IDENTIFIED_FILE in str(e.value)


def test_twin_yaml_servo_rejections_name_the_key(tmp_path):
    base = yaml.safe_load((config_dir() / TWIN_FILE).read_text())
    cases = [(("kv",), -0.1, "'servo.kv' must be > 0"),
             (("deadband",), -2, "'servo.deadband' must be >= 0"),
             (("latency_frames",), 1.0, "'servo.latency_frames' must be an integer"),
             (("kp",), 20.0, "'servo.kp' = 20 is outside its plausible range 'servo.ranges.kp'"),
             (("ranges", "speed"), [1.0], "'servo.ranges.speed' must be [low, high]"),
             (("ranges", "kv"), [0.1, 0.01], "'servo.ranges.kv': low (0.1) must be <= high (0.01)"),
             (("ranges", "deadband"), [-1, 5], "'servo.ranges.deadband[0]' must be >= 0")]
    for keys, value, message in cases:
        data = yaml.safe_load(yaml.safe_dump(base))
        node = data["servo"]
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
        path = tmp_path / "twin.yaml"
        path.write_text(yaml.safe_dump(data))
        with pytest.raises(ConfigError) as e:
            load_twin_config(path)
        assert message in str(e.value) and str(path) in str(e.value), str(e.value)


def test_the_run_and_the_report_record_the_servo():
    servo = NOMINAL.replace(speed=math.radians(200), latency_frames=1, source="test")
    run = Twin(servo=servo).hold(0.1)
    assert run.servo == servo and run.target_source == "frames"
    d = run.servo.as_dict()
    assert d["speed_deg_s"] == pytest.approx(200) and d["latency_frames"] == 1 and d["source"] == "test"
    assert set(d) == {"speed_rad_s", "speed_deg_s", "torque_n_m", "kp_n_m_per_rad", "kv_n_m_s_per_rad",
                      "deadband_us", "latency_frames", "source"}
