"""config/gaits/waddle.yaml (docs/walk.md "The waddle gait"): the lean and the foot move in separate keyframes.

Measured on the nominal twin (foot tpu_mat), 5 s episodes of about 0.2 s wall each."""
import numpy as np

from conftest import ROOT
from watschel_keyframes.gait import load_gait
from watschel_keyframes.gaitfile import check_gait_file
from watschel_sim.episodes import EpisodeTask, load_robustness, run_episode

C = load_robustness().constraints
WADDLE = ROOT / "config" / "gaits" / "waddle.yaml"
PAPER = ROOT / "config" / "gaits" / "paper.yaml"


def _episode(path, profile, speed):
    g = load_gait(path)
    return run_episode(EpisodeTask(str(path), tuple(g.durations(profile).items()), servo_speed_deg_s=speed))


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


def test_at_200_deg_s_the_waddle_lifts_the_swing_foot_in_every_step_and_the_paper_gait_does_not():
    """The measured difference the gait was made for: with its tuned 200 deg/s timing the waddle's swing foot
    clears the floor in every step (2.1 mm at the worst, the first), the paper gait's (its own speed_200) by at
    most 0.2 mm; neither falls."""
    waddle = _episode(WADDLE, "speed_200", 200)
    paper = _episode(PAPER, "speed_200", 200)
    assert not waddle["fell"] and not paper["fell"]
    assert waddle["steps"] >= 6 and waddle["distance_m"] > 0   # 6 steps in the 5 s episode
    assert waddle["clearance_min_m"] > 0.75 * C.clearance_min_m, waddle
    assert paper["clearance_min_m"] < 0.25 * C.clearance_min_m, paper
    assert waddle["single_support_fraction"] > 2 * paper["single_support_fraction"]
    assert np.isfinite(waddle["reach_min"])


def test_with_a_stiff_servo_the_kp10_profile_meets_every_constraint_and_the_goal():
    """speed_600_kp10 (tuned on the 9 twins with kp 10 N m/rad, kv 0.09: a what-if servo, docs/walk.md) played on
    the nominal twin with that servo: reach >= 0.8 of every move, the swing foot >= 2 mm up in every step, 3.5 cm in
    5 s, no fall (measured 0.81, 3.74 mm, 46.7 mm); with the twin's own kp 3 the same timing misses the reach."""
    from watschel_sim.walk import foot_clearance, keyframe_reach, sweep_servo, walk

    out = {}
    for kp, kv in ((10.0, 0.09), (3.0, 0.05)):
        res = walk(WADDLE, "speed_600_kp10", duration=5.0, compare=False, servo=sweep_servo(600).replace(kp=kp, kv=kv))
        out[kp] = (res.run, keyframe_reach(res)["min"], foot_clearance(res)["min_m"])
    run, reach, lift = out[10.0]
    assert not run.fell and reach >= C.reach_min and lift >= C.clearance_min_m, (reach, lift)
    assert run.gcom[-1, 0] - run.gcom[0, 0] >= load_robustness().goal_distance_m
    assert out[3.0][1] < C.reach_min   # the twin's nominal servo: the same timing does not arrive
