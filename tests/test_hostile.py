"""The hostile-input suite (issue 12): every CLI and every node against generated bad values.

CLIs (the installed console scripts, each in its own process): exit status 2, one line on stderr naming
the option (or the key of the file it reads), no traceback, nothing run. Nodes (real processes over DDS,
loopback, the session's own ROS domain: tests/conftest.py): a bad `-p` at start gives no traceback (one
line naming it and exit status 2, or an error log naming it while the node keeps waiting); a bad value
set at runtime through the parameter service is refused with a reason, and the node stays alive with
its old value. Integer literals where a float is meant are accepted, not refused.

Bounded in time: hypothesis `max_examples` per group, one shared node per runtime test, no shrinking
(each example is a process; the failing example is printed as found), a wall-clock limit per process,
and every process under a 4 GiB address-space limit (prlimit), so a size bug fails fast with a
MemoryError instead of eating the machine.
"""
from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from conftest import ROOT, NodeProcess, get_parameters, set_parameters
from watschel_core.config import ConfigError, load_geometry
from watschel_core.messages import split_seconds, trajectory_msg
from watschel_core.numbers import number
from watschel_core.sequence import KeyframeSequence, SequenceError, check_count, trajectory_arrays

MEMORY = 4 << 30  # bytes of address space per process
CLI_TIMEOUT = 20.0  # s: a bad value that is not refused runs the command; cut it off here
BIN = Path(sys.executable).parent
MODULES = {"watschel-ik": "watschel_ik.cli", "watschel-lip": "watschel_lip.cli", "watschel-sim": "watschel_sim.cli",
           "watschel-bridge": "watschel_servo_bridge.cli", "watschel-demo": "watschel_bringup.demo",
           "watschel-studio": "watschel_studio.cli"}
NO_PORT = "/dev/nonexistent-watschel-port"


def _limited(args: list[str]) -> list[str]:
    prlimit = shutil.which("prlimit")
    return [prlimit, f"--as={MEMORY}", "--", *args] if prlimit else list(args)


def hostile(max_examples: int):
    """Hypothesis settings of this suite: few examples, no shrinking, no deadline (processes)."""
    return settings(max_examples=max_examples, deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate),
                    suppress_health_check=list(HealthCheck))


# ================================================================================================
# The contract's bounds, in the library (fast: many examples)
# ================================================================================================

def test_validate_names_the_keyframe_its_time_and_the_step_bound(geometry):
    q = np.array([[-0.3, 0.4, -0.3, 0.4]] * 3)
    assert geometry.max_dt == 65.535
    KeyframeSequence([1.0, 66.0, 131.535], q).validate(geometry)  # steps of 65 and 65.535 s: on the bound
    with pytest.raises(SequenceError, match=r"keyframe 2: time 2\.14748e\+09 s: the step from keyframe 1 is "
                                            r"2\.14748e\+09 s, more than the 65\.535 s the firmware stores "
                                            r"\(sequence.max_dt\)"):
        KeyframeSequence([1.0, 2.0, 2.0**31], q).validate(geometry)
    with pytest.raises(SequenceError, match=r"keyframe 0: time 70 s: its time is 70 s, more than the 65\.535 s"):
        KeyframeSequence([70.0], q[:1]).validate(geometry)


def test_message_conversion_keeps_the_time_bounds():
    """Issue 12 item 11: times at or near 2^31 s became a negative `sec` on the wire."""
    with pytest.raises(SequenceError, match="keyframe 1: time 2.14748e\\+09 s"):
        trajectory_msg([1.0, 2.0**31 - 0.5], [[0.0] * 4] * 2, ["a", "b", "c", "d"])
    with pytest.raises(ValueError, match="does not fit a ROS time"):
        split_seconds(2.0**31)
    with pytest.raises(ValueError, match="not finite"):
        split_seconds(math.nan)
    assert split_seconds(2.0**31 - 1) == (2**31 - 1, 0)
    msg = JointTrajectory(joint_names=["a"], points=[JointTrajectoryPoint(
        positions=[0.0], time_from_start=Duration(sec=1, nanosec=1_000_000_000))])
    with pytest.raises(SequenceError, match=r"nanosec = 1000000000 must be in \[0, 10\^9\)"):
        trajectory_arrays(msg)
    with pytest.raises(SequenceError, match="4000000004 keyframes, more than the 100"):
        check_count(4_000_000_004, 100)


def test_max_dt_is_read_from_the_geometry_file(tmp_path):
    text = (ROOT / "config/watschel.yaml").read_text()
    for bad, words in (("max_dt: .nan", "'sequence.max_dt' must be a finite number > 0"),
                       ("max_dt: -1.0", "'sequence.max_dt' must be > 0"), ("max_dt: fast", "finite number")):
        f = tmp_path / "watschel.yaml"
        f.write_text(text.replace("max_dt: 65.535", bad))
        with pytest.raises(ConfigError, match=words):
            load_geometry(f)


