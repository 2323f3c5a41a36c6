"""Servo identification (issue 11 item 3): hidden servo parameters recovered from twin-generated step
responses with measurement noise; bad CSVs named by line and column; the writer and the twin reading it."""
import json
import math
import shutil
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from conftest import ROOT
from watschel_core.config import ConfigError, config_dir, load_servos
from watschel_core.frames import FramePlayback
from watschel_sim.identify import (
    HornRig,
    Identification,
    StepResponse,
    identify,
    read_step_response,
    staircase,
    write_identified,
    write_step_response,
)
from watschel_sim.model import FREE_JOINT, IDENTIFIED_FILE, hinge_map, load_servo, load_spec, load_twin_config, nominal_servo
from watschel_sim.twin import Twin

CAL = load_servos()
CFG = load_twin_config()
NOMINAL = nominal_servo()
FPS = 240.0                         # a phone's slow-motion video
NOISE = math.radians(0.15)          # tracker noise on the horn angle
HIDDEN = NOMINAL.replace(speed=math.radians(220), kp=5.0, kv=0.03, deadband=5, latency_frames=1)


def _video_times(duration, rng):
    return np.arange(0.0, duration - 1.0 / FPS, 1.0 / FPS) + rng.uniform(0, 1.0 / FPS)


def _hip_inertia(twin) -> float:
    """The inertia the right hip's servo moves (its leg, mimic joints included), less the servo's own armature."""
    m, d = twin.model, twin.data
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    hip = m.joint("right_hip_joint").id
    u = np.zeros(m.nv)
    u[m.jnt_dofadr[hip]] = 1.0
    names, adr, mimic = hinge_map(m)
    joint_at = {int(a): m.joint(n).id for n, a in zip(names, adr)}   # qpos address -> joint
    for a1, a2, _, c1 in mimic:   # the joints that follow the hip: joint1 = c0 + c1 hip
        if a2 == m.jnt_qposadr[hip]:
            u[m.jnt_dofadr[joint_at[int(a1)]]] = c1
    return float(u @ full @ u) - CFG.servo_armature


def _twin_step_response(servo, rng, tmp_path):
    """The twin's right hip (hip bolted, no gravity: a horizontal horn) plays the staircase through the
    firmware's frames; a 240 fps "video" with its own zero and sign and tracker noise, as a CSV."""
    spec = load_spec()
    spec.delete(spec.joint(FREE_JOINT))
    spec.delete(spec.key("stand"))
    spec.body("base_link").pos = [0, 0, 0.3]
    twin = Twin(spec=spec, servo=servo)
    twin.model.opt.gravity[:] = 0
    seq = staircase(0, CAL)
    twin.reset(seq.positions[0])
    run = twin.play(seq, reset=False, stop_on_fall=False)
    assert run.duration == pytest.approx(seq.duration)
    t = _video_times(run.duration, rng)
    q = np.interp(t, np.concatenate([[0.0], run.time]), np.concatenate([run.joints[:1, 0], run.joints[:, 0]]))
    pulses = FramePlayback.from_sequence(seq, CAL).sample_pulses(t)[:, 0]
    horn = np.radians(40.0) - q + rng.normal(0, NOISE, len(t))      # printed scale: another zero, other sign
    path = write_step_response(tmp_path / "step.csv", StepResponse(t, pulses, horn))
    return path, _hip_inertia(twin)


def test_recovers_hidden_parameters_from_the_twin(tmp_path):
    path, inertia = _twin_step_response(HIDDEN, np.random.default_rng(2), tmp_path)
    assert 1e-5 < inertia < 2e-4
    res = identify(read_step_response(path), CFG, load_inertia=inertia)
    s = res.servo
    assert set(res.identified) == {"speed", "kp", "kv", "latency_frames", "deadband"}
    assert s.speed == pytest.approx(HIDDEN.speed, rel=0.03)           # the ramp: well determined
    assert s.latency_frames == HIDDEN.latency_frames                  # 20 ms, at 4 ms per video frame
    assert res.deadband_interval[0] < HIDDEN.deadband <= res.deadband_interval[1]   # (4, 6] for 2/4/6/8/12 µs steps
    assert abs(s.deadband - HIDDEN.deadband) <= 1
    # The settling takes 30-40 ms, 8 video frames: gain and damping are determined loosely, and the leg
    # is not one rigid inertia as the rig assumes (over noise seeds 2-7: kv -8..+18 %, kp +12..+41 %).
    assert s.kv == pytest.approx(HIDDEN.kv, rel=0.25)
    assert s.kp == pytest.approx(HIDDEN.kp, rel=0.5)
    assert s.torque == NOMINAL.torque and "torque not identifiable" in res.notes[0]
    assert res.slope == pytest.approx(-1 / CAL.us_per_rad[0], rel=0.01)   # the horn's own scale and sign
    assert math.degrees(res.rms) == pytest.approx(0.15, rel=0.1)       # the residual is the tracker noise
    assert res.costs[1] < min(res.costs[0], res.costs[2])


@pytest.mark.parametrize("deg_s", [50, 600])
def test_recovers_the_speed_over_its_plausible_range(deg_s):
    rng = np.random.default_rng(deg_s)
    seq = staircase(0, CAL, small=())
    t = _video_times(seq.duration, rng)
    p = FramePlayback.from_sequence(seq, CAL).sample_pulses(t)[:, 0]
    hidden = NOMINAL.replace(speed=math.radians(deg_s), latency_frames=2)
    angle = HornRig(CFG).simulate(hidden, t, p, 0.3, math.radians(1) / 12) + rng.normal(0, NOISE, len(t))
    res = identify(StepResponse(t, p, angle, "rig"), CFG, deadband=0)
    assert res.servo.speed == pytest.approx(hidden.speed, rel=0.03) and res.servo.latency_frames == 2
    assert "deadband" not in res.identified and res.servo.deadband == 0


