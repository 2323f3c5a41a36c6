"""`watschel-sim sweep` on this machine (the grid, its checks, results.csv, heat maps) and the local executor
(watschel_sim.executor.LocalExecutor: order, errors). The Ray side is tests/test_ray.py."""
import csv
import math
import multiprocessing
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from watschel_keyframes.gait import gait_path, load_gait
from watschel_sim.cli import main
from watschel_sim.executor import LocalExecutor, check_address
from watschel_sim.sweep import AXES, COLUMNS, MAX_POINTS, METRICS, make_grid, scaled_profile, sweep_point, sweep_tasks
from watschel_sim.tune import _episode, _init_worker
from watschel_sim.walk import Perturbation, sweep_servo, walk

CLI = [sys.executable, "-m", "watschel_sim.cli"]
GRID = ["--feet", "tpu_mat,pla_table", "--servo-speeds", "50,100", "--timing-scale", "0.8,1", "--duration", "1"]


def refused(args, capsys) -> str:
    """The one-line error of `watschel-sim ARGS` run in this process (exit 2, no traceback), else AssertionError."""
    try:
        code = main(args)
    except SystemExit as e:   # argparse's own errors
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, (args, code, err)
    return err


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_executor_local_order_and_errors():
    items = [3000, 5, 2000, 1, 700, 10]           # tasks of very different lengths
    for workers, here in ((1, True), (1, False), (2, False)):
        with LocalExecutor(workers, in_process=here) as ex:
            assert (ex.pool is None) == here
            got = []
            assert ex.map(math.factorial, items, on_result=lambda i, r: got.append(i)) == [math.factorial(x)
                                                                                           for x in items]
            assert got == list(range(len(items)))
            with pytest.raises(ValueError) as e:       # the task's own error, type and message, one line
                ex.map(math.sqrt, [4.0, -1.0, 9.0])
            assert str(e.value) == "math domain error"
    assert multiprocessing.active_children() == []


def test_executor_setup_error_is_raised_by_the_first_task():
    """A worker setup that fails (the tuner's twins of an unknown foot): one error, not a pool respawning workers."""
    setup = (_init_worker, (str(gait_path("paper")), "steel", [Perturbation()]))
    for workers, here in ((1, True), (1, False), (2, False)):
        with pytest.raises(ValueError, match="unknown foot design 'steel'"), LocalExecutor(workers, setup, here) as ex:
            ex.map(_episode, [({}, None, 0, 0.5)] * 3)
    assert multiprocessing.active_children() == []


def test_ray_address_format():
    assert check_address("head.lan:6379") == "head.lan:6379" and check_address("10.0.0.2:10001") == "10.0.0.2:10001"
    for bad in ("head", "head:", ":6379", "head:0", "head:65536", "head:63 79", "ray://head:10001", "he ad:1"):
        with pytest.raises(ValueError, match="must be HOST:PORT"):
            check_address(bad)


def test_grid_points_and_tasks():
    g = make_grid({"foot": ["pla_table", "tpu_mat"], "timing_scale": [0.5, 1.0, 2.0], "friction": [0.9, 1.1]})
    assert g.size == 12 and g.varying() == ["foot", "timing_scale", "friction"]
    pts = g.points()
    assert len(pts) == 12 and len({tuple(p.values()) for p in pts}) == 12
    assert pts[0] == {"foot": "pla_table", "servo_speed_deg_s": 50.0, "timing_scale": 0.5, "friction": 0.9}
    assert pts[1]["friction"] == 1.1 and pts[2]["timing_scale"] == 1.0   # the last axis fastest
    gait = load_gait("paper")
    tasks = sweep_tasks(gait, "sim", g, 2.0)
    g2, name, p, duration, base = tasks[0]
    assert name == "sim_x0.5" and duration == 2.0 and base == "sim" and p == pts[0]
    sim = gait.durations("sim")
    assert g2.durations(name) == {k: round(v * 0.5, 3) for k, v in sim.items()}
    assert tasks[2][0].durations(tasks[2][1]) == sim and tasks[2][1] == "sim"   # scale 1: the profile itself
    with pytest.raises(ValueError, match="--timing-scale: 0.1 makes segment"):
        scaled_profile(gait.with_profile("tiny", dict(sim, lean_right_first=0.004)), "tiny", 0.1)


def test_sweep_point_is_the_walk_of_its_point():
    g = make_grid({"servo_speed_deg_s": [100.0], "timing_scale": [1.2], "friction": [0.9]})
    task = sweep_tasks(load_gait("paper"), "sim", g, 1.0)[0]
    row = sweep_point(task)
    assert list(row) == list(COLUMNS)
    gait, name = task[0], task[1]
    m = walk(gait, name, foot=row["foot"], duration=1.0, compare=False, servo=sweep_servo(100.0),
             perturbation=Perturbation(friction=0.9)).metrics
    assert row["distance_m"] == m["distance_m"] and row["single_support_fraction"] == m["single_support_fraction"]
    assert row["keyframe_reach_min"] == m["keyframe_reach"]["min"] and row["profile"] == "sim"
    assert sweep_point(task) == row   # no randomness: the same row again


