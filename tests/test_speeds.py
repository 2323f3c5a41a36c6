"""Tuning that cannot exploit the model (issue 11 item 5): the steps, the constraints, the robustness set of
config/robustness.yaml, the constrained search of `watschel-sim tune --servo-speed S`, the profile that
`watschel-sim walk --servo-speed S` picks, `watschel-sim robustness`, and their rejections. Real twins."""
import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from ruamel.yaml import YAML

from conftest import ROOT
from watschel_core.config import ConfigError, load_servos
from watschel_keyframes.gait import load_gait
from watschel_sim.episodes import (
    EpisodeTask,
    load_robustness,
    pick_profile,
    run_episode,
    speed_of_profile,
    speed_profile,
)
from watschel_sim.tune import (
    Score,
    SearchSpace,
    TuneSettings,
    reach_seeds,
    tune,
    tuned_keys,
    write_profile,
    write_tuned_gait,
)
from watschel_sim.walk import Perturbation, lean_steps, perturbed_twin, sweep_servo, walk

CLI = [sys.executable, "-m", "watschel_sim.cli"]
PAPER = ROOT / "config" / "gaits" / "paper.yaml"
ROB = load_robustness()


def _gait_without_speed_profiles(path, keep=()):
    """paper.yaml with every speed_<S> profile removed except `keep` ({name: durations} added)."""
    yaml = YAML()
    d = yaml.load(PAPER.read_text())
    for p in [p for p in d["profiles"] if speed_of_profile(p) is not None]:
        del d["profiles"][p]
    for name, durations in dict(keep).items():
        d["profiles"][name] = {"durations": dict(durations)}
    with open(path, "w") as f:
        yaml.dump(d, f)
    return path


def _travel_profile(gait, deg_s, margin):
    """Every tuned segment `margin` x its largest joint travel / speed (the tuner's reach seed)."""
    st = TuneSettings(gait=str(gait.source), servo_speed=deg_s).validate()
    space = SearchSpace.of(gait, st)
    c = reach_seeds(space, math.radians(deg_s), (margin,))[0]
    return space.durations(c)


# ---------------------------------------------------------------------- steps and the robustness set
def test_a_step_is_one_commanded_lean_with_the_other_foot_swinging():
    g = load_gait(PAPER)
    names = g.order(3, end=True)
    times = g.times("real", names=names)
    steps = lean_steps(g, names, times)
    # start: one right lean (lean_right_first, slide_back_first); each cycle a left and a right lean
    assert len(steps) == 1 + 2 * 3
    assert [s["lean"] for s in steps] == ["right", "left", "right", "left", "right", "left", "right"]
    assert [s["foot"] for s in steps] == ["left", "right"] * 3 + ["left"]   # the foot not leaned over
    assert steps[0]["keyframes"] == ["lean_right_first", "slide_back_first"]
    assert steps[0]["t0_s"] == pytest.approx(0.3) and steps[0]["t1_s"] == pytest.approx(0.7)   # stand_up 0.3 s
    for a, b in zip(steps[:-1], steps[1:]):
        assert b["t0_s"] == pytest.approx(a["t1_s"])    # alternate without a gap
    assert steps[-1]["t1_s"] == pytest.approx(times[-2])  # stand_down (alpha 0) ends the last step
    late = lean_steps(g, names, times, delay=0.04)
    assert all(x["t0_s"] == pytest.approx(s["t0_s"] + 0.04) for s, x in zip(steps, late))


def test_robustness_set_of_the_config():
    one = ROB.twins()
    assert ROB.mode == "one_at_a_time" and one[0] == Perturbation()
    assert [p.label for p in one[1:]] == ["friction x0.7", "friction x1.3", "mass x0.9", "mass x1.1",
                                          "servo_speed x0.8", "servo_speed x1.2", "latency 1 frames",
                                          "latency 2 frames"]
    corners = ROB.twins("corners")
    assert len(corners) == 1 + 16 and len(set(corners)) == 17
    assert Perturbation(friction=0.7, mass=1.1, servo_speed=0.8, latency_frames=2) in corners
    assert ROB.constraints.min_segment_s == pytest.approx(2 * load_servos().frame_period)
    twin = perturbed_twin(perturbation=Perturbation(latency_frames=2, servo_speed=0.8), servo=sweep_servo(200))
    assert twin.servo.latency_frames == 2 and math.degrees(twin.servo.speed) == pytest.approx(160)
    for bad in ({"latency_frames": -1}, {"latency_frames": 1.5}, {"latency_frames": float("nan")}):
        with pytest.raises(ValueError, match="latency_frames"):
            Perturbation(**bad)


