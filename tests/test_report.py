"""The honest walk report (issue 11 items 2 and 6): the servo options of `watschel-sim walk`, the servo
parameters in summary.json, keyframe reach, foot clearance, single support and the paper-window distance,
measured on the real twin; and `watschel-sim identify` as a subcommand."""
import json
import math
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest

from conftest import ROOT
from watschel_core.config import load_servos
from watschel_core.frames import FramePlayback
from watschel_core.names import LEG_NAMES
from watschel_sim.identify import HornRig, StepResponse, staircase, write_step_response
from watschel_sim.model import load_servo, load_twin_config
from watschel_sim.report import summary
from watschel_sim.twin import Twin, sole_geom
from watschel_sim.walk import PAPER_WINDOW_S, headline, walk

CLI = [sys.executable, "-m", "watschel_sim.cli"]
SERVO = load_servo()


def _walk(deg_s, profile="real", duration=5.0, **kw):
    return walk("paper", profile, foot="tpu_mat", duration=duration, compare=False,
                servo=SERVO.replace(speed=math.radians(deg_s)), **kw)


@pytest.fixture(scope="module")
def fast():
    return _walk(400)


def _lowest_vertex(model, data, geom):
    mid = model.geom_dataid[geom]
    v = model.mesh_vert[model.mesh_vertadr[mid]:model.mesh_vertadr[mid] + model.mesh_vertnum[mid]]
    return float((v @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom])[:, 2].min())


def test_clearance_is_the_lowest_sole_vertex_above_the_floor(fast):
    """The geomdist sensors behind Run.clearance equal the lowest vertex of each sole mesh over the floor
    (the twin's state after each chunk of a walk), and the lifted foot rises clear while the other stands."""
    twin = Twin("tpu_mat", servo=fast.run.servo)
    twin.start(fast.gait.joint_sequence("real", cycles=2))
    geoms = [twin.model.geom(sole_geom(side)).id for side in LEG_NAMES]
    for _ in range(60):
        run = twin.advance(0.037)
        assert run.clearance.shape == (len(run.time), 2)
        for j, g in enumerate(geoms):
            low = _lowest_vertex(twin.model, twin.data, g)
            assert twin.sensor(f"{LEG_NAMES[j]}_sole_clearance")[0] == pytest.approx(low, abs=1e-9)
    run = fast.run
    # standing, both soles sink into the soft floor a little; walking, each is lifted at some time
    assert np.all(run.clearance[10] < 0) and np.all(run.clearance.max(axis=0) > 0)
    # a foot whose lowest point is 0.1 mm above the floor does not touch it (touch sensors vs geometry)
    up = run.clearance > 0.0001
    assert up.any() and not np.any(run.contacts[up])


def test_reach_and_clearance_per_segment_and_step(fast):
    m = fast.metrics
    reach, lift = m["keyframe_reach"], m["foot_clearance_m"]
    assert len(reach["segments"]) >= 15 and reach["min"] == min(s["reach"] for s in reach["segments"])
    # one segment by hand: the recorded joints at its end against its commanded keyframes
    s = reach["segments"][3]
    k = s["segment"]
    a, b = fast.key_angles[k - 1], fast.key_angles[k]
    q = fast.run.joints[int(np.searchsorted(fast.run.time, s["t_end_s"] - 1e-9))]
    assert s["reach"] == pytest.approx((q - a) @ (b - a) / ((b - a) @ (b - a)))
    assert s["commanded_rad"] == pytest.approx(np.linalg.norm(b - a))
    cycles = m["cycles_played"]
    # a step per commanded lean (the start's and two per cycle), the foot not leaned over swinging
    assert len(lift["steps"]) >= 2 * cycles and [x["foot"] for x in lift["steps"][:2]] == list(LEG_NAMES[::-1])
    assert lift["min_m"] == min(x["max_m"] for x in lift["steps"])
    t0, t1 = lift["steps"][0]["t0_s"], lift["steps"][0]["t1_s"]
    inside = (fast.run.time >= t0 - 1e-9) & (fast.run.time <= t1 + 1e-9)
    assert lift["steps"][0]["max_m"] == pytest.approx(fast.run.clearance[inside, LEG_NAMES.index("left")].max())
    ss = m["single_support_fraction"]
    c = fast.run.contacts
    assert ss == pytest.approx(np.mean(c[:, 0] ^ c[:, 1])) and 0 < ss < 1
    assert ss + m["double_support_fraction"] <= 1.0


