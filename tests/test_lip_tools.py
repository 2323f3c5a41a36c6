"""watschel_lip: parameter files, the watschel-lip CLI and Fig. 6, the mapping to Watschel."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from watschel_ik.kinematics import forward
from watschel_lip import paper_table, report
from watschel_lip.config import LipConfigError, from_parameters, load_config
from watschel_lip.lip import plan, time_constant, walk_primitive
from watschel_lip.mapping import MappingError, lean_for_offset, support_sides, to_task_keyframes

PAPER = ROOT / "config/lip_paper.yaml"
KAJITA = ROOT / "config/lip_kajita.yaml"


# --- parameter files ---------------------------------------------------------------------------

def test_paper_config_t_sup_makes_initial_velocity_the_primitive():
    cfg = load_config(PAPER)
    t_c = time_constant(cfg.z_c, cfg.g)
    _, vbar = walk_primitive((cfg.step_x[0], cfg.step_y[0]), 0, cfg.t_sup, t_c)
    # The CoM starts at the phase-0 primitive's start: y offset s_y/2, velocity -v̄y.
    assert cfg.com[1] - cfg.foot[1] == pytest.approx(cfg.step_y[0] / 2)
    assert -vbar[1] == pytest.approx(cfg.com_velocity[1], abs=1e-12)
    assert cfg.com_velocity[1] == -1.33  # the paper's 1.33, mirrored to y left


def test_kajita_config_is_the_textbook_example():
    cfg = load_config(KAJITA)
    assert (cfg.t_sup, cfg.z_c, cfg.a, cfg.b) == (0.8, 0.8, 10.0, 1.0)
    assert cfg.step_x == (0.0, 0.3, 0.3, 0.3, 0.0) and cfg.step_y == (0.2,) * 5


def _write(tmp_path, body):
    f = tmp_path / "lip.yaml"
    f.write_text(body)
    return f


@pytest.mark.parametrize("replace, words", [
    (("t_sup: 0.8", "t_sup: -0.8"), "t_sup must be > 0"),
    (("t_sup: 0.8", "t_sup: .nan"), "'t_sup' must be a finite number"),
    (("z_c: 0.8", "z_c: zero"), "'z_c' must be a finite number"),
    (("a: 10.0", "a: -10.0"), "a must be >= 0"),
    (("step_y: [0.2, 0.2, 0.2, 0.2, 0.2]", "step_y: [0.2, 0.2]"), "'step_y' has 2"),
    (("com: [0.0, 0.0]", "com: [0.0]"), "'com' must be a pair"),
    (("foot: [0.0, 0.0]", "foot: [0.0, x]"), r"'foot'\[1\] must be a finite number"),
    (("hip_z: 0.08", "hip_z: -0.08"), "'mapping.hip_z' must be > 0"),
    (("keyframes_per_phase: 2", "keyframes_per_phase: 0"), "'mapping.keyframes_per_phase' must be an integer >= 1"),
    (("keyframes_per_phase: 2", "keyframes_per_phase: 1.5"), "'mapping.keyframes_per_phase' must be an integer"),
    (("x_scale: 0.0", "x_scale: -1.0"), "'mapping.x_scale' must be >= 0"),
    (("frame_id: \"lip\"", "frame_id: \"lip\"\n    reported: {step_x_modified: [0.0, 1.0]}"),
     "'reported.step_x_modified' has 2 values for 5 steps"),
    (("stop_at_end: true", "stop_at_end: 0"), "'stop_at_end' must be true or false, got 0"),
    (("stop_at_end: true", "stop_at_end: \"no\""), "'stop_at_end' must be true or false, got 'no'"),
    (("stop_at_end: true", "stop_at_end: 1.0"), "'stop_at_end' must be true or false, got 1.0"),
    (("g: 9.81", "gravity: 9.81"), r"unknown parameter\(s\) \['gravity'\]"),
    (("    t_sup: 0.8", "    # t_sup"), r"missing parameter\(s\) \['t_sup'\]"),
])
def test_bad_parameter_files_rejected(tmp_path, replace, words):
    text = KAJITA.read_text()
    assert replace[0] in text
    f = _write(tmp_path, text.replace(replace[0], replace[1], 1))
    with pytest.raises(LipConfigError, match=words) as e:
        load_config(f)
    assert str(f) in str(e.value)


def test_unreadable_and_malformed_files_rejected(tmp_path):
    with pytest.raises(LipConfigError, match="cannot read"):
        load_config(tmp_path / "missing.yaml")
    with pytest.raises(LipConfigError, match="invalid YAML"):
        load_config(_write(tmp_path, "a: [1, 2"))
    with pytest.raises(LipConfigError, match="top level must be a mapping"):
        load_config(_write(tmp_path, "- 1\n- 2\n"))


def test_plain_top_level_parameters_accepted():
    cfg = from_parameters({"t_sup": 0.8, "z_c": 0.8, "step_x": [0.0, 0.3], "step_y": [0.2, 0.2]})
    assert cfg.plan().n_steps == 2


# --- CLI and Fig. 6 ----------------------------------------------------------------------------

def test_footstep_table_has_paper_form():
    table = report.footstep_table(PAPER)
    lines = {line[:11].strip(): line[11:].split() for line in table.splitlines()[2:13]}
    assert list(lines) == ["n", "s_x", "s_y", "s_x*", "s_y*", "paper s_x*", "paper s_y*",
                           "p_x", "p_y", "p*_x", "p*_y"]
    assert [float(v) for v in lines["paper s_x*"]] == [0.0, 0.242, 0.265, 0.25, -0.02]
    res = load_config(PAPER).plan()
    assert [float(v) for v in lines["s_x"]] == pytest.approx([0, 0.25, 0.25, 0.25, 0])
    assert [float(v) for v in lines["s_y*"]] == pytest.approx(res.modified_steps()[:, 1], abs=5e-4)
    assert [float(v) for v in lines["p*_x"]] == pytest.approx(res.modified[:, 0], abs=5e-4)
    assert len(lines["p_y"]) == 6 and len(lines["s_x*"]) == 5


def test_modified_steps_are_differences_of_placements():
    res = load_config(KAJITA).plan()
    ms = res.modified_steps()
    rebuilt = res.modified[0] + np.cumsum(
        np.column_stack([ms[:, 0], -((-1.0) ** np.arange(1, 6)) * ms[:, 1]]), axis=0)
    np.testing.assert_allclose(rebuilt, res.modified[1:], atol=1e-12)


def test_cli_json_and_plot(tmp_path):
    png = tmp_path / "fig6.png"
    r = subprocess.run([sys.executable, "-m", "watschel_lip.cli", str(PAPER), "--json", "--plot", str(png)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    res = load_config(PAPER).plan()
    np.testing.assert_allclose(data["modified"], res.modified)
    np.testing.assert_allclose(data["com"], res.com)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "watschel_lip.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=60, cwd=cwd)


def test_cli_walk_on_after_the_last_step_round_trips_through_json(tmp_path):
    """--no-stop-at-end plans what stop_at_end = False plans; the JSON says which; the file's key and
    --stop-at-end give the textbook's stop back."""
    r = _cli(PAPER, "--json", "--no-stop-at-end")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    on = load_config(PAPER).with_values(stop_at_end=False).plan()
    assert data["stop_at_end"] is False
    np.testing.assert_array_equal(data["modified"], on.modified.tolist())
    np.testing.assert_allclose(np.array(data["modified_steps"])[:, 1], 1.25, atol=1e-9)
    f = _write(tmp_path, PAPER.read_text().replace("stop_at_end: true", "stop_at_end: false", 1))
    from_file = json.loads(_cli(f, "--json").stdout)
    assert from_file["stop_at_end"] is False and from_file["modified"] == data["modified"]
    forced = json.loads(_cli(f, "--json", "--stop-at-end").stdout)
    assert forced["stop_at_end"] is True
    np.testing.assert_array_equal(forced["modified"], load_config(PAPER).plan().modified.tolist())
    assert "last step: walk on (s^(N+1) = s^(N))" in _cli(f).stdout
    assert "last step: stop (s^(N+1) = 0)" in _cli(PAPER).stdout


