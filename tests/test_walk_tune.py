"""The amplitude search of `watschel-sim tune --amplitudes` and the gait it wrote, config/gaits/paper_tuned.yaml."""
import dataclasses
import multiprocessing
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from watschel_core.config import load_geometry
from watschel_ik.kinematics import UnreachableError, inverse
from watschel_keyframes.gait import load_gait
from watschel_sim.tune import (
    NO_CHANGE,
    CrossEntropy,
    Score,
    SearchSpace,
    TuneSettings,
    reachable_joint_poses,
    scaled_keyframes,
    tune,
    tuned_gait_header,
    tuned_keys,
    write_tuned_gait,
)
from watschel_sim.walk import EPISODE_S, Perturbation, perturbed_twin, walk

CLI = [sys.executable, "-m", "watschel_sim.cli"]
TUNED = ROOT / "config" / "gaits" / "paper_tuned.yaml"


def test_scaled_keyframes_and_reachability():
    g, geo = load_gait("paper"), load_geometry()
    keys = tuned_keys(g)
    assert "stand_up" not in keys and "stand_down" not in keys and "lean_left" in keys
    same = scaled_keyframes(g, keys, NO_CHANGE)
    assert all(np.array_equal(same[k], g.keyframes[k]) for k in g.keyframes)
    kf = scaled_keyframes(g, keys, (0.9, 0.8, 0.002))
    p, q = g.keyframes["lean_left"], kf["lean_left"]
    assert q == pytest.approx([p[0] + 0.002, p[1] * 0.9, p[2] * 0.8, p[3] * 0.8])
    assert np.array_equal(kf["stand_up"], g.keyframes["stand_up"])  # not searched
    poses = reachable_joint_poses(kf, geo)
    names = list(kf)
    assert np.allclose(np.array([poses[n] for n in names]), inverse(np.array([kf[n] for n in names]), geo))
    # leaning 15 % more stretches the right leg past l11 + l12 (lean_left): rejected, not clamped
    far = scaled_keyframes(g, keys, (1.15, 1.0, 0.0))
    with pytest.raises(UnreachableError):
        inverse(np.array(list(far.values())), geo)
    assert reachable_joint_poses(far, geo) is None
    # lowering the hip 1 mm folds the right leg of slide_back_first past delta11 >= -pi/4: also rejected
    assert reachable_joint_poses(scaled_keyframes(g, keys, (0.9, 0.8, -0.001)), geo) is None


@pytest.fixture(scope="module")
def quick_search(tmp_path_factory):
    path = tmp_path_factory.mktemp("g") / "paper.yaml"
    shutil.copy(ROOT / "config" / "gaits" / "paper.yaml", path)
    # a box where about half the draws are out of reach (alpha > ~1.03 or steps > ~1.05 are unreachable)
    # generation 0: the two seeds (sim and real timing, keyframes unchanged) and one draw from the box
    st = TuneSettings(gait=str(path), generations=2, population=3, elite=1, episode_s=1.0, check_s=1.0, workers=2,
                      amplitudes=True, alpha_scale=(0.8, 1.15), step_scale=(0.8, 1.2), seed=3)
    return path, st, tune(st, progress=False)


def test_amplitude_search_rejects_unreachable_and_is_deterministic(quick_search):
    path, st, res = quick_search
    geo = load_geometry()
    assert res.rejected_unreachable > 0
    assert res.evaluated >= 2 and [h.candidates for h in res.history] == [3, 3]
    am = res.amplitudes
    assert 0.8 <= am["alpha_scale"] <= 1.15 and 0.8 <= am["step_scale"] <= 1.2
    assert -0.005 <= am["hip_z_offset"] <= 0.005
    kf = {k: np.array(v) for k, v in res.keyframes.items()}
    g = load_gait(path)
    expect = scaled_keyframes(g, tuned_keys(g), (am["alpha_scale"], am["step_scale"], am["hip_z_offset"]))
    assert all(np.allclose(kf[k], expect[k]) for k in expect)
    inverse(np.array(list(kf.values())), geo)  # the chosen keyframes are reachable as they are
    again = tune(dataclasses.replace(st, workers=1), progress=False)
    for key in ("durations", "amplitudes", "score", "rejected_unreachable", "keyframes", "history", "checked"):
        assert getattr(again, key) == getattr(res, key), key