def test_sweep_cli_csv_plots_and_workers(tmp_path):
    one, two = tmp_path / "w1", tmp_path / "w2"
    assert main(["sweep", *GRID, "--workers", "1", "--out", str(one), "--quiet"]) == 0
    assert main(["sweep", *GRID, "--workers", "2", "--out", str(two), "--quiet", "--no-plots"]) == 0
    assert (one / "results.csv").read_bytes() == (two / "results.csv").read_bytes()
    rows = read_csv(one / "results.csv")
    assert len(rows) == 8 and list(rows[0]) == list(COLUMNS)
    assert [(r["foot"], float(r["servo_speed_deg_s"]), float(r["timing_scale"])) for r in rows] == [
        (f, v, s) for f in ("tpu_mat", "pla_table") for v in (50.0, 100.0) for s in (0.8, 1.0)]
    assert {r["friction"] for r in rows} == {"1.0"} and {r["duration_s"] for r in rows} == {"1.0"}
    assert len({r["distance_m"] for r in rows}) == 8   # every point its own episode
    import matplotlib.image as mpimg

    for m in METRICS:
        img = mpimg.imread(one / f"heatmap_{m}.png")
        assert img.shape[0] > 200 and np.std(img[..., :3]) > 0.05, m
    assert not list(two.glob("*.png"))


def test_sweep_grid_file(tmp_path):
    f = tmp_path / "grid.yaml"
    f.write_text("feet: [tpu_table]\nservo_speeds: [60]\ntiming_scale: [1.0]\nfriction: [0.5, 2.0]\n")
    assert main(["sweep", "--grid", str(f), "--duration", "0.5", "--out", str(tmp_path / "o"), "--quiet",
                 "--heatmap", "friction,foot"]) == 0
    rows = read_csv(tmp_path / "o" / "results.csv")
    assert [(r["foot"], r["servo_speed_deg_s"], r["friction"]) for r in rows] == [("tpu_table", "60.0", "0.5"),
                                                                                  ("tpu_table", "60.0", "2.0")]


@pytest.mark.parametrize("grid, word", [
    ("feet: [tpu_mat]\nspeed: [50]\n", "unknown key(s) ['speed']"),
    ("feet: []\n", "'feet': an axis needs at least one value"),
    ("feet: tpu_mat\n", "'feet' must be a list"),
    ("feet: [steel]\n", "'feet': unknown foot design 'steel'"),
    ("servo_speeds: [50, 50]\n", "'servo_speeds': 50 listed twice"),
    ("servo_speeds: [700]\n", "'servo_speeds' must be in"),
    ("timing_scale: [0.05]\n", "'timing_scale' must be in [0.1, 10]"),
    ("friction: [.nan]\n", "'friction' must be a finite number"),
    (f"friction: [{', '.join(str(0.05 + i * 0.001) for i in range(150))}]\n"
     f"timing_scale: [{', '.join(str(0.2 + i * 0.01) for i in range(150))}]\n", f"more than {MAX_POINTS}"),
    ("- feet\n", "top level must be a mapping"),
])
def test_sweep_grid_file_rejections(tmp_path, capsys, grid, word):
    f = tmp_path / "grid.yaml"
    f.write_text(grid)
    out = tmp_path / "o"
    assert word in refused(["sweep", "--grid", str(f), "--out", str(out), "--quiet"], capsys)
    assert not out.exists()   # refused before anything ran


def test_sweep_cli_rejections(tmp_path, capsys):
    out = tmp_path / "o"
    for args, word in ((["--feet", "tpu_mat,steel"], "--feet: unknown foot design 'steel'"),
                       (["--feet", "tpu_mat,,pla_table"], "argument --feet: must be a comma-separated list"),
                       (["--servo-speeds", "49"], "--servo-speeds must be in"),
                       (["--timing-scale", "1,1"], "--timing-scale: 1 listed twice"),
                       (["--timing-scale", "11"], "--timing-scale must be in [0.1, 10]"),
                       (["--friction", "0"], "argument --friction: must be > 0, got 0.0"),
                       (["--heatmap", "foot,foot"], "--heatmap: needs two different axes"),
                       (["--heatmap", "foot,speed"], "--heatmap: unknown axis 'speed'"),
                       (["--grid", "g.yaml", "--feet", "tpu_mat"], "--grid: give the axes in the grid file or"),
                       (["--profile", "fast"], "argument --profile:"),
                       (["--duration", "601"], "argument --duration: must be in (0, 600] s"),
                       (["--ray", "head"], "argument --ray: must be HOST:PORT"),
                       (["--ray", "127.0.0.1:1"], "--ray: cannot reach a Ray head at 127.0.0.1:1")):
        assert word in refused(["sweep", "--out", str(out), "--quiet"] + args, capsys), args
    assert not out.exists()
    # the real console script too: one line, exit 2
    p = subprocess.run(CLI + ["sweep", "--out", str(out), "--ray", "127.0.0.1:1"], capture_output=True, text=True,
                       cwd=ROOT, timeout=60)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "cannot reach a Ray head" in p.stderr, p.stderr
    assert set(AXES) == {"foot", "servo_speed_deg_s", "timing_scale", "friction"}


def test_ray_is_imported_only_when_asked_for():
    code = ("import sys, watschel_sim.cli, watschel_sim.executor, watschel_sim.sweep, watschel_sim.tune; "
            "from watschel_sim.cli import build_parser; build_parser(); "
            "print('ray' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == "False", p.stdout + p.stderr
