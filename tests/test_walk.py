"""The twin walks (issue 5): the paper gait with the tuned `sim` profile, metrics, LIP comparison, report, CLI."""
import dataclasses
import json
import math
import shutil
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest

from conftest import ROOT
from watschel_keyframes.gait import GaitError, load_gait
from watschel_lip.config import load_config
from watschel_sim.evaluate import compare_with_lip
from watschel_sim.tune import TuneSettings, tune, write_profile
from watschel_sim.twin import Twin
from watschel_sim.walk import (
    EPISODE_S,
    MAX_EPISODE_S,
    PAPER_DISTANCE_M,
    Perturbation,
    chunked_sequences,
    perturbed_twin,
    plan_episode,
    play_gait,
    walk,
)

CLI = [sys.executable, "-m", "watschel_sim.cli"]


@pytest.fixture(scope="module")
def episode():
    return walk("paper", "sim", duration=EPISODE_S)


def test_default_gait_walks_the_papers_distance_in_5_s(episode):
    m = episode.metrics
    assert m["foot"] == "tpu_mat" and m["profile"] == "sim"
    assert not m["fell"] and not m["blew_up"]
    assert m["duration_s"] == pytest.approx(EPISODE_S, abs=1e-9)
    assert m["distance_m"] >= PAPER_DISTANCE_M, m["distance_m"]
    assert m["speed_m_s"] == pytest.approx(m["distance_m"] / m["duration_s"])
    # every full cycle advances: it walks, it does not slide once and stop
    steps = np.array(m["step_lengths_m"])
    assert len(steps) >= 10 and np.all(steps > 0), steps
    assert abs(m["y_drift_m"]) < 0.03


def test_walk_is_deterministic(episode):
    again = walk("paper", "sim", duration=EPISODE_S, compare=False)
    np.testing.assert_array_equal(again.run.gcom, episode.run.gcom)
    np.testing.assert_array_equal(again.run.base_quat, episode.run.base_quat)


def test_does_not_fall_in_30_s():
    r = walk("paper", "sim", duration=30.0, compare=False)
    assert not r.metrics["fell"], r.metrics["message"]
    assert r.metrics["duration_s"] == pytest.approx(30.0)
    assert r.metrics["distance_m"] > 6 * PAPER_DISTANCE_M  # keeps walking, at least 6 x the paper's 5 s


def test_the_real_robot_timing_walks_less_in_the_twin():
    """The paper's sim-to-real finding, in the twin: the robot's timing is not the twin's best."""
    real = walk("paper", "real", duration=EPISODE_S, compare=False)
    assert not real.metrics["fell"]
    assert real.metrics["distance_m"] < PAPER_DISTANCE_M


def test_chunked_playback_equals_one_sequence(geometry):
    """Sequences over max_keyframes play as chunks, each from the previous chunk's last keyframe: with
    continuous targets exactly as one long sequence; with the firmware's frames each chunk is a new PLAY
    that starts at the next servo frame, so the chunked walk differs only by those waits (under 20 ms each)."""
    gait = load_gait("paper")
    small = dataclasses.replace(geometry, max_keyframes=5)
    names = gait.order(3)
    assert len(chunked_sequences(gait, "sim", names, gait.joint_poses(geometry), 5)) == 4
    for targets in ("continuous", "frames"):
        one = play_gait(Twin(targets=targets), gait, "sim", cycles=3, settle=0.2)[0]
        chunked = play_gait(Twin(geometry=small, targets=targets), gait, "sim", cycles=3, settle=0.2)[0]
        np.testing.assert_allclose(chunked.time, one.time, atol=1e-9)
        if targets == "continuous":
            np.testing.assert_allclose(chunked.target, one.target, atol=1e-12)
            np.testing.assert_allclose(chunked.gcom, one.gcom, atol=1e-9)
        else:
            np.testing.assert_array_equal(chunked.target[-1], one.target[-1])  # it ends where the gait ends
            assert np.abs(chunked.gcom - one.gcom).max() < 0.005