def test_without_small_steps_the_deadband_is_not_identified():
    rng = np.random.default_rng(5)
    seq = staircase(1, CAL, small=(20,))
    t = _video_times(seq.duration, rng)
    p = FramePlayback.from_sequence(seq, CAL).sample_pulses(t)[:, 1]
    angle = HornRig(CFG).simulate(NOMINAL.replace(deadband=4), t, p, 0.0, math.radians(1) / 12) \
        + rng.normal(0, NOISE, len(t))
    res = identify(StepResponse(t, p, angle, "rig"), CFG, latency_frames=0)
    assert "deadband" not in res.identified and res.servo.deadband == NOMINAL.deadband
    assert any("deadband not identified" in n for n in res.notes)


def _csv(tmp_path, text, name="bad.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_bad_csv_rows_are_named_by_line_and_column(tmp_path):
    good = "".join(f"{k * 0.01:.2f},{1350 if k < 10 else 1400},{k * 0.1:.1f}\n" for k in range(30))
    head = "time_s,pulse_us,angle_deg\n"
    assert len(read_step_response(_csv(tmp_path, head + good, "ok.csv")).time) == 30
    rows = good.splitlines()
    cases = [("time_s,pulse,angle_deg\n" + good, "line 1: the header must name 'time_s', 'pulse_us' and one of"),
             (head + "\n".join(rows[:4] + ["0.04,1350,abc"] + rows[5:]), "line 6, column 'angle_deg': 'abc' is not a number"),
             (head + "\n".join(rows[:2] + ["0.02,1350.5,0.2"] + rows[3:]), "line 4, column 'pulse_us': '1350.5' is not a positive whole"),
             (head + "\n".join(rows[:7] + ["0.05,1350,0.7"] + rows[8:]), "line 9, column 'time_s': 0.05 s does not follow 0.06 s"),
             (head + "\n".join(rows[:3] + ["0.03,1350"] + rows[4:]), "line 5: 2 columns, the header has 3"),
             (head + "\n".join(rows[:3] + ["nan,1350,0.3"] + rows[4:]), "line 5, column 'time_s': 'nan' is not a finite number"),
             (head + "\n".join(rows[:5]), "5 data rows; a step response needs at least 20"),
             (head + "".join(f"{k * 0.01:.2f},1350,0\n" for k in range(30)), "column 'pulse_us' never changes")]
    for text, message in cases:
        with pytest.raises(ValueError) as e:
            read_step_response(_csv(tmp_path, text))
        assert message in str(e.value) and "bad.csv" in str(e.value), str(e.value)


def _result(**servo):
    return Identification(NOMINAL.replace(**servo), tuple(servo), 0.0, 1e-3, 0.002, (4, 6))


def test_the_written_file_is_what_the_twin_loads(tmp_path, monkeypatch):
    folder = tmp_path / "config"
    shutil.copytree(config_dir(), folder)
    (folder / IDENTIFIED_FILE).unlink(missing_ok=True)
    monkeypatch.setenv("WATSCHEL_CONFIG_DIR", str(folder))
    path = write_identified(_result(speed=3.9, kp=4.5, kv=0.03, latency_frames=1, deadband=5.0))
    assert path == folder / IDENTIFIED_FILE and path.read_text().startswith("# Servo parameters identified")
    servo = Twin().servo
    assert (servo.speed, servo.kp, servo.kv, servo.latency_frames, servo.deadband) == (3.9, 4.5, 0.03, 1, 5.0)
    assert servo.torque == NOMINAL.torque and servo == load_servo()
    before = path.read_text()
    with pytest.raises(ConfigError, match=r"'servo.speed' = 20 is outside the plausible range"):
        write_identified(_result(speed=20.0))
    assert path.read_text() == before and sorted(p.name for p in folder.glob(".servo_identified*")) == []


def test_cli_fits_writes_and_rejects_in_one_line(tmp_path):
    rng = np.random.default_rng(9)
    seq = staircase(0, CAL, small=())
    t = _video_times(seq.duration, rng)
    p = FramePlayback.from_sequence(seq, CAL).sample_pulses(t)[:, 0]
    angle = HornRig(CFG).simulate(NOMINAL.replace(speed=2.0), t, p, 0.1, math.radians(1) / 13) \
        + rng.normal(0, NOISE, len(t))
    csv_path = write_step_response(tmp_path / "step.csv", StepResponse(t, p, angle), unit="angle_rad")
    out = tmp_path / "servo.yaml"
    cli = [sys.executable, "-m", "watschel_sim.identify"]
    r = subprocess.run(cli + [str(csv_path), "--latency-frames", "0", "--deadband", "0", "--out", str(out), "--json"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["servo"]["speed_rad_s"] == pytest.approx(2.0, rel=0.03) and s["written"] == str(out)
    assert set(s["identified"]) == {"speed", "kp", "kv"}
    assert load_servo(identified=out).speed == pytest.approx(s["servo"]["speed_rad_s"])
    bad = _csv(tmp_path, "time_s,pulse_us,angle_deg\n0,1350,x\n")
    for args, message in (([str(bad)], "line 2, column 'angle_deg': 'x' is not a number"),
                          ([str(tmp_path / "none.csv")], "none.csv: cannot read"),
                          ([str(csv_path), "--latency-frames", "5"], "--latency-frames must be in [0, 2] frames"),
                          ([str(csv_path), "--load-inertia", "-1"], "--load-inertia must be >= 0")):
        r = subprocess.run(cli + args + ["--dry-run"], capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert r.returncode == 2 and message in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