def test_robustness_config_rejections(tmp_path):
    text = (ROOT / "config" / "robustness.yaml").read_text()
    for old, new, word in (("latency_frames: [0, 1, 2]", "latency_frames: [0, 5]", "levels.latency_frames"),
                           ("friction: [0.7, 1.3]", "friction: [0.7, -1]", "levels.friction"),
                           ("twins: one_at_a_time", "twins: all", "'twins'"),
                           ("reach_min: 0.8 ", "reach_min: 1.5 ", "reach_min"),
                           ("min_segment_frames: 2 ", "min_segment_frames: 0 ", "min_segment_frames")):
        assert old in text, old
        p = tmp_path / "robustness.yaml"
        p.write_text(text.replace(old, new))
        with pytest.raises(ConfigError, match=word):
            load_robustness(p)


# ---------------------------------------------------------------------- the constraints on known cases
@pytest.fixture(scope="module")
def known():
    """Three profiles at 50 deg/s (3 s, nominal twin): the old `sim` (25-116 ms segments), a slow one (every
    segment 1.7 x its travel at the speed), and `real` at 600 deg/s."""
    g = load_gait(PAPER)
    slow = _travel_profile(g, 50, 1.7)

    def run(d, deg_s):
        return run_episode(EpisodeTask(str(PAPER), tuple(sorted(d.items())), servo_speed_deg_s=deg_s, seconds=3.0))

    return {"vibrate": run(g.durations("sim"), 50), "slow": run(slow, 50), "slow_d": slow,
            "real600": run(g.durations("real"), 600)}


def test_a_profile_that_vibrates_fails_reach(known):
    c, out = ROB.constraints, known["vibrate"]
    assert out["reach_min"] < 0.2 and not c.met(out)          # the 25 ms segments go nowhere at 50 deg/s
    assert c.parts(out)["reach"] > 0.7
    assert c.short_segments(load_gait(PAPER).durations("sim"), tuned_keys(load_gait(PAPER)))  # and are < 2 frames


def test_a_slow_profile_reaches_but_lifts_no_foot(known):
    c, out = ROB.constraints, known["slow"]
    assert out["reach_min"] >= c.reach_min and c.parts(out)["reach"] == 0
    assert out["clearance_min_m"] < c.clearance_min_m and c.parts(out)["clearance"] > 0.5
    assert not c.met(out) and not out["fell"] and out["steps"] >= 1
    assert all(v >= c.min_segment_s for v in known["slow_d"].values())


def test_violation_ranks_infeasible_candidates(known):
    c = ROB.constraints
    s = {k: Score.of([known[k]], c) for k in ("vibrate", "slow", "real600")}
    for k, v in s.items():
        assert not v.feasible and v.violation == pytest.approx(sum(c.parts(known[k]).values()))
    ranked = sorted(s, key=lambda k: tuple(-x for x in s[k].key()))
    assert ranked[-1] == "vibrate" or s["vibrate"].violation >= s[ranked[-1]].violation
    ok = dict(known["slow"], clearance_min_m=0.003, distance_m=0.01)
    assert c.met(ok) and Score.of([ok], c).key() > max(v.key() for v in s.values())   # feasible first
    assert not c.met(dict(ok, distance_m=0.0)) and not c.met(dict(ok, fell=True))