def test_a_faster_servo_reaches_more_of_each_move():
    """The same keyframes and timing at 50 and at 400 deg/s: the slow servo falls short of its moves."""
    slow, fast = _walk(50, duration=3.0), _walk(400, duration=3.0)
    assert slow.metrics["keyframe_reach"]["min"] < fast.metrics["keyframe_reach"]["min"]
    assert slow.metrics["servo"]["speed_deg_s"] == pytest.approx(50)
    assert fast.metrics["servo"]["speed_deg_s"] == pytest.approx(400)


def test_distance_over_the_papers_window():
    short = _walk(400, duration=5.0).metrics["distance_window"]
    assert short["distance_m"] is None and "shorter than the window's end 13.5 s" in short["reason"]
    long = _walk(400, duration=14.0)
    w = long.metrics["distance_window"]
    assert w["window_s"] == list(PAPER_WINDOW_S) and w["reason"] is None
    run = long.run
    i0, i1 = np.searchsorted(run.time, [8.5 - 1e-9, 13.5 - 1e-9])
    assert w["distance_m"] == pytest.approx(run.gcom[i1, 0] - run.gcom[i0, 0], abs=2e-4)
    assert long.metrics["distance_from_standing_m"] == long.metrics["distance_m"]


def test_headline_prints_reach_clearance_and_single_support(fast):
    text = headline(summary(fast))
    m = fast.metrics
    assert f"keyframe reach min {m['keyframe_reach']['min'] * 100:.0f} %" in text
    assert f"foot clearance min {m['foot_clearance_m']['min_m'] * 1000:.2f} mm" in text
    assert f"single support {m['single_support_fraction'] * 100:.0f} %" in text


