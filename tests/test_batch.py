"""Episodes as batched native rollouts (watschel_sim.batch) against the sequential Twin and the per-step
Python loop (Twin(stepping="python")): the same gCoM to 1e-9 m (in fact to the bit), the same fall and
blow-up at the same step, the same results on 1 and 2 native threads, and sizes checked before anything
is allocated. Real MuJoCo physics throughout."""
import dataclasses
import math
import shutil

import numpy as np
import pytest

from conftest import ROOT
from watschel_keyframes.gait import load_gait
from watschel_sim import tune as tune_module
from watschel_sim.batch import Episode, Outcome, batch_bytes, run_batch, tune_episodes
from watschel_sim.tune import TuneSettings, default_perturbations, tune
from watschel_sim.twin import Twin
from watschel_sim.walk import gait_sequences, perturbed_twin, play_chunks

GCOM_TOL = 1e-9   # m, the bound; the paths agree to the bit
COLUMNS = ("time", "target", "ctrl", "joints", "joint_vel", "hinges", "gcom", "com_z", "base_pos", "base_quat",
           "contacts", "torque", "clearance")
GAIT = load_gait("paper")


def episode(twin, seconds, profile="sim", stop_on_fall=True):
    seqs, plan = gait_sequences(twin, GAIT, profile, duration=seconds)
    return Episode(twin, seqs, plan.seconds, stop_on_fall=stop_on_fall)


def sequential(ep, stepping="native"):
    ep.twin.stepping = stepping
    try:
        return play_chunks(ep.twin, ep.seqs, ep.seconds, ep.stop_on_fall, ep.chunk)
    finally:
        ep.twin.stepping = "native"


def assert_same_run(a, b):
    for k in COLUMNS:
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert (a.fell, a.fall_time, a.blew_up, a.message) == (b.fell, b.fall_time, b.blew_up, b.message)


@pytest.fixture(scope="module")
def robust_set():
    """The tuner's seven twins (nominal; friction, mass, servo speed x0.9 / x1.1), one 5 s episode each,
    played by the sequential Twin and by the per-step Python loop."""
    eps = [episode(perturbed_twin(None, p), 5.0) for p in default_perturbations()]
    return eps, [sequential(e) for e in eps], [sequential(e, "python") for e in eps]


def test_python_loop_equals_the_chunked_rollout(robust_set):
    eps, native, python = robust_set
    for a, b in zip(native, python):
        assert np.abs(a.gcom - b.gcom).max() <= GCOM_TOL
        assert_same_run(a, b)
    # they walk, and the perturbations change the walk: the comparison is not of identical episodes
    dist = [r.gcom[-1, 0] - r.gcom[0, 0] for r in native]
    assert min(dist) > 0.02 and len(set(dist)) == len(dist) and not any(r.fell for r in native)


def test_batch_equals_the_twin_and_the_python_loop_on_every_twin(robust_set):
    eps, native, python = robust_set
    outs = run_batch(eps, nthread=2)
    runs = run_batch(eps, nthread=1, record="full", window=97)   # windows across the 250-step chunks
    for out, run, a, b in zip(outs, runs, native, python):
        assert out == Outcome.of(a) and out.steps == 5000 and not out.fell
        assert abs(out.distance_m - float(b.gcom[-1, 0] - b.gcom[0, 0])) <= GCOM_TOL
        assert np.abs(run.gcom - b.gcom).max() <= GCOM_TOL
        assert_same_run(run, a)
    # the episodes' twins are left standing, ready for the sequential path again
    assert_same_run(sequential(eps[0]), native[0])


def test_native_threads_do_not_change_the_results(robust_set):
    eps = robust_set[0][:4]
    one, two = run_batch(eps, nthread=1, window=500), run_batch(eps, nthread=2, window=500)
    assert one == two


def test_falls_and_blow_ups_at_the_same_step():
    fast = Twin()
    fast.servo = fast.servo.replace(speed=math.radians(400))   # the sim profile falls at 400 deg/s (docs/sim.md)
    wild = Twin()
    wild.servo = wild.servo.replace(kp=1e5, kv=0.0, torque=100.0)   # far outside the plausible range: blows up
    eps = [episode(fast, 5.0), episode(fast, 5.0, stop_on_fall=False), episode(wild, 2.0),
           episode(Twin(), 30.0, profile="real")]   # 30 s: consecutive sequences, each a PLAY on the next frame
    seq = [sequential(e) for e in eps]
    assert seq[0].fell and not seq[0].blew_up and len(seq[0].time) < 5000   # ended with its chunk
    assert seq[1].fell and len(seq[1].time) == 5000
    assert seq[2].blew_up and "blow-up" in seq[2].message and len(seq[2].time) < 250
    assert not seq[3].fell and len(seq[3].time) == 30000 and len(eps[3].seqs) >= 2
    for window in (250, 61):
        outs = run_batch(eps, nthread=2, window=window)
        runs = run_batch(eps, nthread=2, record="full", window=window)
        for out, run, s in zip(outs, runs, seq):
            assert out == Outcome.of(s)
            assert_same_run(run, s)
    assert_same_run(sequential(eps[2], "python"), seq[2])   # the Python loop stops where the rollout does