def test_segments_shorter_than_two_frames_are_refused():
    g = load_gait(PAPER)
    with pytest.raises(ValueError, match="lean_right_first .*2 servo frames"):
        ROB.constraints.check_segments(g.durations("sim"), tuned_keys(g))
    ROB.constraints.check_segments(g.durations("real"), tuned_keys(g))
    with pytest.raises(ValueError, match="'low' = 0.02 s is shorter than 2 servo frames"):
        TuneSettings(servo_speed=100, low=0.02).validate()
    st = TuneSettings(servo_speed=100).validate()
    assert st.low == pytest.approx(0.04) and st.high == 2.0
    assert TuneSettings().validate().low == 0.02     # the unconstrained search keeps its box
    for kw, word in (({"servo_speed": 20.0}, "servo_speed"), ({"servo_speed": float("nan")}, "servo_speed"),
                     ({"servo_speed": 100, "amplitudes": True, "alpha_scale": (1.2, 1.1)}, "alpha_scale"),
                     ({"servo_speed": 100, "amplitudes": True, "low": 0.03}, "shorter than 2 servo frames")):
        with pytest.raises(ValueError, match=word):
            TuneSettings(**kw).validate()


# ---------------------------------------------------------------------- the search
def test_short_constrained_tune_is_deterministic_and_writes_speed_profile(tmp_path):
    path = _gait_without_speed_profiles(tmp_path / "paper.yaml")
    st = TuneSettings(gait=str(path), servo_speed=200, generations=2, population=3, elite=1, episode_s=1.0,
                      check_s=1.0, workers=2, seed=5)
    res = tune(st, progress=False)
    again = tune(dataclasses.replace(st, workers=1), progress=False)
    for key in ("durations", "score", "history", "checked", "feasible", "trade_off"):
        assert getattr(again, key) == getattr(res, key), key
    assert res.profile == "speed_200" and res.perturbations == [p.label for p in ROB.twins()]
    assert len(res.score.twins) == len(ROB.twins()) and res.evaluated == 6
    assert all(res.durations[k] >= 0.04 for k in res.tuned)
    assert res.feasible == (res.score.feasible and all(c.walked for c in res.checked[-1:]))
    assert res.trade_off["candidates"] == 6 and res.history[-1].feasible_so_far == res.trade_off["feasible"]
    import imageio.v2 as imageio

    from watschel_sim.plots import fig_tradeoff
    assert len(res.points) == 6 and res.as_dict()["points"] == res.points
    img = imageio.imread(fig_tradeoff(res.points, tmp_path / "tradeoff.png", "quick"))
    assert img.shape[0] > 200 and img.std() > 5
    write_profile(path, res.profile, res)
    g = load_gait(path)
    assert g.profiles["speed_200"] == pytest.approx(res.durations)
    t = g.raw["profiles"]["speed_200"]["tuning"]
    assert t["servo_speed_deg_s"] == 200 and t["feasible"] == res.feasible
    assert list(t["twin_outcomes"]) == res.perturbations and t["constraints"]["reach_min"] == ROB.constraints.reach_min
    assert t["violation"] == pytest.approx(res.score.violation, abs=1e-4)


def test_constrained_tune_with_amplitudes_writes_a_new_gait_with_the_speed_profile(tmp_path):
    """--servo-speed S --amplitudes: durations and the 3 amplitudes on the robustness set; the scaled keyframes
    (IK-checked) and profile speed_<S> go to a new gait file, its tuning record naming the amplitudes."""
    path = _gait_without_speed_profiles(tmp_path / "paper.yaml")
    st = TuneSettings(gait=str(path), servo_speed=400, generations=2, population=3, elite=1, episode_s=1.0,
                      check_s=0.0, workers=1, seed=3, amplitudes=True, alpha_scale=(0.6, 0.9), step_scale=(0.8, 1.0),
                      hip_z_offset=(0.0, 0.002))
    res = tune(st, progress=False)
    a = res.amplitudes
    assert 0.6 <= a["alpha_scale"] <= 0.9 and 0.8 <= a["step_scale"] <= 1.0 and 0 <= a["hip_z_offset"] <= 0.002
    assert res.profile == "speed_400" and len(res.score.twins) == len(ROB.twins())
    src = load_gait(path)
    out = write_tuned_gait(tmp_path / "paper_400.yaml", res, res.profile)
    g = load_gait(out)
    for k in res.tuned:   # every tuned keyframe scaled as the result says
        want = np.array(src.keyframes[k]) * [1, a["alpha_scale"], a["step_scale"], a["step_scale"]] \
            + [a["hip_z_offset"], 0, 0, 0]
        np.testing.assert_allclose(g.keyframes[k], want, atol=1e-6)
    np.testing.assert_array_equal(g.keyframes["stand_up"], src.keyframes["stand_up"])
    assert g.profiles["speed_400"] == pytest.approx(res.durations)
    t = g.raw["profiles"]["speed_400"]["tuning"]
    assert t["servo_speed_deg_s"] == 400 and t["amplitudes"] == pytest.approx(a) and "--amplitudes" in \
        g.raw["profiles"]["speed_400"]["note"]
    assert "--servo-speed 400" in out.read_text().splitlines()[0]
    with pytest.raises(ValueError, match="new file"):
        write_tuned_gait(path, res, res.profile)