def test_tuned_gait_file_is_new_loads_and_records_the_search(quick_search, tmp_path):
    path, st, res = quick_search
    before = path.read_text()
    out = write_tuned_gait(tmp_path / "quick_tuned.yaml", res, "sim")
    assert path.read_text() == before  # the source gait is untouched
    g, src = load_gait(out), load_gait(path)
    assert g.name == "quick_tuned" and g.start == src.start and g.cycle == src.cycle and g.cycles == src.cycles
    assert g.profiles["sim"] == pytest.approx(res.durations) and g.profiles["real"] == src.profiles["real"]
    assert np.array_equal(g.keyframes["stand_up"], src.keyframes["stand_up"])
    for k, v in res.keyframes.items():
        assert g.keyframes[k] == pytest.approx(v, abs=1e-6), k
    text = out.read_text()
    assert text.startswith("# quick_tuned: derived from paper.yaml") and "unreachable ones were rejected" in text
    t = g.raw["profiles"]["sim"]["tuning"]
    assert t["amplitudes"] == pytest.approx(res.amplitudes)
    assert t["rejected_unreachable"] == res.rejected_unreachable
    assert t["score_m"] == pytest.approx(res.score.score_m, abs=1e-5)
    assert list(t["distances_m"]) == res.perturbations
    with pytest.raises(ValueError, match="new file"):
        write_tuned_gait(path, res)
    timing_only = dataclasses.replace(res, amplitudes=None)
    with pytest.raises(ValueError, match="no amplitudes"):
        tuned_gait_header(timing_only, "x")


def test_cross_entropy_is_a_pure_ask_tell_optimizer():
    """The optimizer alone, on a made-up score (no twin, no process, no file): it finds the optimum, the
    same one for the same seed."""
    st = TuneSettings(generations=15, population=16, elite=4, seed=4)
    space = SearchSpace.of(load_gait("paper"), st)
    target = np.linspace(0.05, 0.3, space.nd)

    def search():
        ce = CrossEntropy(space, st, space.seeds(("sim", "real")), space.reachable)
        for _ in range(st.generations):
            cands = ce.ask()
            ce.tell(cands, [Score.of([(-float(np.abs(np.log(c / target)).sum()), False)]) for c in cands])
        return ce

    a, b = search(), search()
    assert a.ranked()[0] == b.ranked()[0] and a.history == b.history
    best = np.array(a.ranked()[0][0])
    assert np.all(np.abs(np.log(best / target)) < 0.1), best  # within 10 %: 1 ms rounding, the 50 ms floor
    assert [h.candidates for h in a.history] == [16] * 15 and a.rejected == 0
    assert a.history[-1].best_score_m >= a.history[0].best_score_m
    assert multiprocessing.active_children() == []


def test_amplitude_search_rejections(tmp_path):
    with pytest.raises(ValueError, match="no candidate of generation 0 is reachable"):
        tune(TuneSettings(generations=1, population=2, elite=1, episode_s=0.5, check_s=0, workers=1,
                          amplitudes=True, alpha_scale=(1.15, 1.2), step_scale=(1.0, 1.0)), progress=False)
    for kw, word in (({"alpha_scale": (1.2, 0.5)}, "alpha_scale"), ({"step_scale": (0.0, 1.0)}, "step_scale"),
                     ({"hip_z_offset": (0.0, float("nan"))}, "hip_z_offset"), ({"local": -1.0}, "local"),
                     ({"workers": 1.5}, "workers")):
        with pytest.raises(ValueError, match=word):
            TuneSettings(**kw).validate()
    for args, word in ((["--amplitudes", "--alpha-scale", "1.2", "0.5"], "alpha_scale"),
                       (["--out-gait", str(tmp_path / "x.yaml")], "--out-gait needs --amplitudes"),
                       (["--amplitudes", "--local", "5"], "local"),
                       # a worker whose twin cannot be built: one error, not a pool respawning workers forever
                       (["--foot", "steel", "--generations", "1", "--population", "1", "--elite", "1", "--check", "0",
                         "--episode", "0.5"], "unknown foot design 'steel'")):
        p = subprocess.run(CLI + ["tune", "--quiet", "--dry-run"] + args, capture_output=True, text=True, cwd=ROOT,
                           timeout=60)
        assert p.returncode == 2 and word in p.stderr, (args, p.stderr)
    assert not (tmp_path / "x.yaml").exists()


