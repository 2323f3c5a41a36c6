"""The architecture is a test: the layered import contract (.importlinter) and lint (ruff.toml)."""
import subprocess
import sys
from pathlib import Path

from conftest import ROOT

BIN = Path(sys.executable).parent


def run(tool, *args):
    return subprocess.run([str(BIN / tool), *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_import_contract_holds():
    out = run("lint-imports", "--no-cache")
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    assert " 0 broken" in out.stdout


def test_import_contract_catches_a_violation(tmp_path):
    """The contract is not vacuous: a core module that imports the twin breaks it."""
    bad = ROOT / "watschel_core" / "watschel_core" / "_layering_probe.py"
    bad.write_text("import watschel_sim.twin  # noqa: F401\nimport rclpy  # noqa: F401\n")
    try:
        out = run("lint-imports", "--no-cache")
    finally:
        bad.unlink()
    assert out.returncode != 0
    assert "watschel_core._layering_probe -> watschel_sim.twin" in out.stdout
    assert "watschel_core._layering_probe -> rclpy" in out.stdout


def test_ruff_clean():
    out = run("ruff", "check", "--no-cache", ".")
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