def test_verdict_names_each_failed_constraint_with_its_value():
    from watschel_sim.episodes import verdict
    base = {"keyframe_reach": {"min": 0.85}, "foot_clearance_m": {"min_m": 0.0025}, "fell": False, "distance_m": 0.04}
    assert verdict(base).startswith("meets the constraints of config/robustness.yaml on this twin")
    bad = dict(base, keyframe_reach={"min": -0.02}, foot_clearance_m={"min_m": -0.00042})
    line = verdict(bad)
    assert line.startswith("does NOT meet") and "reach >= 80 %: no (-2 %)" in line
    assert "clearance >= 2 mm in every step: no (-0.42 mm)" in line and "fall" not in line.split("docs")[0].split(";")[-1]
    fell = verdict(dict(base, fell=True, distance_m=0.01))
    assert "forward without a fall: no (10.0 mm, fell: yes)" in fell and "reach" not in fell
    assert "reach >= 80 %: no (-)" in verdict(dict(base, keyframe_reach={"min": None}))   # nothing measured fails
    assert len(line.splitlines()) == 1


# ---------------------------------------------------------------------- the profile walk picks
def test_pick_profile_by_servo_speed(tmp_path):
    real = load_gait(PAPER).durations("real")
    path = _gait_without_speed_profiles(tmp_path / "g.yaml", {"speed_100": real, "speed_400": real})
    g = load_gait(path)
    assert pick_profile(g, None, 100)[0] == "speed_100"
    assert pick_profile(g, None, 300)[0] == "speed_400" and "nearest" in pick_profile(g, None, 300)[1]
    assert pick_profile(g, None, 200)[0] == "speed_100"   # |log 2| both ways: the slower
    assert pick_profile(g, "real", 100) == ("real", "given by --profile")
    assert pick_profile(g, None, None)[0] == "sim"
    # without --servo-speed: the profile for the twin's own servo, said so; --servo-speed wins over it
    assert pick_profile(g, None, None, twin_speed_deg_s=400) == ("speed_400", "tuned for the twin's servo speed 400 deg/s")
    assert pick_profile(g, None, 100, twin_speed_deg_s=400)[0] == "speed_100"
    assert "the twin's servo speed 50 deg/s" in pick_profile(g, None, None, twin_speed_deg_s=50)[1]
    assert pick_profile(load_gait(_gait_without_speed_profiles(tmp_path / "b.yaml")), None, None,
                        twin_speed_deg_s=400)[0] == "sim"   # no speed_<S> profile: the default
    assert speed_profile(50) == "speed_50" and speed_profile(75.5) == "speed_75.5"
    bare = load_gait(_gait_without_speed_profiles(tmp_path / "bare.yaml"))
    with pytest.raises(ValueError, match="no profile tuned for a servo speed"):
        pick_profile(bare, None, 200)


