"""`watschel-sim sensitivity` (watschel_sim.sensitivity, docs/walk.md "The waddle gait"): one unmeasured thing
changed at a time from the nominal twin. Real twins, 5 s episodes of about 0.2 s wall each."""
import json
import subprocess
import sys

import pytest

from conftest import ROOT
from watschel_keyframes.gait import load_gait
from watschel_sim.episodes import load_robustness
from watschel_sim.model import load_servo
from watschel_sim.sensitivity import (
    Change,
    default_changes,
    run_changes,
    servo_changes,
    summarize,
    timing_changes,
)

WADDLE = ROOT / "config" / "gaits" / "waddle.yaml"
C = load_robustness().constraints
CLI = [sys.executable, "-m", "watschel_sim.cli"]


def test_the_change_sets():
    g = load_gait(WADDLE)
    servo = load_servo()
    ch = default_changes(g, "speed_400", servo, feet=["tpu_mat", "tpu_table"], nominal_foot="tpu_mat")
    kinds = [c.kind for c in ch]
    assert kinds.count("servo") == 5 + 2 + 2 + 2 and kinds.count("foot") == 1 and kinds.count("timing") == 14
    assert any(c.servo == (("kp", 2.0),) for c in ch)           # 2/3 of the twin's kp 3
    # a shift below the constraints' 2 servo frames is left out and says why; one within is played
    t = timing_changes(g, "speed_400", [-0.3, 0.005])
    short = [c for c in t if c.shift[0][1] == -0.3]   # every tuned segment is shorter than 0.34 s
    assert short and all("shorter than 2 servo frames" in c.skipped for c in short)
    assert all(not c.skipped for c in t if c.shift[0][1] == 0.005)
    with pytest.raises(ValueError, match="kp must be in"):
        servo_changes(servo, kp=[20.0])                       # outside twin.yaml's plausible 1-10 N m/rad


def test_speed_400_meets_the_constraints_nominally_and_loses_them_with_a_softer_servo():
    """The measured finding of docs/walk.md: nominal met; kp 2 misses the reach; a torque limit of 0.25 N m
    changes nothing (it never binds); a skipped change is reported, not played."""
    changes = [Change("kp 2", "servo", servo=(("kp", 2.0),)), Change("torque 0.25", "servo", servo=(("torque", 0.25),)),
               Change("too short", "timing", shift=(("lean_left", -1.0),), skipped="shorter")]
    rows = run_changes(WADDLE, "speed_400", 400, changes)
    assert [r["change"] for r in rows][1:] == ["kp 2", "torque 0.25", "too short"]
    nominal, soft, torque, skipped = rows
    assert nominal["met"] and nominal["reach_min"] >= C.reach_min and nominal["clearance_min_m"] >= C.clearance_min_m
    assert not soft["met"] and soft["reach_min"] < C.reach_min and not soft["fell"]
    assert torque["met"] and torque["reach_min"] == nominal["reach_min"]
    assert skipped["skipped"] and skipped["distance_m"] is None
    s = summarize(rows)
    assert s["nominal_met"] and s["played"] == 2 and s["kept"] == ["torque 0.25"] and s["lost"] == ["kp 2"]
    assert s["skipped"] == ["too short"]


def test_cli_writes_table_csv_json_png(tmp_path):
    p = subprocess.run(CLI + ["sensitivity", "--gait", "waddle", "--servo-speed", "400", "--kp", "2", "--kv", "0.08",
                              "--deadband", "10", "--torque", "0.15", "--feet", "tpu_table", "--shift-ms", "5",
                              "--workers", "2", "--quiet", "--out", str(tmp_path)],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[1].startswith("| change |") and "5 of 12" not in p.stdout
    assert sum(1 for x in lines if x.startswith("| ") and "---" not in x) == 1 + 1 + 4 + 1 + 7
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert doc["profile"] == "speed_400" and doc["nominal_met"] and doc["played"] == 12
    assert "servo kp 2 N m/rad (nominal 3)" in doc["lost"]
    assert (tmp_path / "sensitivity.csv").read_text().count("\n") == 1 + 13
    import imageio.v2 as imageio
    img = imageio.imread(tmp_path / "fig_sensitivity.png")
    assert img.shape[0] > 300 and img.std() > 5