def test_lip_reference_is_the_independent_plan_mapped_by_the_config(episode, geometry):
    """The reference is config/lip_paper.yaml's plan with its own mapping, phase 0 at the commanded lean."""
    ref, c, cfg = episode.reference, episode.comparison, load_config()
    tau = cfg.time_scale or math.sqrt(cfg.hip_z * cfg.g / (cfg.z_c * 9.81))  # mapping.time_scale 0: similarity
    assert ref.time_scale == pytest.approx(tau) and ref.t_sup == pytest.approx(cfg.t_sup * tau)
    np.testing.assert_allclose(ref.scale, [cfg.x_scale, geometry.l3 / np.mean(np.abs(cfg.step_y))])
    assert ref.z_c == cfg.hip_z and c["mapping"]["config_file"] == str(cfg.source)
    # phase 0 = the start of the segment towards the first lean keyframe (after stand_up), not fitted
    assert episode.names[1] == "lean_right_first" and ref.t_offset == pytest.approx(episode.key_times[0])
    np.testing.assert_allclose(ref.footsteps(), ref.origin + cfg.plan().modified * ref.scale)
    assert c["y_period_lip_s"] == pytest.approx(2 * cfg.t_sup * tau)
    # the y RMS is of the plan as laid out: no lag or offset applied
    lip = ref.at(episode.run.time)
    assert np.all(lip[np.isfinite(lip[:, 0]), 2] == ref.z_c)
    assert ref.t_end == pytest.approx(ref.t_offset + cfg.plan().duration * tau)
    assert ref.window[1] == pytest.approx(ref.t_end - ref.t_sup)  # without the phase that stops the plan
    inside = (episode.run.time >= ref.window[0]) & (episode.run.time <= ref.window[1])
    rms = np.sqrt(np.mean((episode.run.gcom[inside, 1] - lip[inside, 1]) ** 2))
    assert c["y_rms_difference_m"] == pytest.approx(rms)
    # the twin's sway period is measured from its gCoM (one sway per gait cycle), not taken from the plan
    assert c["y_period_twin_s"] == pytest.approx(episode.gait.cycle_duration("sim"), rel=0.05)
    assert abs(c["y_lag_s"]) <= c["y_period_lip_s"] / 2 + 1e-9


def test_lip_reference_does_not_depend_on_the_twins_walk(episode):
    """Another timing profile gives the same plan relative to its lean; another T_sup moves only the LIP's numbers."""
    other = walk("paper", "real", duration=2.0)
    a, b = episode.reference, other.reference
    tau = np.linspace(0.0, a.t_end - a.t_offset, 50)
    np.testing.assert_allclose(a.at(a.t_offset + tau) - [*a.origin, 0], b.at(b.t_offset + tau) - [*b.origin, 0],
                               atol=1e-12)
    before = dict(episode.comparison)
    try:
        slower = compare_with_lip(episode, load_config().with_values(t_sup=1.2 * load_config().t_sup))
        assert slower["y_period_lip_s"] == pytest.approx(1.2 * before["y_period_lip_s"])
        assert slower["y_period_twin_s"] == before["y_period_twin_s"]
        assert slower["y_amplitude_twin_m"] != before["y_amplitude_twin_m"]  # a longer window of the same run
    finally:
        compare_with_lip(episode)


