"""watschel-bridge with bad arguments (issue 12, items 8 and 10): one line naming the option and its
accepted range, exit status 2, nothing built or opened first, never a traceback."""
from __future__ import annotations

import subprocess
import sys
import time

import pytest

from conftest_firmware import ROOT
from watschel_keyframes.gait import load_gait


def cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def one_line(r):
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


@pytest.mark.parametrize("option, value, text", [
    ("--timeout", "0", "argument --timeout: must be in (0, 60] s, got 0.0"),
    ("--timeout", "-1", "argument --timeout: must be in (0, 60] s"),
    ("--timeout", "inf", "argument --timeout: must be a finite number in (0, 60] s, got inf"),
    ("--timeout", "nan", "argument --timeout: must be a finite number in (0, 60] s, got nan"),
    ("--timeout", "1e300", "argument --timeout: must be in (0, 60] s"),
    ("--retries", "-1", "argument --retries: must be an integer in [0, 100], got -1"),
    ("--baud", "-9600", "argument --baud: must be an integer in [1, 921600], got -9600"),
    ("--baud", "0", "argument --baud: must be an integer in [1, 921600]"),
    ("--baud", "fast", "argument --baud: must be an integer in [1, 921600], got 'fast'"),
    ("--repeat", "70000", "argument --repeat: must be an integer in [0, 65535]"),
    ("--seq-id", "-1", "argument --seq-id: must be an integer in [0, 65535]"),
    ("--cycles", "-2", "argument --cycles: must be an integer in [0, 100]"),
    ("--cycles", "1000000000", "argument --cycles: must be an integer in [0, 100]"),
])
def test_bad_numbers(option, value, text):
    r = cli("status", "--port", "/dev/nonexistent", option, value)
    assert r.returncode == 2 and text in one_line(r), r.stderr


def test_missing_arguments_are_one_line():
    r = cli("status")
    assert r.returncode == 2 and "--port" in one_line(r)
    r = cli("upload", "--port", "/dev/nonexistent")
    assert r.returncode == 2 and "upload needs --gait" in one_line(r)


def test_cycles_checked_before_anything_is_built(tmp_path, geometry):
    """Item 8: more cycles than the firmware holds keyframes is refused at once (a billion was a
    MemoryError after gigabytes), whether from --cycles or from the gait file."""
    gait = load_gait("paper")
    most = (geometry.max_keyframes - len(gait.start) - len(gait.end)) // len(gait.cycle)
    t0 = time.monotonic()
    r = cli("upload", "--port", "/dev/nonexistent", "--gait", "paper", "--cycles", str(most + 1))
    line = one_line(r)
    assert r.returncode == 2 and f"argument --cycles: {most + 1} cycles of gait 'paper'" in line, line
    assert f"more than the {geometry.max_keyframes} the firmware can store" in line and time.monotonic() - t0 < 20
    r = cli("upload", "--port", "/dev/nonexistent", "--gait", "paper", "--cycles", str(most))
    assert r.returncode == 1 and "cannot open" in one_line(r)   # it fits: then the port is missing
    text = (ROOT / "config" / "gaits" / "paper.yaml").read_text()
    assert "  cycles: 6\n" in text
    path = tmp_path / "huge.yaml"
    path.write_text(text.replace("  cycles: 6\n", "  cycles: 1000000000\n"))
    r = cli("play", "--port", "/dev/nonexistent", "--gait", str(path))
    line = one_line(r)
    assert r.returncode == 2 and "huge.yaml: sequence.cycles = 1000000000" in line, line
