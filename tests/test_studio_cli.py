"""watschel-studio's command line: bad input is refused with a message naming it, before serving anything."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def studio(*args):
    return subprocess.run([sys.executable, "-m", "watschel_studio.cli", "--no-browser", *args],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)


@pytest.mark.parametrize("args, message", [
    (["--port", "0"], "--port must be in 1..65535, got 0"),
    (["--port", "http"], "--port must be an integer, got 'http'"),
    (["--gait", "/nonexistent/walk.yaml"], "cannot open gait: /nonexistent/walk.yaml: cannot read"),
    (["--foot", "wooden"], "unknown foot design 'wooden'"),
])
def test_bad_arguments_exit_2_with_a_message(args, message):
    r = studio(*args)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr


def test_broken_gait_file(tmp_path):
    bad = tmp_path / "walk.yaml"
    bad.write_text("keyframes:\n  a: {hip_z: 0.08, alpha: 0, stepp_diff_1: 0, stepp_diff_2: 0}\n"
                   "sequence: {start: [b]}\n")
    r = studio("--gait", str(bad))
    assert r.returncode == 2
    assert f"{bad}: 'sequence.start' names unknown keyframe 'b'" in r.stderr
