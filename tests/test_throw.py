"""The lean-throw map `watschel-sim throw` (watschel_sim.throw, docs/walk.md "The lean-throw map"): measured on
real twins (foot tpu_mat, the default), a few episodes of about 2.5-3.5 s of sim each (about 0.1 s wall)."""
import json
import math
import subprocess
import sys

import pytest

from conftest import ROOT
from watschel_sim.cli import main
from watschel_sim.episodes import load_robustness
from watschel_sim.throw import COLUMNS, summarize, throw_episode, throw_map
from watschel_sim.walk import Perturbation, perturbed_twin, sweep_servo

C = load_robustness().constraints   # reach >= 0.8, clearance >= 2 mm, 2 servo frames (40 ms)


def _one(rows, **key):
    (row,) = [r for r in rows if all(r[k] == v for k, v in key.items())]
    return row


def test_50_deg_s_no_lean_lifts_the_foot():
    """At the paper's 50 deg/s no throw, however short, amplitude and timing, lifts the foot 2 mm (nor falls)."""
    rows = throw_map([50], [0.15, 0.3], [1.0, 1.6], ["pure", "from_stand"])
    assert len(rows) == 8 and not any(r["skipped"] for r in rows)
    assert all(r["clearance_m"] < C.clearance_min_m for r in rows), [r["clearance_m"] for r in rows]
    assert max(r["clearance_m"] for r in rows) < 0.5e-3      # measured: at most -0.1 mm (the soft contact)
    assert not any(r["fell"] or r["ok"] for r in rows)
    assert all(r["reach"] > 0.7 for r in rows)              # slow: the joints do arrive
    assert "no throw lifts 2 mm" in summarize(rows)["50"]["verdict"]


def test_200_deg_s_a_pure_lean_reaches_and_lifts_without_a_fall():
    rows = throw_map([200], [0.2, 0.25], [1.0, 1.6, 2.0], ["pure"])
    ok = [r for r in rows if r["ok"]]
    assert ok, [(r["alpha_rad"], r["factor"], r["reach"], r["clearance_m"], r["fell"]) for r in rows]
    for r in ok:
        assert r["reach"] >= C.reach_min and r["clearance_m"] >= C.clearance_min_m and not r["fell"]
    # The lift is the body thrown past the commanded roll: the lifting throws overshoot it, a throw twice as long as
    # the servo needs (factor 2) arrives (reach >= 0.8) without overshoot and lifts less than 2 mm.
    for r in ok:
        assert r["roll_peak_rad"] > r["roll_commanded_rad"] + 0.05
    for a in (0.2, 0.25):
        slow, fast = _one(rows, alpha_rad=a, factor=2.0), _one(rows, alpha_rad=a, factor=1.0)
        assert slow["reach"] >= C.reach_min and slow["clearance_m"] < C.clearance_min_m and not slow["fell"]
        assert abs(slow["roll_peak_rad"] - slow["roll_commanded_rad"]) < 0.05
        assert fast["reach"] < slow["reach"] and fast["clearance_m"] > slow["clearance_m"]
    assert _one(rows, alpha_rad=0.25, factor=1.0)["fell"]     # 0.25 rad thrown in 105 ms: the twin falls over
    # 0.3 rad in 183 ms reaches and "lifts" 60 mm: the robot tips over onto its right side; that is no lift
    over = throw_episode(perturbed_twin(None, Perturbation(), servo=sweep_servo(200)), 200, 0.3, 1.3, "pure")
    assert over["fell"] and over["reach"] >= C.reach_min and over["clearance_m"] > 0.02 and not over["ok"]
    s = summarize(rows + [over])["200"]
    assert s["best_is_ok"] and s["best"]["ok"] and s["best"]["clearance_m"] == max(r["clearance_m"] for r in ok)
    assert s["verdict"].startswith(f"200 deg/s: {len(ok)} of 7 throws lift") and s["fell"] == 2


def test_drag_lifts_less_than_the_pure_lean():
    """Moving the unloaded foot 2 cm in the throw (a paper-style lean keyframe) lengthens the move: at the same
    speed, amplitude and timing factor the drag lifts less (measured 4.8 mm pure vs 0.0 mm drag at 100 deg/s)."""
    rows = throw_map([100, 200], [0.15], [1.0, 1.3], ["pure", "drag"])
    for s, k in ((100, 1.0), (200, 1.3)):
        pure, drag = (_one(rows, servo_speed_deg_s=s, factor=k, variant=v) for v in ("pure", "drag"))
        assert pure["clearance_m"] >= C.clearance_min_m and not pure["fell"]
        assert drag["clearance_m"] < pure["clearance_m"] - 1e-3 and drag["clearance_m"] < C.clearance_min_m
        assert drag["travel_rad"] > pure["travel_rad"] and drag["segment_s"] > pure["segment_s"]