def test_walk_cli_picks_and_reports_the_profile(tmp_path):
    real = load_gait(PAPER).durations("real")
    path = _gait_without_speed_profiles(tmp_path / "g.yaml", {"speed_400": real})
    p = subprocess.run(CLI + ["walk", "--gait", str(path), "--servo-speed", "300", "--duration", "1", "--no-video",
                              "--no-plots", "--out", str(tmp_path / "w"), "--json"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["profile"] == "speed_400" and s["profile_choice"]["profile"] == "speed_400"
    assert "nearest tuned servo speed, 400 deg/s" in s["profile_choice"]["reason"]
    assert s["servo"]["speed_deg_s"] == pytest.approx(300)
    assert json.loads((tmp_path / "w" / "summary.json").read_text())["profile_choice"] == s["profile_choice"]


def test_cli_rejections(tmp_path):
    bare = _gait_without_speed_profiles(tmp_path / "bare.yaml")
    for args, word in (
            (["walk", "--gait", str(bare), "--servo-speed", "200"], "argument --profile: "),
            (["walk", "--servo-speed", "700"], "--servo-speed must be in"),
            (["walk", "--servo-speed", "nan"], "argument --servo-speed"),
            (["tune", "--servo-speed", "20", "--dry-run"], "argument --servo-speed: must be in"),
            (["tune", "--servo-speed", "100", "--low", "0.02", "--dry-run"], "shorter than 2 servo frames"),
            (["tune", "--servo-speed", "100", "--amplitudes", "--alpha-scale", "1", "0.5", "--dry-run"],
             "alpha_scale"),
            (["robustness", "--servo-speed", "inf"], "argument --servo-speed"),
            (["robustness", "--gait", str(bare), "--servo-speed", "100"], "argument --profile: "),
            (["robustness", "--profile", "nope"], "argument --profile"),
            (["robustness", "--profile", "real", "--duration", "0"], "argument --duration")):
        p = subprocess.run(CLI + args + ["--quiet"] * (args[0] != "walk") + ["--out", str(tmp_path / "o")] * (args[0] != "tune"),
                           capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert p.returncode == 2 and word in p.stderr and len(p.stderr.strip().splitlines()) == 1, (args, p.stderr)


def test_robustness_cli_table_csv_and_png(tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "r"
    p = subprocess.run(CLI + ["robustness", "--gait", "paper", "--profile", "sim", "--servo-speed", "50", "--duration", "1", "--check", "0",
                              "--workers", "2", "--quiet", "--out", str(out), "--json"],
                       capture_output=True, text=True, cwd=ROOT, timeout=180)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert [r["perturbation"] for r in d["rows"]] == [t.label for t in ROB.twins()]
    assert d["short_segments"] and not d["feasible"]     # `sim` has 25-42 ms segments
    nominal = run_episode(EpisodeTask(str(PAPER), tuple(sorted(load_gait(PAPER).durations("sim").items())),
                                      servo_speed_deg_s=50, seconds=1.0))
    assert d["rows"][0]["distance_m"] == nominal["distance_m"] and d["rows"][0]["reach_min"] == nominal["reach_min"]
    lines = (out / "robustness.csv").read_text().splitlines()
    assert len(lines) == 1 + len(ROB.twins()) and lines[0].startswith("perturbation,distance_m,fell")
    img = imageio.imread(out / "fig_robustness.png")
    assert img.shape[0] > 200 and img.std() > 5


def test_walk_metrics_use_the_same_steps_as_the_tuner():
    w = walk("paper", "real", duration=3.0, compare=False, servo=sweep_servo(200))
    out = run_episode(EpisodeTask(str(PAPER), tuple(sorted(load_gait(PAPER).durations("real").items())),
                                  servo_speed_deg_s=200, seconds=3.0))
    m = w.metrics
    assert out["clearance_min_m"] == m["foot_clearance_m"]["min_m"] and out["reach_min"] == m["keyframe_reach"]["min"]
    assert out["distance_m"] == m["distance_m"] and out["steps"] == len(m["foot_clearance_m"]["steps"])
    run = w.run
    for st in m["foot_clearance_m"]["steps"]:
        j = ["right", "left"].index(st["foot"])
        inside = (run.time >= st["t0_s"] - 1e-9) & (run.time <= st["t1_s"] + 1e-9)
        assert st["max_m"] == pytest.approx(run.clearance[inside, j].max())
    assert np.isfinite(out["single_support_fraction"])