def test_cli_fit_prints_the_residuals_against_the_paper():
    r = _cli(PAPER, "--fit", "--no-stop-at-end")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "(last step: walk on)" in lines[0]
    row = next(line for line in lines if line.strip().startswith("the file's T_sup"))
    values = [float(v) for v in row.split()[3:]]
    cfg = load_config(PAPER)
    assert values[:2] == [round(cfg.t_sup, 4), 1.0]
    assert values[4:] == pytest.approx([-0.002, 0.061, -0.020, 0.069, -0.057, 0.0, -0.02, -0.01, 0.0, 0.0],
                                       abs=6e-4)
    assert any(line.strip().startswith("no phase on p^(0)") for line in lines)
    assert any(line.strip().startswith("free (x0, ẋ0), T_sup, a/b") for line in lines)


def test_cli_default_plot_name_and_keyframes(tmp_path):
    r = subprocess.run([sys.executable, "-m", "watschel_lip.cli", str(PAPER), "--plot", "--keyframes"],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "lip_paper_fig6.png").is_file()
    assert "Watschel task-space keyframes (13;" in r.stdout


@pytest.mark.parametrize("args, code, words", [
    (["/nonexistent.yaml"], 2, "cannot read"),
    ([str(PAPER), "--plot", "fig.jpg"], 2, "must end in .png"),
    ([str(KAJITA), "--keyframes"], 3, "plan not reachable by Watschel: keyframe 0"),
    # issue 12 item 10: a traceback before
    ([str(PAPER), "--plot", "/proc/x.png"], 2, "argument --plot: cannot write '/proc/x.png'"),
    (["--bogus", str(PAPER)], 2, "watschel-lip: error: unrecognized arguments: --bogus"),
    ([str(PAPER), "--stop-at-end=maybe"], 2, "argument --stop-at-end/--no-stop-at-end: ignored explicit"),
    ([str(KAJITA), "--fit"], 2, "no reported modified steps to compare (reported.step_x_modified"),
    ([str(PAPER), "--fit", "--json"], 2, "argument --fit: not allowed with --json, --plot or --keyframes"),
])
def test_cli_errors(args, code, words):
    r = subprocess.run([sys.executable, "-m", "watschel_lip.cli", *args], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == code and words in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("value", ["528.7", "300.0", "120", "50", "1.0e+300", "1.0e-300", "0.001"])
def test_cli_t_sup_outside_its_range_is_one_line(tmp_path, value):
    """Issue 12 item 10: t_sup >= ~120 (528.7: ms for s) overflowed cosh, 1e+-300 overflowed or divided
    by zero, and t_sup = 50 exited 0 with placements of 1e119."""
    f = _write(tmp_path, PAPER.read_text().replace("t_sup: 0.5287408319147807", f"t_sup: {value}", 1))
    r = subprocess.run([sys.executable, "-m", "watschel_lip.cli", str(f)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "t_sup must be in [0.03193, 3.193] s" in lines[0], r.stderr
    assert r.stdout == ""


# --- mapping to Watschel -----------------------------------------------------------------------

def test_lean_for_offset_solves_the_geometry(geometry):
    """The hip centre lies d from the right foot's contact line, both feet on the ground."""
    h, l3 = 0.08, geometry.l3
    for d in (0.035, 0.03, 0.02, 0.01, -0.005):
        a = float(lean_for_offset(d, h, l3))
        l1 = (h - l3 / 2 * math.sin(a)) / math.cos(a)  # paper eq. (6)
        assert l3 / 2 * math.cos(a) - l1 * math.sin(a) == pytest.approx(d, abs=1e-12)
    assert float(lean_for_offset(l3 / 2, h, l3)) == pytest.approx(0.0, abs=1e-15)
    assert float(lean_for_offset(0.0, h, l3)) == pytest.approx(math.asin(l3 / (2 * h)))


def test_paper_plan_maps_to_reachable_keyframes(geometry):
    cfg = load_config(PAPER)
    res = cfg.plan()
    tk = cfg.task_keyframes(geometry)
    assert len(tk) == 2 * (res.n_steps + 1) + 1
    assert np.all(np.diff(tk.times) > 0) and tk.times[0] == 0.0
    assert tk.time_scale == pytest.approx(math.sqrt(cfg.hip_z / cfg.z_c))
    np.testing.assert_allclose(tk.poses[:, 0], cfg.hip_z)
    # The IK's joint angles give back the poses (grid: within the servo quantization).
    np.testing.assert_allclose(forward(tk.joints, geometry), tk.poses, atol=2e-4)
    assert np.all(tk.joints >= geometry.lower - 1e-12) and np.all(tk.joints <= geometry.upper + 1e-12)
    # At a switch on the primitive the CoM is halfway between the feet: no lean. At mid-stance
    # the body leans over the support foot: alpha > 0 on the right, < 0 on the left.
    assert tk.poses[0, 1] == pytest.approx(0.0, abs=1e-9)
    assert tk.support[1] == "right" and tk.poses[1, 1] > 0.05
    assert tk.support[3] == "left" and tk.poses[3, 1] < -0.05
    # stepp_diff of the support foot = x scale * (CoM x - p*_x) at mid-stance of phase 1 (left):
    # hip-end x minus foot x, the IK's sign (docs/sequence.md).
    pos, _, _ = res.state(np.array([1.5 * res.t_sup]))
    assert tk.poses[3, 3] == pytest.approx(cfg.x_scale * (pos[0, 0] - res.modified[1, 0]))
    assert abs(tk.poses[3, 3]) > 1e-4  # not a case where the sign cannot show
    seq = tk.joint_sequence().validate(geometry)
    assert len(seq) == len(tk)


def test_support_sides_alternate_from_the_first_lateral_step():
    res = plan([0.0, 0.1, 0.1], [0.2, 0.2, 0.2], 0.8, 0.8)
    assert support_sides(res) == ("right", "left", "right", "left")
    res = plan([0.0, 0.1, 0.1], [-0.2, -0.2, -0.2], 0.8, 0.8)
    assert support_sides(res) == ("left", "right", "left", "right")
    with pytest.raises(MappingError, match="every s_y is 0"):
        support_sides(plan([0.1, 0.1], [0.0, 0.0], 0.8, 0.8))


def test_unreachable_plan_names_the_keyframe(geometry):
    cfg = load_config(PAPER)
    with pytest.raises(MappingError, match=r"keyframe \d+ \(t = .* s, support phase \d on the (left|right) "
                                           r"foot.*unreachable.*stepp_diff") as e:
        to_task_keyframes(cfg.plan(), geometry, hip_z=0.08, x_scale=0.3)
    assert e.value.keyframe is not None
    with pytest.raises(MappingError, match="keyframe 0 .*unreachable"):
        load_config(KAJITA).task_keyframes(geometry)


def test_mapping_rejects_bad_arguments_and_too_many_keyframes(geometry):
    res = load_config(PAPER).plan()
    for kwargs, words in [({"hip_z": 0.0}, "hip_z"), ({"keyframes_per_phase": 0}, "keyframes_per_phase"),
                          ({"time_scale": -1.0}, "time_scale"), ({"x_scale": float("nan")}, "x_scale")]:
        with pytest.raises(MappingError, match=words):
            to_task_keyframes(res, geometry, **kwargs)
    long = plan([0.1] * 70, 0.2, 0.5, 1.0)
    with pytest.raises(MappingError, match=f"more than sequence.max_keyframes = {geometry.max_keyframes}"):
        to_task_keyframes(long, geometry)


def test_reported_placements_rebuild_placements_from_steps():
    from watschel_lip.plot import reported_placements

    res = load_config(PAPER).plan()
    ms = res.modified_steps()
    np.testing.assert_allclose(reported_placements(res, ms[:, 0], ms[:, 1]), res.modified, atol=1e-12)
    paper = reported_placements(res, [0.0, 0.242, 0.265, 0.25, -0.02], [1.25, 1.27, 1.26, 1.25, 1.25])
    np.testing.assert_allclose(paper[-1], [0.737, -0.625 + 1.25 - 1.27 + 1.26 - 1.25 + 1.25])


# --- the paper's table (watschel_lip.paper_table; issue 11 item 7) -----------------------------

@pytest.mark.parametrize("path, stop, ratio", [(PAPER, True, 1.0), (PAPER, False, 1.0), (PAPER, False, 20.0),
                                               (KAJITA, True, 10.0), (KAJITA, False, 0.1)])
def test_textbook_variant_is_lip_plan(path, stop, ratio):
    """The variant planner, with the textbook's reading, plans exactly what lip.plan plans."""
    cfg = load_config(path).with_values(stop_at_end=stop)
    steps = paper_table.variant_steps(cfg, paper_table.TEXTBOOK, cfg.t_sup, [ratio])[0]
    expected = cfg.with_values(a=ratio, b=1.0).plan().modified_steps()
    np.testing.assert_allclose(steps, expected, rtol=0, atol=1e-12)


def test_euler_variant_converges_to_the_closed_form():
    cfg = load_config(PAPER)
    fine = paper_table.Variant("fine Euler", euler_substeps=20000)
    steps = paper_table.variant_steps(cfg, fine, cfg.t_sup, [1.0])[0]
    np.testing.assert_allclose(steps, cfg.plan().modified_steps(), atol=2e-3)


def test_the_papers_table_against_the_textbook_and_its_readings():
    """docs/lip.md's numbers: y wants T_sup = 0.53 s (its 1.27, 1.26 stay off by 0.02, 0.01); no reading
    of Fig. 4.25 with the stated a = b = 1 brings the x column within 0.01 RMS, and no initial x state
    brings the textbook within 0.005, ten times the paper's rounding of 0.242 and 0.265."""
    cfg = load_config(PAPER).with_values(stop_at_end=False)
    y = paper_table.fit(cfg, column="y")
    assert y.t_sup == pytest.approx(0.530, abs=0.002)
    np.testing.assert_allclose(y.residual[:, 1], [0.004, -0.019, -0.010, 0.0, 0.0], atol=1e-3)
    x = paper_table.fit(cfg, column="x")
    assert x.t_sup == pytest.approx(0.626, abs=0.002) and x.rms[0] == pytest.approx(0.0361, abs=1e-4)
    best = {v.name: paper_table.fit(cfg, v, column="x") for v in paper_table.VARIANTS}
    assert min(best, key=lambda n: best[n].rms[0]) == "no phase on p^(0)"
    assert best["no phase on p^(0)"].rms[0] == pytest.approx(0.0113, abs=1e-4)
    assert best["no phase on p^(0)"].t_sup == pytest.approx(1.149, abs=0.002)
    assert all(f.rms[0] > 0.01 for f in best.values())
    bound, state = paper_table.initial_state_fit(cfg)
    assert 0.005 < bound.rms[0] < 0.0053
    with pytest.raises(ValueError, match="no reported modified steps"):
        paper_table.fit(load_config(KAJITA))
    with pytest.raises(ValueError, match="column must be one of x, y, xy"):
        paper_table.fit(cfg, column="z")