# ---------------------------------------------------------------------- the committed result
needs_tuned = pytest.mark.skipif(not TUNED.exists(), reason="config/gaits/paper_tuned.yaml not written")


@needs_tuned
def test_paper_tuned_walks_at_least_as_far_as_paper_sim():
    tuned = walk(str(TUNED), "sim", duration=EPISODE_S, compare=False).metrics
    paper = walk("paper", "sim", duration=EPISODE_S, compare=False).metrics
    assert not tuned["fell"] and not tuned["blew_up"]
    assert tuned["distance_m"] >= paper["distance_m"], (tuned["distance_m"], paper["distance_m"])
    # The record (nominal 79.7 mm, continuous servo targets) is what the twin it was tuned in did, with the
    # knees to -x. With the knees to +x (the authors' sign, docs/walk.md "The knees forward") that twin walks
    # it 56.4 mm (measured): not retuned, so only what still holds is checked: it beats paper's continuous run.
    recorded = walk(str(TUNED), "sim", duration=EPISODE_S, twin=perturbed_twin(targets="continuous"), compare=False)
    paper_continuous = walk("paper", "sim", duration=EPISODE_S, twin=perturbed_twin(targets="continuous"),
                            compare=False)
    assert recorded.metrics["distance_m"] >= paper_continuous.metrics["distance_m"] > 0
    # paper.yaml is the source, its keyframes unchanged where the search did not touch them
    g, src = load_gait(TUNED), load_gait("paper")
    assert np.array_equal(g.keyframes["stand_up"], src.keyframes["stand_up"])
    assert TUNED.read_text().startswith("# paper_tuned: derived from paper.yaml")
    g.joint_poses()  # reachable


@needs_tuned
def test_paper_tuned_does_not_fall_in_30_s():
    # With the knees to +x it turns (y drift +180 mm) and ends 18.1 mm ahead (measured; 405.9 mm with the
    # knees to -x, where it was tuned): it does not fall and ends ahead of its start.
    m = walk(str(TUNED), "sim", duration=30.0, compare=False).metrics
    assert not m["fell"] and not m["blew_up"] and m["distance_m"] > 0, m["distance_m"]


@needs_tuned
def test_paper_tuned_is_robust_as_recorded():
    t = load_gait(TUNED).raw["profiles"]["sim"]["tuning"]
    for p in [Perturbation(**{k: f}) for k in ("friction", "mass", "servo_speed") for f in (0.9, 1.1)]:
        m = walk(str(TUNED), "sim", duration=EPISODE_S, perturbation=p, compare=False).metrics  # the frames twin
        assert not m["fell"] and m["distance_m"] > 0, (p.label, m["distance_m"])
        # the record's twin (continuous targets) had the knees to -x; with them to +x it is not retuned: it must
        # still stand and walk forward under every perturbation of the record (docs/walk.md "The knees forward")
        twin = perturbed_twin(perturbation=p, targets="continuous")
        c = walk(str(TUNED), "sim", duration=EPISODE_S, twin=twin, perturbation=p, compare=False).metrics
        assert p.label in t["distances_m"] and not c["fell"] and c["distance_m"] > 0, (p.label, c["distance_m"])