def test_segment_time_reach_and_unreachable_rows():
    rows = throw_map([600, 100], [0.1, 0.3], [1.0, 2.0], ["pure", "drag"])
    assert [(r["servo_speed_deg_s"], r["alpha_rad"], r["factor"], r["variant"]) for r in rows][:4] == [
        (600, 0.1, 1.0, "pure"), (600, 0.1, 1.0, "drag"), (600, 0.1, 2.0, "pure"), (600, 0.1, 2.0, "drag")]
    for r in rows:
        if r["skipped"]:
            # the drag's left lean puts the left foot 1 cm behind a short leg: the IK refuses it, nothing is clamped
            assert r["variant"] == "drag" and r["alpha_rad"] == 0.3 and "unreachable" in r["skipped"]
            assert "leg 2 (left)" in r["skipped"] and all(r[k] is None for k in ("reach", "clearance_m", "segment_s"))
            assert not r["ok"]
            continue
        want = max(C.min_segment_s, round(r["factor"] * r["travel_rad"] / math.radians(r["servo_speed_deg_s"]), 3))
        assert r["segment_s"] == want
        assert r["roll_commanded_rad"] == pytest.approx(r["alpha_rad"], abs=1e-9)   # the grid IK meets l_i exactly
    assert sum(bool(r["skipped"]) for r in rows) == 4
    assert _one(rows, servo_speed_deg_s=600, alpha_rad=0.1, factor=1.0, variant="pure")["segment_s"] == C.min_segment_s
    quick = _one(rows, servo_speed_deg_s=600, alpha_rad=0.1, factor=1.0, variant="pure")
    slow = _one(rows, servo_speed_deg_s=100, alpha_rad=0.3, factor=2.0, variant="pure")
    assert quick["reach"] < 0.3 < C.reach_min <= slow["reach"]   # 40 ms: the joints have barely left; 0.45 s: arrived


def test_a_reused_twin_gives_the_row_of_a_fresh_one():
    row = throw_map([200], [0.2], [1.6], ["pure"])[0]
    fresh = throw_episode(perturbed_twin(None, Perturbation(), servo=sweep_servo(200)), 200, 0.2, 1.6, "pure")
    assert fresh == row
    twin = perturbed_twin(None, Perturbation(), servo=sweep_servo(200))
    throw_episode(twin, 200, 0.3, 1.0, "pure")             # a fall first
    assert throw_episode(twin, 200, 0.2, 1.6, "pure") == row


def test_library_rejections():
    for kwargs, word in (({"speeds": [700]}, "speeds must be in"), ({"alphas": [0.0]}, "alphas must be in (0, 1.5708)"),
                         ({"alphas": [math.pi / 2]}, "alphas must be in"), ({"factors": [0]}, "factors must be in (0, 10]"),
                         ({"variants": ["hop"]}, "variants must be some of pure, drag, from_stand"),
                         ({"speeds": [100] * 21}, "speeds must hold 1 to 20 values"), ({"alphas": []}, "1 to 20"),
                         ({"factors": [1.0, 1.0]}, "factors 1.0 is given twice"), ({"hold_s": 0}, "hold_s must be in"),
                         ({"speeds": list(range(50, 70)), "alphas": [0.1 * i for i in range(1, 11)],
                           "factors": list(range(1, 11))}, "more than 2000")):
        with pytest.raises(ValueError) as e:
            throw_map(**kwargs)
        assert word in str(e.value), (kwargs, str(e.value))


def _cli(capsys, *args):
    try:
        rc = main(["throw", "--quiet", *args])
    except SystemExit as e:   # argparse's own errors
        rc = e.code
    return rc, capsys.readouterr()


def test_cli_rejections(tmp_path, capsys):
    out = ["--out", str(tmp_path / "o")]
    for args, word in ((["--speeds", "20"], "argument --speeds: must be in [0.872665, 10.472] rad/s ([50, 600] deg/s)"),
                       (["--speeds", "600.1"], "argument --speeds: must be in"),
                       (["--speeds", "nan"], "argument --speeds: must be a finite number > 0 deg/s"),
                       (["--speeds", ",".join(["100"] * 21)], "argument --speeds: must hold 1 to 20 values"),
                       (["--alphas", "0"], "argument --alphas: must be in (0, 1.5708) rad"),
                       (["--alphas", "1.6"], "argument --alphas: must be in (0, 1.5708) rad"),
                       (["--alphas", "x"], "argument --alphas: must be a number in (0, 1.5708) rad"),
                       (["--factors", "-1"], "argument --factors: must be > 0"),
                       (["--factors", "11"], "argument --factors: must be in (0, 10]"),
                       (["--variants", "pure,hop"], "argument --variants: must be some of pure, drag, from_stand"),
                       (["--variants", "pure,pure"], "argument --variants: 'pure' is given twice"),
                       (["--foot", "nope"], "argument --foot:"),
                       (["--out", "/proc/x"], "argument --out: cannot write into /proc/x")):
        rc, cap = _cli(capsys, *(out if "--out" not in args else []), *args)
        lines = cap.err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and word in lines[0] and lines[0].startswith("watschel-sim throw: error: "), \
            (args, cap.err)
        assert cap.out == ""
    assert not (tmp_path / "o" / "throw.csv").exists()


def test_cli_writes_csv_summary_and_figure(tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "t"
    p = subprocess.run([sys.executable, "-m", "watschel_sim.cli", "throw", "--speeds", "200", "--alphas", "0.25,0.3",
                        "--factors", "1.6", "--variants", "pure,drag", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "### 200 deg/s, foot tpu_mat" in p.stdout and "| pure | 0.25 rad | 1.6 | 168 ms | 0.81 |" in p.stdout
    assert "skipped: unreachable" in p.stdout
    lines = (out / "throw.csv").read_text().splitlines()
    assert lines[0] == ",".join(COLUMNS) and len(lines) == 1 + 4
    s = json.loads((out / "summary.json").read_text())
    best = s["per_speed"]["200"]["best"]
    assert s["per_speed"]["200"]["best_is_ok"] and best["variant"] == "pure" and best["alpha_rad"] == 0.25
    assert best["clearance_m"] >= C.clearance_min_m and s["constraints"]["reach_min"] == C.reach_min
    img = imageio.imread(out / "fig_throw.png")
    assert img.shape[0] > 200 and img.std() > 5