def test_perturbations_change_the_model_and_are_validated():
    base = perturbed_twin()
    heavy = perturbed_twin(perturbation=Perturbation(mass=1.1, friction=0.9, servo_speed=0.9))
    assert heavy.model.body_mass.sum() == pytest.approx(1.1 * base.model.body_mass.sum())
    assert heavy.max_step == pytest.approx(0.9 * base.max_step)
    feet = base.model.geom_priority > 0
    np.testing.assert_allclose(heavy.model.geom_friction[feet, 0], 0.9 * base.model.geom_friction[feet, 0])
    for bad in ({"mass": 0}, {"friction": -1.0}, {"servo_speed": float("nan")}, {"mass": True}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            Perturbation(**bad)


def test_walk_rejects_bad_input():
    with pytest.raises(ValueError, match="no timing profile 'fast'"):
        walk("paper", "fast", duration=1.0)
    with pytest.raises(ValueError, match=r"duration must be in \(0, 600\]"):
        walk("paper", "sim", duration=-1.0)
    with pytest.raises(ValueError, match="cycles must be an integer >= 0"):
        walk("paper", "sim", cycles=-2)


def test_walk_cli_json_and_report(tmp_path):
    out = tmp_path / "rep"
    p = subprocess.run(CLI + ["walk", "--cycles", "4", "--out", str(out), "--json"], capture_output=True,
                       text=True, cwd=ROOT, timeout=110)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    for key in ("distance_m", "duration_s", "speed_m_s", "fell", "foot", "real_time_factor", "step_lengths_m",
                "lip_comparison"):
        assert key in s, key
    assert s["speed_m_s"] == pytest.approx(s["distance_m"] / s["duration_s"])
    assert len(s["step_lengths_m"]) == 4 and s["foot"] == "tpu_mat" and not s["fell"]
    assert s["real_time_factor"] > 1
    c = s["lip_comparison"]
    for key in ("y_amplitude_twin_m", "y_amplitude_lip_m", "y_period_twin_s", "y_period_lip_s", "x_deviation_rms_m",
                "z_variation_twin_m"):
        assert np.isfinite(c[key]) and c[key] >= 0, key
    assert json.loads((out / "summary.json").read_text())["distance_m"] == s["distance_m"]
    rows = (out / "gcom.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,gcom_x_m,gcom_y_m,com_z_m") and len(rows) == round(s["duration_s"] * 1000) + 1
    last = rows[-1].split(",")
    assert float(last[0]) == pytest.approx(s["duration_s"])
    for name in ("fig14_gcom_xy.png", "fig15_gcom_y.png", "fig16_com_z.png"):
        img = imageio.imread(out / name)
        assert img.shape[0] > 300 and img.shape[1] > 600 and img.std() > 10, name  # a drawn plot, not blank
    assert (out / "walk.mp4").stat().st_size > 10_000


def test_walk_cli_rejects_bad_arguments(tmp_path):
    for args, message in ((["--cycles", "-1"], "argument --cycles: must be an integer >= 0, got -1"),
                          (["--feet", "steel"], "unknown foot design 'steel'"),
                          (["--profile", "fast"], "no timing profile 'fast'"),
                          (["--gait", str(tmp_path / "nope.yaml")], "nope.yaml")):
        p = subprocess.run(CLI + ["walk", "--no-video", "--out", str(tmp_path / "x")] + args, capture_output=True,
                           text=True, cwd=ROOT, timeout=60)
        assert p.returncode == 2 and message in p.stderr, (args, p.stderr)
    p = subprocess.run(CLI + ["walk", "--duration", "0"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert p.returncode == 2 and p.stderr == "watschel-sim walk: error: argument --duration: must be > 0 s, got 0.0\n"


def test_committed_sim_profile_records_its_tuning(episode):
    gait = load_gait("paper")
    sim = gait.raw["profiles"]["sim"]
    t = sim["tuning"]
    for key in ("method", "perturbations", "score_m", "nominal_distance_m", "episode_s", "check_s"):
        assert key in t, key
    assert t["nominal_distance_m"] >= PAPER_DISTANCE_M and t["score_m"] > 0
    # the record is what the twin it was tuned in did with it (servo targets sample(t) every step, before the
    # twin played the firmware's frames, and before its knees pointed forward: the authors' sign, docs/sequence.md).
    # The same foot placements with the knees to +x walk 51.1 mm there (measured): within 10 % of the record ...
    continuous = walk("paper", "sim", duration=EPISODE_S, twin=perturbed_twin(targets="continuous"), compare=False)
    assert continuous.metrics["distance_m"] == pytest.approx(t["nominal_distance_m"], rel=0.1)
    # ... and the frame-playing twin, what the robot gets, too (49.2 mm measured)
    assert episode.metrics["distance_m"] == pytest.approx(t["nominal_distance_m"], rel=0.1)
    assert gait.keyframes.keys() == load_gait("paper").keyframes.keys()
    assert sim["durations"] != gait.raw["profiles"]["real"]["durations"]  # the twin's timing differs (II-F)


def test_tune_writes_a_profile_with_its_settings(tmp_path):
    path = tmp_path / "g.yaml"
    shutil.copy(ROOT / "config" / "gaits" / "paper.yaml", path)
    before = path.read_text()
    st = TuneSettings(gait=str(path), generations=1, population=2, elite=1, episode_s=1.0, check_s=1.0, workers=2)
    res = tune(st, progress=False)
    again = tune(dataclasses.replace(st, workers=1), progress=False)
    # deterministic, whatever the number of worker processes
    assert res.durations == again.durations and res.score == again.score
    write_profile(path, "quick", res)
    g = load_gait(path)
    assert g.profiles["quick"] == pytest.approx(res.durations)
    assert g.raw["profiles"]["quick"]["tuning"]["score_m"] == pytest.approx(res.score.score_m, abs=1e-5)
    assert path.read_text().startswith(before)  # appended; nothing else changed (gaitfile keeps every other byte)
    write_profile(path, "quick", res)  # replacing it is idempotent
    assert load_gait(path).profiles == g.profiles
    with pytest.raises(ValueError, match="elite"):
        TuneSettings(population=2, elite=3).validate()
    with pytest.raises(ValueError, match="low < high"):
        TuneSettings(low=0.5, high=0.1).validate()


def test_feet_study_cli():
    p = subprocess.run(CLI + ["feet", "--designs", "pla_table", "tpu_mat", "--duration", "1", "--check", "0", "--json"],
                       capture_output=True, text=True, cwd=ROOT, timeout=110)
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout)
    assert [r["foot"] for r in rows] == ["pla_table", "tpu_mat"]
    assert all(np.isfinite(r["distance_m"]) and r["fell"] in (True, False) for r in rows)


# ---------------------------------------------------------------------- issue 12: sizes and numbers
def test_episode_length_is_checked_before_anything_is_built(tmp_path, geometry):
    """12.8: `--cycles 1000000000` (MemoryError) and a 1e6 s segment (hours): one error, at once."""
    gait = load_gait("paper")
    with pytest.raises(ValueError, match=r"1000000000 cycles .* more than the 600 s an episode may last: "
                                         r"cycles must be <= 2226"):
        plan_episode(gait, "sim", cycles=10**9, settle=0.5)
    slow = gait.with_profile("slow", dict(gait.profiles["real"], stand_up=1e6))
    with pytest.raises(ValueError, match="its start and end alone are longer"):
        plan_episode(slow, "slow", cycles=0)
    with pytest.raises(ValueError, match=r"settle must be a finite number in \[0, 600\], got inf"):
        walk("paper", "sim", cycles=1, settle=float("inf"))
    assert plan_episode(gait, "sim", duration=MAX_EPISODE_S).seconds == MAX_EPISODE_S
    path = tmp_path / "big.yaml"
    path.write_text((ROOT / "config" / "gaits" / "paper.yaml").read_text().replace("cycles: 6", "cycles: 1000000000"))
    with pytest.raises(ValueError, match="cycles must be <= "):
        walk(str(path), "sim")
    with pytest.raises(GaitError, match=f"more than the {geometry.max_keyframes} the firmware can store"):
        load_gait(path).joint_sequence("sim")


def _cli(args, timeout=30):
    return subprocess.run(CLI + args, capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def test_cli_numbers_get_one_line_naming_the_option(tmp_path):
    """12.8 and 12.10: each bad number is one line naming the option and its range, exit 2, at once."""
    big = tmp_path / "big.yaml"
    big.write_text((ROOT / "config" / "gaits" / "paper.yaml").read_text().replace("stand_up: 0.3", "stand_up: 1000000"))
    out = ["--out", str(tmp_path / "x")]
    for args, message in (
            (["walk", "--no-video", "--settle", "inf"], "argument --settle: must be a finite number >= 0 s, got inf"),
            (["walk", "--no-video", "--settle", "nan"], "argument --settle: must be a finite number >= 0 s, got nan"),
            (["walk", "--no-video", "--settle", "-1"], "argument --settle: must be >= 0 s, got -1.0"),
            (["walk", "--no-video", "--settle", "1e9"], "argument --settle: must be in [0, 600] s, got 1000000000.0"),
            (["walk", "--no-video", "--duration", "1e9"], "argument --duration: must be in (0, 600] s, got 1000000000.0"),
            (["walk", "--no-video", "--gait", "paper", "--profile", "sim", "--cycles", "1000000000"],
             "argument --cycles: " + str(ROOT / "config/gaits/paper.yaml")
             + ": 1000000000 cycles of profile 'sim' (settle 0.5 s) play 2.69e+08 s, more than the 600 s an episode "
               "may last: cycles must be <= 2226"),
            (["walk", "--no-video", "--cycles", "9" * 400], "about 1e399 cycles"),
            (["walk", "--no-video", "--cycles", "1.5"], "argument --cycles: must be an integer >= 0, got '1.5'"),
            (["walk", "--no-video", "--cycles", "0", "--gait", str(big), "--profile", "real"], "more than the 600 s"),
            (["walk", "--no-video", "--out", "/proc/x"], "argument --out: cannot write into /proc/x"),
            (["render", "--fps", "nan"], "argument --fps: must be a finite number in (0, 240], got nan"),
            (["render", "--fps", "1000"], "argument --fps: must be in (0, 240], got 1000.0"),
            (["render", "--stand", "nan"], "argument --stand: must be a finite number >= 0 s, got nan"),
            (["render", "--stand", "1e300"], "argument --stand: must be in [0, 600] s, got 1e+300"),
            (["render", "--width", "8"], "argument --width: must be an integer >= 16, got 8"),
            (["render", "--out", "/proc/x.mp4"], "argument --out: cannot write /proc/x.mp4"),
            (["tune", "--dry-run", "--episode", "inf"], "argument --episode: must be a finite number > 0 s, got inf"),
            (["tune", "--dry-run", "--generations", "1000000000"], "'generations' must be an integer in [1, 1000]"),
            (["feet", "--check", "nan"], "argument --check: must be a finite number >= 0 s, got nan"),
            (["feet", "--duration", "1e300"], "argument --duration: must be in (0, 600] s, got 1e+300")):
        p = _cli(args + (out if args[0] == "walk" and "--out" not in args else []))
        lines = p.stderr.splitlines()
        assert p.returncode == 2 and len(lines) == 1 and message in lines[0], (args, p.stderr)
        assert lines[0].startswith(f"watschel-sim {args[0]}: error: "), lines