def test_a_warning_the_twin_goes_on_after_replays_the_episode(monkeypatch):
    """MuJoCo warnings other than bad qpos/qvel/qacc stop a batched rollout but not Twin.advance, which goes on
    from the next chunk: such an episode is replayed sequentially. A NaN control in the plan raises one
    (mjWARN_BADCTRL; the real plans are finite, so the plan is corrupted here)."""
    import watschel_sim.batch as batch
    plan = batch._plan

    def corrupted(ep, full):
        p = plan(ep, full)
        p.ctrl[300, 0] = np.nan
        return p

    ep = episode(Twin(), 1.0)
    want = Outcome.of(sequential(ep))
    monkeypatch.setattr(batch, "_plan", corrupted)
    assert run_batch([ep]) == [want]
    monkeypatch.undo()
    assert run_batch([ep]) == [want]


def test_feedback_closes_the_loop_on_the_python_path():
    seq = GAIT.joint_sequence("sim")
    open_loop = Twin().play(seq, duration=1.0)
    twin = Twin(stepping="python")
    calls = []

    def same(tw, k, ctrl):
        calls.append(k)
        assert tw is twin and ctrl.shape == (tw.model.nu,)
        return ctrl

    twin.reset()
    twin.start(seq)
    runs = [twin.advance(0.25, feedback=same) for _ in range(4)]
    assert calls == list(range(250)) * 4
    assert np.array_equal(np.concatenate([r.gcom for r in runs]), open_loop.gcom)

    def lean(tw, k, ctrl):   # a closed loop that reads the live state: hips follow the hip bar's roll
        roll = 2 * math.atan2(tw.data.qpos[4], tw.data.qpos[3])
        return ctrl + np.array([0.05, 0.0, 0.05, 0.0]) * np.sign(roll)

    twin.reset()
    twin.start(seq)
    bent = twin.advance(1.0, feedback=lean)
    assert np.abs(bent.ctrl - open_loop.ctrl).max() == pytest.approx(0.05)   # Run.ctrl: what was applied
    assert np.abs(bent.gcom - open_loop.gcom).max() > 1e-4
    with pytest.raises(ValueError, match="feedback needs stepping='python'"):
        Twin().advance(0.1, feedback=same)
    with pytest.raises(ValueError, match="feedback must return 4 finite"):
        twin.advance(0.1, feedback=lambda tw, k, c: np.full(4, np.nan))
    with pytest.raises(ValueError, match="stepping must be one of"):
        Twin(stepping="fast")


def test_sizes_and_settings_are_checked_before_anything_is_built():
    twin = Twin()
    ep = episode(twin, 5.0)
    need = batch_bytes([ep] * 64)
    assert 64 * 5000 * 32 < need < 64 * 5000 * 2000
    with pytest.raises(ValueError, match=r"64 episodes \(320 s of sim time\) with record='outcome' need about "
                                         r"\d+ MB, more than max_bytes = 1 MB"):
        run_batch([ep] * 64, max_bytes=1e6)
    # a day of 600 s episodes: refused at once, not allocated
    with pytest.raises(ValueError, match="more than max_bytes"):
        run_batch([dataclasses.replace(ep, seconds=600.0)] * 10_000)
    with pytest.raises(ValueError, match="or record='outcome'"):
        run_batch([dataclasses.replace(ep, seconds=600.0)] * 20, record="full")
    for kw, word in (({"nthread": 0}, "nthread"), ({"nthread": 1.5}, "nthread"), ({"nthread": 10**6}, "nthread"),
                     ({"record": "all"}, "record"), ({"window": 0}, "window"), ({"max_bytes": math.nan}, "max_bytes")):
        with pytest.raises(ValueError, match=word):
            run_batch([ep], **kw)
    for eps, word in (([], "non-empty list"), ([ep.seqs], "non-empty list of Episode"),
                      ([dataclasses.replace(ep, seconds=601.0)], "episode 0 seconds"),
                      ([dataclasses.replace(ep, seconds=math.inf)], "episode 0 seconds")):
        with pytest.raises(ValueError, match=word):
            run_batch(eps)


def test_tune_episodes_is_the_batched_tune_episode():
    perts = default_perturbations()[:3]
    tune_module._W.clear()
    tune_module._init_worker(str(ROOT / "config" / "gaits" / "paper.yaml"), None, perts)
    w = dict(tune_module._W)
    try:
        slow = dict(GAIT.durations("sim"), slide_back_first=0.3)
        poses = {k: v * 0.9 for k, v in w["poses"].items()}   # a candidate's own joint poses
        tasks = [(GAIT.durations("sim"), None, 0, 1.0), (slow, None, 2, 1.5), (GAIT.durations("real"), poses, 1, 1.0)]
        want = [tune_module._episode(t) for t in tasks]
    finally:
        tune_module._W.clear()
    got = tune_episodes(tasks, w["gait"], w["twins"], w["poses"], nthread=2, group=2)
    assert got == want and len({d for d, _ in got}) == 3


def test_tune_gives_the_same_result_on_both_backends(tmp_path):
    path = tmp_path / "g.yaml"
    shutil.copy(ROOT / "config" / "gaits" / "paper.yaml", path)
    st = TuneSettings(gait=str(path), generations=1, population=2, elite=1, episode_s=1.0, check_s=1.0, workers=1)
    batch = tune(st, progress=False)
    pool = tune(dataclasses.replace(st, backend="pool"), progress=False)
    assert st.backend == "batch"
    assert (batch.durations, batch.score, batch.history, batch.checked) == \
        (pool.durations, pool.score, pool.history, pool.checked)
    with pytest.raises(ValueError, match="'backend' must be one of"):
        dataclasses.replace(st, backend="threads").validate()