_values = st.one_of(st.floats(), st.integers(-10**400, 10**400), st.text(max_size=4), st.none(), st.booleans(),
                    st.lists(st.floats(), max_size=2))


@settings(max_examples=500, deadline=None)
@given(value=_values, low=st.one_of(st.none(), st.floats(-1e6, 1e6)), integer=st.booleans())
def test_number_raises_only_the_callers_error(value, low, integer):
    try:
        v = number(value, "'x'", low=low, integer=integer, error=RuntimeError)
    except RuntimeError as e:  # a type of its own: nothing else may come out
        assert "'x' must be" in str(e) and len(str(e)) < 200
        return
    assert type(v) is (int if integer else float)
    assert (integer or math.isfinite(v)) and (low is None or v >= low)


# ================================================================================================
# CLIs
# ================================================================================================

def run_cli(name: str, args: list[str], cwd: Path) -> tuple[int | None, str, str]:
    """(exit status or None when cut off after CLI_TIMEOUT, stdout, stderr) of a console script."""
    exe = BIN / name
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", MODULES[name]]
    p = subprocess.Popen(_limited(cmd + args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                         start_new_session=True)
    try:
        out, err = p.communicate(timeout=CLI_TIMEOUT)
        return p.returncode, out, err
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        return None, out, err


def assert_refused(name, args, option, code, out, err):
    where = f"{name} {' '.join(args)}"
    assert code is not None, f"{where}: not refused, ran for {CLI_TIMEOUT:g} s; stderr: {err[-500:]}"
    assert "Traceback" not in err, f"{where}: traceback\n{err[-3000:]}"
    assert code == 2, f"{where}: exit {code}, want 2; stderr: {err[-800:]}"
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"{where}: {len(lines)} lines on stderr, want 1:\n{err[-1500:]}"
    assert option.lstrip("-") in lines[0], f"{where}: the message does not name {option}: {lines[0]}"


NAN = ["nan", "NaN", "-nan"]
INF = ["inf", "-inf", "1e999", "-Infinity"]
HUGE = ["1e300", "-1e300", "9" * 400]
NEGATIVE = ["-1", "-0.5", "-1e-300"]
ZERO = ["0", "0.0", "-0"]
WORDS = ["abc", "", " ", "1,5", "0x10", "1.5.2"]
FRACTION = ["1.5", "2.0", "1e3", "0.5"]  # not integers
HUGE_INT = ["1000000000", str(2**62), "9" * 400]
PATHS = ["/proc/x.png", "/dev/null/x.png"]
FINITE_ONLY = NAN + INF + WORDS  # bad for every number option
POSITIVE = FINITE_ONLY + HUGE + NEGATIVE + ZERO   # bad for a bounded number > 0
NONNEGATIVE = FINITE_ONLY + HUGE + ["-1", "-0.5"]
COUNT = WORDS + FRACTION + ["-1", "-5"] + NAN + INF
LIST_BAD = [v for v in POSITIVE if v != "1,5"]   # "1,5" is a good list of two factors
# --ray: not HOST:PORT, or nothing listening there ("" is the bare --ray: a local instance)
RAY_ADDRESSES = ["head", "head:", ":6379", "head:0", "head:65536", "head:abc", "ray://head:10001", "127.0.0.1:1",
                 " ", "a b:1"]


def case(name, prefix, option, bad, suffix=(), equals=True):
    """One option of a CLI with the bad values it must refuse; argv = prefix + option value + suffix."""
    return (name, tuple(prefix), option, tuple(bad), tuple(suffix), equals)


IK = ["--hip-z", "0.08", "--alpha", "0", "--stepp-diff", "0", "0"]
SENS = ["sensitivity", "--quiet", "--gait", "waddle", "--servo-speed", "400", "--out", "out"]
CLI_CASES = [
    case("watschel-ik", IK[2:], "--hip-z", POSITIVE + ["0.2"]),
    case("watschel-ik", IK[:2] + IK[4:], "--alpha", FINITE_ONLY + HUGE + ["2", "-1.6"]),
    case("watschel-ik", IK[:4], "--stepp-diff", FINITE_ONLY + HUGE + ["0.5"], ["0"], equals=False),
    case("watschel-ik", [], "--forward", FINITE_ONLY + HUGE + ["0.5"], ["0", "0", "0"], equals=False),
    case("watschel-ik", IK, "--method", ["", "x", "GRID", "grid-exhaustive"]),
    case("watschel-lip", [str(ROOT / "config/lip_paper.yaml")], "--plot", PATHS + ["x.jpg", "x"]),
    case("watschel-sim", ["walk", "--no-video", "--no-plots", "--out", "out"], "--cycles", COUNT + HUGE_INT),
    case("watschel-sim", ["walk", "--no-video", "--no-plots", "--out", "out"], "--duration", POSITIVE),
    case("watschel-sim", ["walk", "--no-video", "--no-plots", "--out", "out"], "--settle", NONNEGATIVE),
    case("watschel-sim", ["walk", "--no-video", "--no-plots", "--cycles", "1"], "--out", ["/proc/x", "/dev/null/x"]),
    case("watschel-sim", ["render", "--out", "r.mp4", "--png", "r.png"], "--stand", NONNEGATIVE),
    case("watschel-sim", ["render", "--out", "r.mp4", "--png", "r.png"], "--settle", NONNEGATIVE),
    case("watschel-sim", ["render", "--out", "r.mp4", "--png", "r.png"], "--fps", POSITIVE),
    case("watschel-sim", ["render", "--out", "r.mp4", "--png", "r.png"], "--width", COUNT + HUGE_INT + ["0", "8"]),
    case("watschel-sim", ["render", "--png", "r.png"], "--out", ["/proc/x.mp4"]),
    case("watschel-sim", ["tune", "--dry-run", "--quiet"], "--generations", COUNT + HUGE_INT + ["0"]),
    case("watschel-sim", ["tune", "--dry-run", "--quiet"], "--population", COUNT + HUGE_INT + ["0"]),
    case("watschel-sim", ["tune", "--dry-run", "--quiet"], "--low", POSITIVE),
    case("watschel-sim", ["tune", "--dry-run", "--quiet"], "--episode", POSITIVE),
    case("watschel-sim", ["tune", "--dry-run", "--quiet"], "--spread", FINITE_ONLY + ["-0.5"]),
    case("watschel-sim", ["tune", "--dry-run", "--quiet"], "--workers", COUNT + HUGE_INT),
    case("watschel-sim", ["tune", "--dry-run", "--quiet"], "--backend", ["", "thread", "BATCH", "pool "]),
    case("watschel-sim", ["feet", "--designs", "tpu_mat"], "--duration", POSITIVE),
    case("watschel-sim", ["feet", "--designs", "tpu_mat"], "--check", NONNEGATIVE),
    case("watschel-sim", ["walk", "--no-video", "--no-plots", "--out", "out"], "--servo-speed",
         POSITIVE + ["49.9", "600.1", "700"]),
    case("watschel-sim", ["walk", "--no-video", "--no-plots", "--out", "out"], "--latency-frames",
         COUNT + HUGE_INT + ["3"]),
    case("watschel-sim", ["sweep-speed", "--quiet", "--out", "out"], "--speeds",
         POSITIVE + ["49.9", "600.1", "50,700", "50,,100", ",", "50;100"]),
    case("watschel-sim", ["sweep-speed", "--quiet", "--out", "out"], "--duration", POSITIVE),
    case("watschel-sim", ["tune", "--dry-run", "--quiet"], "--servo-speed", POSITIVE + ["49.9", "600.1", "700"]),
    case("watschel-sim", ["robustness", "--quiet", "--out", "out"], "--servo-speed", POSITIVE + ["49.9", "600.1"]),
    case("watschel-sim", ["robustness", "--quiet", "--profile", "real", "--out", "out"], "--duration", POSITIVE),
    case("watschel-sim", ["robustness", "--quiet", "--profile", "real", "--out", "out"], "--check", NONNEGATIVE),
    case("watschel-sim", ["robustness", "--quiet", "--profile", "real", "--out", "out"], "--workers", COUNT + HUGE_INT),
    case("watschel-sim", ["robustness", "--quiet", "--profile", "real"], "--out", ["/proc/x", "/dev/null/x"]),
    case("watschel-sim", ["throw", "--quiet", "--out", "out"], "--speeds", POSITIVE + ["49.9", "600.1", "100,100"]),
    case("watschel-sim", ["throw", "--quiet", "--out", "out"], "--alphas", POSITIVE + ["1.6", "0.2,0.2"]),
    case("watschel-sim", ["throw", "--quiet", "--out", "out"], "--factors", LIST_BAD + ["11", "1,1"]),
    case("watschel-sim", ["throw", "--quiet", "--out", "out"], "--variants", ["", " ", "hop", "pure,pure", "PURE"]),
    case("watschel-sim", ["throw", "--quiet"], "--out", ["/proc/x", "/dev/null/x"]),
    case("watschel-sim", SENS, "--kp", LIST_BAD + ["11", "0.5"]),
    case("watschel-sim", SENS, "--kv", LIST_BAD + ["0.2"]),
    case("watschel-sim", SENS, "--torque", LIST_BAD + ["0.3"]),
    case("watschel-sim", SENS, "--deadband", FINITE_ONLY + HUGE + ["-1", "11", "5,-1"]),
    case("watschel-sim", SENS, "--feet", ["", " ", "nope", "tpu_mat,nope", ","]),
    case("watschel-sim", SENS, "--shift-ms", FINITE_ONLY + HUGE + ["2000", "-1001"]),
    case("watschel-sim", SENS, "--duration", POSITIVE),
    case("watschel-sim", SENS, "--workers", COUNT + HUGE_INT),
    case("watschel-sim", ["sensitivity", "--quiet", "--gait", "waddle", "--servo-speed", "400"], "--out",
         ["/proc/x", "/dev/null/x"]),
    case("watschel-sim", ["sensitivity", "--quiet", "--gait", "waddle", "--out", "out"], "--servo-speed",
         POSITIVE + ["49.9", "600.1"]),
    case("watschel-sim", ["sweep-speed", "--quiet", "--out", "out"], "--workers", COUNT + HUGE_INT),
    case("watschel-sim", ["sweep-speed", "--quiet"], "--out", ["/proc/x", "/dev/null/x"]),
    case("watschel-sim", ["sweep-speed", "--quiet", "--out", "out"], "--ray", RAY_ADDRESSES),
    case("watschel-sim", ["sweep", "--quiet", "--out", "out"], "--servo-speeds",
         POSITIVE + ["49.9", "600.1", "50,700", "50,,100", "50,50", "50;100"]),
    case("watschel-sim", ["sweep", "--quiet", "--out", "out"], "--timing-scale",
         LIST_BAD + ["0.09", "10.5", "1,1", "1,,2", "1,20"]),
    case("watschel-sim", ["sweep", "--quiet", "--out", "out"], "--friction", LIST_BAD + ["0.01", "11", "1,1"]),
    case("watschel-sim", ["sweep", "--quiet", "--out", "out"], "--feet", ["", ",", "steel", "tpu_mat,tpu_mat"]),
    case("watschel-sim", ["sweep", "--quiet", "--out", "out"], "--duration", POSITIVE),
    case("watschel-sim", ["sweep", "--quiet", "--out", "out"], "--workers", COUNT + HUGE_INT),
    case("watschel-sim", ["sweep", "--quiet", "--out", "out"], "--heatmap", ["", "foot", "foot,foot", "x,y"]),
    case("watschel-sim", ["sweep", "--quiet", "--out", "out"], "--grid", ["/proc/x.yaml", "/dev/null", "nofile"]),
    case("watschel-sim", ["sweep", "--quiet"], "--out", ["/proc/x", "/dev/null/x"]),
    case("watschel-sim", ["sweep", "--quiet", "--out", "out"], "--ray", RAY_ADDRESSES),
    case("watschel-sim", ["tune", "--dry-run", "--quiet"], "--ray", RAY_ADDRESSES),
    case("watschel-sim", ["feet", "--designs", "tpu_mat"], "--ray", RAY_ADDRESSES),
    case("watschel-sim", ["identify", "x.csv", "--dry-run"], "--deadband", FINITE_ONLY + HUGE + ["-1", "10.5"]),
    case("watschel-sim", ["identify", "x.csv", "--dry-run"], "--latency-frames", COUNT + HUGE_INT + ["3"]),
    case("watschel-sim", ["identify", "x.csv", "--dry-run"], "--load-inertia", FINITE_ONLY + HUGE[2:] + ["-1"]),
    case("watschel-bridge", ["status", "--port", NO_PORT], "--baud", COUNT + ["0", "-9600"]),
    case("watschel-bridge", ["status", "--port", NO_PORT], "--timeout", POSITIVE),
    case("watschel-bridge", ["status", "--port", NO_PORT], "--retries", COUNT),
    case("watschel-bridge", ["status", "--port", NO_PORT], "--reset-wait", NONNEGATIVE + ["10.5"]),
    case("watschel-bridge", ["save", "--port", NO_PORT], "--repeat", COUNT + ["65536"]),
    case("watschel-bridge", ["play", "--port", NO_PORT], "--seq-id", COUNT + ["65536"]),
    case("watschel-bridge", ["upload", "--port", NO_PORT, "--gait", "paper"], "--cycles", COUNT + HUGE_INT),
    case("watschel-demo", ["--no-video", "--out", "out"], "--cycles", COUNT + HUGE_INT),
    case("watschel-demo", ["--no-video", "--out", "out"], "--rate", FINITE_ONLY + NEGATIVE + ZERO),
    case("watschel-demo", ["--no-video", "--out", "out"], "--timeout", POSITIVE),
    case("watschel-demo", ["--no-video"], "--out", ["/proc/x", "/dev/null/x"]),
    case("watschel-demo", ["--no-video", "--out", "out"], "--gait", PATHS + ["", "no-such-gait"]),
    case("watschel-studio", ["--no-browser"], "--port", COUNT + HUGE_INT + ["0", "65536", "-80"]),
    case("watschel-studio", ["--no-browser", "--port", "18731"], "--gait", PATHS + ["", "no-such-gait"]),
    case("watschel-studio", ["--no-browser", "--port", "18732"], "--urdf", ["/proc/x.urdf", "/dev/null/x", ""]),
    case("watschel-studio", ["--no-browser", "--port", "18733"], "--host", ["", "999.1.1.1", "bad host!", "8.8.8.8"]),
]
CLIS = sorted({c[0] for c in CLI_CASES})


def _argv(c, value):
    _, prefix, option, _, suffix, equals = c
    return [*prefix, f"{option}={value}"] if equals else [*prefix, option, value, *suffix]


@pytest.mark.parametrize("name", CLIS)
def test_cli_refuses_bad_values_in_one_line(name):
    """Every option of `name` against values drawn from the kinds it must refuse."""
    cases = [c for c in CLI_CASES if c[0] == name]
    drawn = st.sampled_from(cases).flatmap(lambda c: st.tuples(st.just(c), st.sampled_from(c[3])))

    @hostile(max_examples=12 if name in ("watschel-ik", "watschel-lip") else 10)
    @given(pick=drawn)
    def check(pick):
        c, value = pick
        args = _argv(c, value)
        with tempfile.TemporaryDirectory() as cwd:
            code, out, err = run_cli(name, args, Path(cwd))
        assert_refused(name, args, c[2], code, out, err)

    check()


# watschel-lip reads its numbers from a parameter file: the key is the "option".
LIP_KEYS = {
    "t_sup": [".nan", ".inf", "-.inf", "1.0e+300", "1.0e-300", "528.7", "120.0", "50.0", "0.0", "-0.5", "fast",
              "", "[0.5]", "true"],
    "z_c": [".nan", ".inf", "0.0", "-1.0", "high", "", "1.0e+300", "1.0e-300"],
    "g": [".nan", "-.inf", "0.0", "-9.81", "1.0e+300", "down"],
    "a": [".nan", ".inf", "-1.0", "many"],
    "b": [".nan", "-.inf", "-0.1", "[1.0]"],
    "step_x": ["[0.0, .nan, 0.25, 0.25, 0.0]", "[1.0e+300, 0.25, 0.25, 0.25, 0.0]", "[]", "0.25", "[a, b, c, d, e]",
               "[0.0, 0.25]"],
    "step_y": ["[1.25, .inf, 1.25, 1.25, 1.25]", "[1.0e+300, 1.25, 1.25, 1.25, 1.25]", "1.25"],
    "com": ["[0.0]", "[0.0, .nan]", "[1.0e+300, 0.0]", "origin"],
    "com_velocity": ["[0.04, .inf]", "[1.0e+300, 0.0]", "[0.04, -1.33, 0.0]", "[]"],
    "foot": ["[0.0, .nan]", "[1.0e+300, -0.625]", "foot"],
    "hip_z": [".nan", "0.0", "-0.08", "tall"],
    "keyframes_per_phase": ["0", "-2", "1.5", ".nan", "two"],
    "time_scale": ["-1.0", ".nan", ".inf", "slow"],
    "x_scale": ["-0.05", ".nan", "-.inf", "wide"],
}


def _lip_file(directory: Path, key: str, value: str) -> Path:
    lines = (ROOT / "config/lip_paper.yaml").read_text().splitlines()
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        if stripped.startswith(f"{key}:"):
            indent = line[:len(line) - len(stripped)]
            lines[i] = f"{indent}{key}: {value}"
            break
    else:
        raise AssertionError(key)
    f = directory / "lip.yaml"
    f.write_text("\n".join(lines) + "\n")
    return f


@hostile(max_examples=25)
@given(pick=st.sampled_from(sorted(LIP_KEYS)).flatmap(lambda k: st.tuples(st.just(k), st.sampled_from(LIP_KEYS[k]))))
@example(pick=("t_sup", "528.7"))
@example(pick=("t_sup", "50.0"))
def test_lip_cli_refuses_bad_parameter_file_values(pick):
    key, value = pick
    with tempfile.TemporaryDirectory() as d:
        f = _lip_file(Path(d), key, value)
        code, out, err = run_cli("watschel-lip", [str(f)], Path(d))
    assert_refused("watschel-lip", [f"{key}: {value}"], key, code, out, err)
    assert out == ""


def test_lip_cli_takes_an_integer_literal_for_a_float(tmp_path):
    f = _lip_file(tmp_path, "t_sup", "1")
    code, out, err = run_cli("watschel-lip", [str(f), "--json"], tmp_path)
    assert code == 0, err
    assert '"t_sup": 1.0' in out


# ================================================================================================
# Nodes
# ================================================================================================

class LimitedNode(NodeProcess):
    """A node as conftest.NodeProcess starts it, under the suite's address-space limit; `-p` as given."""

    def __init__(self, module: str, overrides: list[str], log_dir: Path):
        args = [sys.executable, "-m", module, "--ros-args"]
        for text in overrides:
            args += ["-p", text]
        self.log = log_dir / f"{module.replace('.', '_')}-{time.time_ns()}.log"
        self._fh = open(self.log, "w")
        self.proc = subprocess.Popen(_limited(args), stdout=self._fh, stderr=subprocess.STDOUT, cwd=log_dir)


def yaml_text(v) -> str:
    """A python value as the YAML text of `-p name:=TEXT`."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return ".nan"
        if math.isinf(v):
            return ".inf" if v > 0 else "-.inf"
        mantissa, _, exp = repr(v).partition("e")
        return (mantissa if "." in mantissa else mantissa + ".0") + (f"e{exp}" if exp else "")
    if isinstance(v, list):
        return "[" + ", ".join(yaml_text(x) for x in v) + "]"
    return str(v)





def python_value(pv: ParameterValue):
    T = ParameterType
    return {T.PARAMETER_NOT_SET: lambda: None, T.PARAMETER_BOOL: lambda: pv.bool_value,
            T.PARAMETER_INTEGER: lambda: pv.integer_value, T.PARAMETER_DOUBLE: lambda: pv.double_value,
            T.PARAMETER_STRING: lambda: pv.string_value,
            T.PARAMETER_DOUBLE_ARRAY: lambda: list(pv.double_array_value),
            T.PARAMETER_INTEGER_ARRAY: lambda: list(pv.integer_array_value),
            T.PARAMETER_STRING_ARRAY: lambda: list(pv.string_array_value)}[pv.type]()


class ParameterClient:
    """SetParameters / GetParameters of one node through the test's own rclpy node."""

    def __init__(self, node, executor, node_name: str):
        self.node, self.ex, self.name = node, executor, node_name
        self.set = node.create_client(SetParameters, f"/{node_name}/set_parameters")
        self.get = node.create_client(GetParameters, f"/{node_name}/get_parameters")

    def wait(self, proc: NodeProcess, timeout: float) -> bool:
        """Both services up within `timeout` s; False at once when the node's process has ended."""
        end = time.monotonic() + timeout
        while time.monotonic() < end and proc.proc.poll() is None:
            if self.set.wait_for_service(timeout_sec=0.5) and self.get.wait_for_service(timeout_sec=0.5):
                return True
        return False

    def value(self, name: str):
        return python_value(get_parameters(self.node, self.ex, self.name, [name], client=self.get)[0])

    def set_value(self, name: str, value):
        return set_parameters(self.node, self.ex, self.name, {name: value}, client=self.set)[0]


NAN_, INF_ = math.nan, math.inf
_NUMBER_BAD = [NAN_, INF_, -INF_, "abc", "", True, [1.0]]
_POSITIVE_BAD = _NUMBER_BAD + [0.0, -1.0, -1e300, 0, -3]
# node -> (node name, module, {parameter: bad values}, readiness text)
NODES = {
    "ik_node": ("ik_node", "watschel_ik.ik_node", {"method": ["", "x", "GRID", 3, 1.5, True, ["grid"]]}, None),
    "keyframe_publisher": ("keyframe_publisher", "watschel_keyframes.publisher_node", {
        "gait": ["", "/proc/x.png", "no-such-gait", 3, True],
        "profile": ["", "fast", 3, 0.5],
        "cycles": [1_000_000_000, 2**62, -2, 1.5, "many", NAN_, True, [1]],
        "method": ["", "closest", 3]}, "published gait"),
    "lip_node": ("lip_node", "watschel_lip.lip_node", {
        "t_sup": _POSITIVE_BAD + [300.0, 300, 50.0, 1e300, 1e-300],
        "z_c": _POSITIVE_BAD + [1e300, 1e-300],
        "g": _POSITIVE_BAD + [1e300],
        "a": _NUMBER_BAD + [-1.0, -1],
        "b": _NUMBER_BAD + [-0.5],
        "step_x": [[NAN_] * 5, [1e300] * 5, [0.0, 0.25], ["a"], 0.25, "x"],
        "com": [[0.0], [NAN_, 0.0], [1e300, 0.0], "x", 1.0],
        "com_velocity": [[INF_, 0.0], [1e300, 0.0], [1.0, 2.0, 3.0]],
        "foot": [[0.0, NAN_], [1e300, 0.0]],
        "frame_id": ["", 3, 1.5, True],
        "mapping.hip_z": [0.0, -0.08, NAN_, INF_, "tall"],
        "mapping.keyframes_per_phase": [0, -1, 1.5, "two", NAN_],
        "mapping.time_scale": [-1.0, NAN_, INF_, "slow"],
        "mapping.x_scale": [-0.05, NAN_, -INF_, "wide"]}, "published 5 steps"),
    "twin_node": ("twin_node", "watschel_sim.twin_node", {
        "rate": _POSITIVE_BAD + [1e9, 1e300],
        "publish_rate": _POSITIVE_BAD + [1e9],
        "settle": _NUMBER_BAD + [-1.0, 1e300],
        "foot": ["bogus", 3],
        "report_dir": ["/proc/x", "/dev/null/x", 3],
        "viewer": ["x", 3],
        "video": ["x", 3]}, "twin_node ready"),
    "servo_bridge_node": ("servo_bridge_node", "watschel_servo_bridge.servo_bridge_node", {
        "port": ["", 3],
        "baud": [-9600, 0, 1.5, "fast", NAN_],
        "timeout": _POSITIVE_BAD,
        "retries": [-1, 1.5, "x", NAN_],
        "repeat": [-1, 65536, 1.5, "x"],
        "autoplay": ["x", 3],
        "diagnostics_period": _POSITIVE_BAD,
        "reconnect_min": _POSITIVE_BAD,
        "reconnect_max": _POSITIVE_BAD,
        "reset_wait": _NUMBER_BAD + [-1.0, 10.5]}, None),
}
# Start-up overrides every node needs here: no serial port, no video, no display.
BASE = {"servo_bridge_node": ["port:=" + NO_PORT], "twin_node": ["video:=false"]}
# Bad text for `-p name:=TEXT` at start (ROS YAML), beyond the runtime values above.
START_EXTRA = ["", "[", "1.0e+300", ".nan"]
# The values issue 12 found, tried first (hypothesis explicit examples) besides the drawn ones.
ISSUE_START = {"twin_node": [("rate", "-1"), ("rate", "1.0e+9")],
               "servo_bridge_node": [("timeout", ".nan"), ("reconnect_min", ".nan")],
               "lip_node": [("t_sup", "300.0")], "keyframe_publisher": [("cycles", "1000000000")],
               "ik_node": [("method", "closest")]}
ISSUE_RUNTIME = {"lip_node": [("t_sup", 300.0)], "keyframe_publisher": [("cycles", 1_000_000_000)],
                 "twin_node": [("rate", 1e9)], "servo_bridge_node": [("timeout", NAN_)]}
START_WAIT = 15.0  # s for a node to refuse a bad start value (the twin loads its model in about 3 s)


def _start_cases(key):
    params = NODES[key][2]
    texts = [(p, yaml_text(v)) for p, values in params.items() for v in values if not isinstance(v, bool)]
    texts += [(p, t) for p in list(params)[:2] for t in START_EXTRA]
    return sorted(set(texts))


@pytest.mark.parametrize("key", sorted(NODES))
def test_node_bad_start_parameter_gives_no_traceback(key, tmp_path):
    """A bad `-p` at start: one line naming it and exit status 2, or (keyframe_publisher's gait content)
    an error log naming it while the node keeps waiting. Never a traceback, never silence (a node still
    running without an error after START_WAIT took the value)."""
    name, module, _, _ = NODES[key]

    @hostile(max_examples=4)
    @given(pick=st.sampled_from(_start_cases(key)))
    def check(pick):
        param, text = pick
        # (a second `-p` of the same name with another type is dropped by rcl without a word)
        base = [b for b in BASE.get(key, []) if not b.startswith(f"{param}:=")]
        proc = LimitedNode(module, base + [f"{param}:={text}"], tmp_path)
        try:
            end = time.monotonic() + START_WAIT
            while proc.proc.poll() is None and time.monotonic() < end and "[ERROR]" not in proc.output():
                time.sleep(0.1)
            out = proc.output()
            code = proc.proc.poll()
        finally:
            proc.stop()
        where = f"{name} -p {param}:={text!r}"
        assert "Traceback" not in out, f"{where}: traceback\n{out[-3000:]}"
        if code is None:  # still running: only with an error naming the parameter or its value
            errors = [line for line in out.splitlines() if "[ERROR]" in line]
            assert errors, f"{where}: accepted at start (no error within {START_WAIT:g} s):\n{out[-1500:]}"
            assert any(param in line or text in line for line in errors), f"{where}: {errors}"
        else:
            assert code == 2, f"{where}: exit {code}, want 2:\n{out[-1500:]}"
            lines = [line for line in out.strip().splitlines() if line.strip()]
            assert any(param.split(".")[-1] in line or "rcl" in line for line in lines), f"{where}:\n{out[-1500:]}"

    for pick in ISSUE_START.get(key, []):
        check = example(pick=pick)(check)
    check()


def _same(a, b) -> bool:
    return (isinstance(a, list) and isinstance(b, list) and np.array_equal(a, b)) or a == b


@pytest.mark.parametrize("key", sorted(NODES))
def test_node_refuses_bad_runtime_values_and_keeps_running(key, tmp_path, ros_node):
    """One node per test; every drawn (parameter, bad value) set through the parameter service must be
    refused with a reason, leave the node alive and the parameter at its old value."""
    name, module, params, ready = NODES[key]
    node, _, ex = ros_node
    proc = LimitedNode(module, BASE.get(key, []), tmp_path)
    client = ParameterClient(node, ex, name)
    try:
        assert client.wait(proc, 30), proc.output()
        if ready:
            assert proc.wait_for_output(ready, 30), proc.output()
        drawn = st.sampled_from(sorted(params)).flatmap(lambda p: st.tuples(st.just(p), st.sampled_from(params[p])))

        @hostile(max_examples=30)
        @given(pick=drawn)
        def check(pick):
            param, bad = pick
            old = client.value(param)
            result = client.set_value(param, bad)
            where = f"{name}: {param} = {bad!r} (was {old!r})"
            assert proc.proc.poll() is None, f"{where}: the node died\n{proc.output()[-3000:]}"
            assert not result.successful, f"{where}: accepted"
            assert result.reason.strip(), f"{where}: refused without a reason"
            now = client.value(param)
            assert _same(now, old), f"{where}: now {now!r}"

        for pick in ISSUE_RUNTIME.get(key, []):
            check = example(pick=pick)(check)
        check()
        out = proc.output()
        assert "Traceback" not in out, out[-3000:]
    finally:
        proc.stop()


# Integer literals where a float is meant: accepted, at start and at runtime.
INTEGER_FOR_FLOAT = {"lip_node": (("t_sup", 1), ("a", 2)), "twin_node": (("rate", 2), ("publish_rate", 50)),
                     "servo_bridge_node": (("timeout", 1), ("diagnostics_period", 2))}


@pytest.mark.parametrize("key", sorted(INTEGER_FOR_FLOAT))
def test_node_takes_an_integer_literal_for_a_float(key, tmp_path, ros_node):
    name, module, _, _ = NODES[key]
    (start, start_value), (later, later_value) = INTEGER_FOR_FLOAT[key]
    node, _, ex = ros_node
    proc = LimitedNode(module, BASE.get(key, []) + [f"{start}:={start_value}"], tmp_path)
    client = ParameterClient(node, ex, name)
    try:
        assert client.wait(proc, 30), proc.output()
        assert proc.proc.poll() is None, proc.output()
        assert client.value(start) == start_value
        result = client.set_value(later, later_value)
        assert result.successful, result.reason
        assert client.value(later) == later_value
        assert proc.proc.poll() is None and "Traceback" not in proc.output(), proc.output()[-3000:]
    finally:
        proc.stop()


@pytest.mark.parametrize("name,args", [
    ("watschel-lip", ["config/lip_paper.yaml", "--keyframes"]),
    ("watschel-ik", ["--hip-z", "0.083", "--alpha", "0", "--stepp-diff", "0", "0"]),
    # a subcommand's own output (not argparse's): its error handler must let the BrokenPipeError through
    ("watschel-sim", ["throw", "--speeds", "200", "--alphas", "0.2", "--factors", "1", "--variants", "pure",
                      "--quiet", "--out", "out/test_closed_pipe"]),
])
def test_cli_output_into_a_closed_pipe_ends_quietly(name, args):
    """`watschel-lip ... | head -1`: the reader is gone before the CLI writes; no BrokenPipeError traceback."""
    read_end, write_end = os.pipe()
    os.close(read_end)   # every write now fails with EPIPE, deterministically
    try:
        p = subprocess.run(_limited([str(ROOT / ".venv" / "bin" / name), *args]), stdout=write_end,
                           stderr=subprocess.PIPE, text=True, cwd=ROOT, timeout=120)
    finally:
        os.close(write_end)
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr
    assert p.returncode == 141, (p.returncode, p.stderr)