def test_walk_cli_servo_options_and_report(tmp_path):
    out = tmp_path / "rep"
    p = subprocess.run(CLI + ["walk", "--profile", "real", "--servo-speed", "300", "--latency-frames", "1",
                              "--duration", "3", "--no-video", "--out", str(out), "--json"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    servo = s["servo"]
    assert servo["speed_deg_s"] == pytest.approx(300) and servo["latency_frames"] == 1
    assert servo["target_source"] == "frames"
    for key in ("torque_n_m", "kp_n_m_per_rad", "kv_n_m_s_per_rad", "deadband_us"):
        assert servo[key] == pytest.approx(getattr(SERVO, {"torque_n_m": "torque", "kp_n_m_per_rad": "kp",
                                                           "kv_n_m_s_per_rad": "kv", "deadband_us": "deadband"}[key]))
    assert s["keyframe_reach"]["min"] is not None and s["foot_clearance_m"]["min_m"] is not None
    assert s["distance_window"]["distance_m"] is None
    assert json.loads((out / "summary.json").read_text())["servo"] == servo
    img = imageio.imread(out / "fig_reach_clearance.png")
    assert img.shape[0] > 400 and img.std() > 10
    p = subprocess.run(CLI + ["walk", "--duration", "1", "--no-video", "--no-plots", "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0 and "keyframe reach min" in p.stdout and "single support" in p.stdout, p.stderr


@pytest.mark.parametrize("args, message", [
    (["--servo-speed", "700"], "--servo-speed must be in [0.872665, 10.472] rad/s ([50, 600] deg/s)"),
    (["--servo-speed", "10"], "--servo-speed must be in"),
    (["--servo-speed", "nan"], "argument --servo-speed: must be a finite number > 0 deg/s, got nan"),
    (["--latency-frames", "3"], "--latency-frames must be in [0, 2] frames"),
    (["--latency-frames", "1.5"], "argument --latency-frames: must be an integer >= 0, got '1.5'"),
])
def test_walk_cli_refuses_servo_values_outside_their_range(tmp_path, args, message):
    p = subprocess.run(CLI + ["walk", "--no-video", "--out", str(tmp_path / "x")] + args, capture_output=True,
                       text=True, cwd=ROOT, timeout=60)
    lines = p.stderr.splitlines()
    assert p.returncode == 2 and len(lines) == 1 and message in lines[0], p.stderr
    assert lines[0].startswith("watschel-sim walk: error: ")


def test_identify_subcommand_fits_and_refuses_in_one_line(tmp_path):
    cal, cfg = load_servos(), load_twin_config()
    rng = np.random.default_rng(3)
    seq = staircase(0, cal, small=())
    t = np.arange(0.0, seq.duration - 1 / 240, 1 / 240)
    pulses = FramePlayback.from_sequence(seq, cal).sample_pulses(t)[:, 0]
    angle = HornRig(cfg).simulate(SERVO.replace(speed=3.0), t, pulses, 0.1, math.radians(1) / 13) \
        + rng.normal(0, math.radians(0.15), len(t))
    csv_path = write_step_response(tmp_path / "step.csv", StepResponse(t, pulses, angle), unit="angle_rad")
    p = subprocess.run(CLI + ["identify", str(csv_path), "--latency-frames", "0", "--deadband", "0", "--dry-run",
                              "--json"], capture_output=True, text=True, cwd=ROOT, timeout=180)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["servo"]["speed_rad_s"] == pytest.approx(3.0, rel=0.05) and s["written"] is None
    for args, message in (([str(tmp_path / "none.csv")], "none.csv: cannot read"),
                          (["--latency-frames", "abc", str(csv_path)], "argument --latency-frames"),
                          ([str(csv_path), "--latency-frames", "5"], "--latency-frames must be in [0, 2] frames"),
                          ([], "the following arguments are required: csv")):
        p = subprocess.run(CLI + ["identify"] + args + ["--dry-run"], capture_output=True, text=True, cwd=ROOT,
                           timeout=120)
        lines = p.stderr.splitlines()
        assert p.returncode == 2 and len(lines) == 1 and message in lines[0], (args, p.stderr)
        assert lines[0].startswith("watschel-sim identify: error: ")


def test_sweep_speed_writes_the_rows_walk_measures(tmp_path):
    out = tmp_path / "sweep"
    p = subprocess.run(CLI + ["sweep-speed", "--gait", "paper", "--profiles", "real,sim", "--speeds", "50,400", "--duration", "1.5",
                              "--workers", "2", "--out", str(out), "--json", "--quiet"],
                       capture_output=True, text=True, cwd=ROOT, timeout=180)
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout)["rows"]
    assert [(r["profile"], r["servo_speed_deg_s"]) for r in rows] == [("real", 50), ("real", 400), ("sim", 50),
                                                                       ("sim", 400)]
    m = _walk(400, profile="real", duration=1.5).metrics
    r = rows[1]
    assert r["distance_m"] == m["distance_m"] and r["keyframe_reach_min"] == m["keyframe_reach"]["min"]
    assert r["foot_clearance_min_m"] == m["foot_clearance_m"]["min_m"] and r["foot"] == "tpu_mat"
    lines = (out / "sweep_speed.csv").read_text().splitlines()
    assert lines[0].startswith("profile,foot,servo_speed_deg_s,distance_m") and len(lines) == 5
    assert float(lines[2].split(",")[3]) == pytest.approx(m["distance_m"])
    img = imageio.imread(out / "fig_distance_vs_servo_speed.png")
    assert img.shape[0] > 300 and img.std() > 10


@pytest.mark.parametrize("args, message", [
    (["--speeds", "50,700"], "--speeds must be in [0.872665, 10.472] rad/s ([50, 600] deg/s)"),
    (["--speeds", "50,,100"], "argument --speeds: must be a comma-separated list of numbers"),
    (["--speeds", "abc"], "argument --speeds: must be a number > 0 deg/s, got 'abc'"),
    (["--profiles", "sim,fast"], "argument --profiles: " + str(ROOT / "config/gaits/paper.yaml")
     + ": no timing profile 'fast'"),
    (["--profiles", "sim,"], "argument --profiles: an empty profile name"),
])
def test_sweep_speed_refuses_in_one_line(tmp_path, args, message):
    p = subprocess.run(CLI + ["sweep-speed", "--gait", "paper", "--quiet", "--out", str(tmp_path / "x")] + args,
                       capture_output=True,
                       text=True, cwd=ROOT, timeout=60)
    lines = p.stderr.splitlines()
    assert p.returncode == 2 and len(lines) == 1 and message in lines[0], p.stderr
    assert not (tmp_path / "x" / "sweep_speed.csv").exists()
