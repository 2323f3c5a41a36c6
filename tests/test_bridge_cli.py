"""watschel-bridge with bad arguments (issue 12, items 8 and 10): one line naming the option and its
accepted range, exit status 2, nothing built or opened first, never a traceback."""
from __future__ import annotations

import subprocess
import sys
import time

import pytest

from conftest_firmware import ROOT


def cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "watschel_servo_bridge.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def one_line(r):
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


@pytest.mark.parametrize("option, value, text", [
    ("--timeout", "0", "--timeout must be in (0, 60]"),
    ("--timeout", "-1", "--timeout must be in (0, 60]"),
    ("--timeout", "inf", "--timeout must be a finite number"),
    ("--timeout", "nan", "--timeout must be a finite number"),
    ("--timeout", "1e300", "--timeout must be in (0, 60]"),
    ("--retries", "-1", "--retries must be in [0, 100]"),
    ("--baud", "-9600", "--baud must be in [1, 921600]"),
    ("--baud", "0", "--baud must be in [1, 921600]"),
    ("--baud", "fast", "--baud: invalid int value"),
    ("--repeat", "70000", "--repeat must be in [0, 65535]"),
    ("--seq-id", "-1", "--seq-id must be in [0, 65535]"),
    ("--cycles", "-2", "--cycles must be >= 0"),
])
def test_bad_numbers(option, value, text):
    r = cli("status", "--port", "/dev/nonexistent", option, value)
    assert r.returncode == 2 and text in one_line(r), r.stderr


def test_missing_arguments_are_one_line():
    r = cli("status")
    assert r.returncode == 2 and "--port" in one_line(r)
    r = cli("upload", "--port", "/dev/nonexistent")
    assert r.returncode == 2 and "upload needs --gait" in one_line(r)


def test_cycles_checked_before_anything_is_built(tmp_path):
    """Item 8: a billion cycles is refused at once (it was a MemoryError after gigabytes)."""
    t0 = time.monotonic()
    r = cli("upload", "--port", "/dev/nonexistent", "--gait", "paper", "--cycles", "1000000000")
    line = one_line(r)
    assert r.returncode == 2 and "--cycles 1000000000" in line and "at most 100" in line, line
    assert "sequence.max_keyframes" in line and time.monotonic() - t0 < 20
    # ... and the same number in a gait file
    gait = (ROOT / "config" / "gaits" / "paper.yaml").read_text()
    assert "  cycles: 6\n" in gait
    path = tmp_path / "huge.yaml"
    path.write_text(gait.replace("  cycles: 6\n", "  cycles: 1000000000\n"))
    r = cli("play", "--port", "/dev/nonexistent", "--gait", str(path))
    line = one_line(r)
    assert r.returncode == 2 and "huge.yaml: sequence.cycles 1000000000" in line and "at most" in line, line
    # the largest number that fits is accepted (then the port is missing: exit 1)
    most = int(line.rsplit("at most ", 1)[1].split()[0])
    r = cli("upload", "--port", "/dev/nonexistent", "--gait", "paper", "--cycles", str(most))
    assert r.returncode == 1 and "cannot open" in one_line(r)
    r = cli("upload", "--port", "/dev/nonexistent", "--gait", "paper", "--cycles", str(most + 1))
    assert r.returncode == 2
