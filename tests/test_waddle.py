"""config/gaits/waddle.yaml (docs/walk.md "The waddle gait"): the lean and the foot move in separate keyframes,
and the tuned speed_<S> profiles that meet every constraint on the robustness set; examples/search_waddle.py.

Measured on real twins (foot tpu_mat, firmware frames): a 5 s episode is about 0.2 s of wall time here."""
import json
import subprocess
import sys

import numpy as np

from conftest import ROOT
from watschel_keyframes.gait import load_gait
from watschel_keyframes.gaitfile import check_gait_file
from watschel_sim.episodes import EpisodeTask, load_robustness, run_episode

ROB = load_robustness()
C = ROB.constraints
WADDLE = ROOT / "config" / "gaits" / "waddle.yaml"
PAPER = ROOT / "config" / "gaits" / "paper.yaml"
CLI = [sys.executable, "-m", "watschel_sim.cli"]


def _episode(path, profile, speed, seconds=5.0):
    g = load_gait(path)
    return run_episode(EpisodeTask(str(path), tuple(g.durations(profile).items()), servo_speed_deg_s=speed,
                                   seconds=seconds))


def test_waddle_loads_and_every_profile_is_reachable_and_playable():
    check_gait_file(WADDLE)   # every profile's joint_sequence: grid IK reachable, within the firmware's limits
    g = load_gait(WADDLE)
    assert g.cycle == ("lean_left", "swing_right", "lean_right", "swing_left")
    # a lean keyframe changes only alpha: the feet stay where the previous swing put them (eqs. 2-3: stepp_diff)
    for lean, before in (("lean_left", "swing_left"), ("lean_right", "swing_right"),
                         ("lean_right_first", "ready")):
        a, b = g.keyframes[lean], g.keyframes[before]
        assert a[0] == b[0] and a[2] == b[2] and a[3] == b[3] and a[1] != b[1]
    # a swing keyframe keeps the lean and moves both feet
    for swing, lean in (("swing_right", "lean_left"), ("swing_left", "lean_right")):
        a, b = g.keyframes[swing], g.keyframes[lean]
        assert a[1] == b[1] and a[2] != b[2] and a[3] != b[3]
    # the first throw, from alpha = 0, leans further than the cycle's (from the other side)
    assert g.keyframes["lean_right_first"][1] > g.keyframes["lean_right"][1] > 0
    for s in (200, 400, 600):
        assert f"speed_{s}" in g.profiles


def test_at_400_deg_s_the_waddle_meets_every_constraint_and_the_paper_gait_does_not_lift():
    """The nominal twin, 5 s: the waddle's speed_400 reaches >= 0.8 of every move, lifts the swing foot >= 2 mm
    in every step and walks the paper's 3.5 cm; the paper gait's own speed_400 lifts by at most 0.25 mm."""
    waddle = _episode(WADDLE, "speed_400", 400)
    paper = _episode(PAPER, "speed_400", 400)
    assert C.met(waddle), waddle
    assert waddle["steps"] >= 8 and waddle["distance_m"] >= ROB.goal_distance_m, waddle
    assert not paper["fell"] and paper["clearance_min_m"] < 0.125 * C.clearance_min_m, paper
    assert waddle["single_support_fraction"] > 2 * paper["single_support_fraction"]


def test_robustness_holds_over_the_30s_check_on_every_twin(tmp_path):
    """`watschel-sim robustness --check 30` judges the long episode by every constraint too (it crosses the
    re-PLAY of the walk's second sequence): speed_400 holds on all 9 twins."""
    p = subprocess.run(CLI + ["robustness", "--gait", "waddle", "--servo-speed", "400", "--check", "30", "--json",
                              "--quiet", "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["profile"] == "speed_400" and doc["feasible"] and doc["holds_over_check"], doc
    assert len(doc["rows"]) == len(ROB.twins())
    for r in doc["rows"]:
        assert r["check_met"] and r["check_reach_min"] >= C.reach_min and r["check_clearance_min_m"] >= C.clearance_min_m
        assert not r["check_fell"] and r["check_distance_m"] > 6 * r["distance_m"] > 0


def test_a_softer_servo_than_the_twins_misses_the_reach():
    """What decides it is the servo's position gain, which nobody has measured (twin.yaml: kp in [1, 10]):
    speed_400 with kp 2 N m/rad instead of 3 no longer reaches 0.8 of every move (docs/walk.md)."""
    from watschel_sim.walk import keyframe_reach, sweep_servo, walk

    res = walk(WADDLE, "speed_400", duration=5.0, compare=False, servo=sweep_servo(400).replace(kp=2.0))
    assert keyframe_reach(res)["min"] < C.reach_min


def test_search_waddle_runs_and_rejects_bad_options(tmp_path):
    """examples/search_waddle.py (how the keyframes were found): one tiny generation on every twin, then
    its gait file loads; bad options: one line naming the option, exit 2."""
    script = str(ROOT / "examples" / "search_waddle.py")
    out = tmp_path / "w.yaml"
    p = subprocess.run([sys.executable, script, "--servo-speed", "400", "--generations", "1", "--population", "1",
                        "--episode", "0.5", "--workers", "1", "--quiet", "--out-gait", str(out)],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert len(doc["outcomes"]) == len(ROB.twins()) and doc["feasible"] in (True, False)
    g = load_gait(out)
    assert "search_400" in g.profiles and np.isfinite(g.keyframes["lean_right_first"]).all()
    for args, word in ((["--servo-speed", "5"], "--servo-speed"), (["--servo-speed", "400", "--sd", "0"], "--sd"),
                       (["--servo-speed", "400", "--start", "1,2"], "--start"),
                       (["--servo-speed", "400", "--episode", "1e9"], "--episode"),
                       (["--servo-speed", "400", "--population", "0"], "--population")):
        p = subprocess.run([sys.executable, script] + args, capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert p.returncode == 2 and word in p.stderr and len(p.stderr.strip().splitlines()) == 1, (args, p.stderr)
        assert "Traceback" not in p.stderr


def test_the_constrained_long_check_asks_every_constraint_over_check_s():
    """tune's long check (constrained): the best candidate must meet every constraint over the whole check_s walk
    on every twin, and the tuning record keeps that walk's worst reach and clearance. One candidate, speed_400."""
    from watschel_sim.tune import TuneSettings, tune

    res = tune(TuneSettings(gait=str(WADDLE), base_profile="speed_400", servo_speed=400, generations=1,
                            population=1, elite=1, episode_s=5.0, check_s=30.0, workers=2), progress=False)
    assert res.feasible and res.checked[-1].walked, res.checked
    c = res.checked[-1]
    assert c.reach_min >= C.reach_min and c.clearance_min_m >= C.clearance_min_m
    assert res.score.check_reach_min == c.reach_min and res.score.check_clearance_min_m == c.clearance_min_m
    assert min(c.distances_m) > 6 * ROB.goal_distance_m


def test_the_default_gait_is_the_waddle_everywhere_and_walk_picks_the_profile_for_the_servo():
    """DEFAULT_GAIT is every entry point's default; without --profile `walk` plays the speed_<S> profile tuned for
    --servo-speed S, or for the twin's own servo (the paper's 50 deg/s: speed_50, which lifts nothing)."""
    import argparse
    import inspect

    import yaml

    from watschel_bringup.demo import parser as demo_parser
    from watschel_keyframes.gait import DEFAULT_GAIT
    from watschel_keyframes.publisher_node import DEFAULTS
    from watschel_servo_bridge.calibration import POSE_GAIT
    from watschel_sim.cli import build_parser
    from watschel_sim.episodes import pick_profile
    from watschel_sim.model import load_servo
    from watschel_sim.tune import TuneSettings
    from watschel_sim.walk import walk
    from watschel_studio.cli import parser as studio_parser

    assert DEFAULT_GAIT == "waddle"
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    with_gait = {name: p.get_default("gait") for name, p in sub.choices.items() if p.get_default("gait") is not None}
    assert {"walk", "tune", "robustness", "sensitivity", "render", "feet", "sweep", "sweep-speed"} <= set(with_gait)
    assert set(with_gait.values()) == {DEFAULT_GAIT}, with_gait
    assert demo_parser().get_default("gait") == studio_parser().get_default("gait") == DEFAULT_GAIT
    assert DEFAULTS["gait"] == POSE_GAIT == TuneSettings().gait == DEFAULT_GAIT
    assert inspect.signature(walk).parameters["gait"].default == DEFAULT_GAIT
    params = yaml.safe_load((ROOT / "watschel_bringup/config/keyframe_publisher.yaml").read_text())
    assert params["/**"]["ros__parameters"]["gait"] == DEFAULT_GAIT
    g = load_gait(DEFAULT_GAIT)
    for s in (50, 100, 200, 400, 600):
        assert pick_profile(g, None, s)[0] == f"speed_{s}"
    # the twin's own servo (nominal, or an identified one): its speed picks the profile, and the reason says so
    twin_speed = float(np.degrees(load_servo().speed))
    assert "the twin's servo speed" in pick_profile(g, None, None, twin_speed_deg_s=twin_speed)[1]
    assert pick_profile(g, None, None, twin_speed_deg_s=50.0)[0] == "speed_50"


def test_walk_cli_on_the_default_gait_meets_the_constraints_at_400_deg_s(tmp_path):
    """The done criterion's command, as a user types it: no --gait, no --profile."""
    p = subprocess.run(CLI + ["walk", "--servo-speed", "400", "--json", "--no-video", "--no-plots",
                              "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    s = json.loads(p.stdout)
    assert s["profile_choice"]["profile"] == "speed_400" and s["gait"] == "waddle"
    assert s["distance_m"] >= 0.035 and not s["fell"]
    assert s["keyframe_reach"]["min"] >= C.reach_min and s["foot_clearance_m"]["min_m"] >= C.clearance_min_m
