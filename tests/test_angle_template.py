"""docs/tools/angle_template.py reproduces the committed docs/img/angle_template.svg/.pdf, and the SVG
is 1:1: an A4 page, a 50 mm scale bar, the -45°, 0°, +45° marks of each servo of config/servos.yaml at
those angles from the vertical, and each link as long as config/watschel.yaml says."""
from __future__ import annotations

import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "docs" / "tools" / "angle_template.py"
IMG = ROOT / "docs" / "img"
SVG_NS = "{http://www.w3.org/2000/svg}"
MM_PER_PT = 25.4 / 72


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("template")
    r = subprocess.run([sys.executable, str(SCRIPT), "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.parametrize("name", ["angle_template.svg", "angle_template.pdf"])
def test_the_committed_files_are_what_the_script_writes(written, name):
    assert (written / name).read_bytes() == (IMG / name).read_bytes(), \
        f"docs/img/{name} is out of date: python docs/tools/angle_template.py"


def segment(root, gid):
    """(x0, y0, x1, y1) in mm, y up, of the first path inside the group with that id."""
    (g,) = [e for e in root.iter(f"{SVG_NS}g") if e.get("id") == gid]
    d = next(g.iter(f"{SVG_NS}path")).get("d").replace("M", " ").replace("L", " ").split()
    x0, y0, x1, y1 = (float(v) * MM_PER_PT for v in d[:4])
    return x0, -y0, x1, -y1   # SVG y grows downwards


def test_scale_marks_and_links(servos, geometry):
    root = ET.parse(IMG / "angle_template.svg").getroot()
    assert root.get("width") == "595.275591pt" and root.get("height") == "841.889764pt"   # A4: 210 x 297 mm
    x0, y0, x1, y1 = segment(root, "scale_bar")
    assert y0 == y1 and abs(abs(x1 - x0) - 50.0) < 1e-3
    links = (geometry.l11, geometry.l12, geometry.l21, geometry.l22)
    texts = " ".join(t.text or "" for t in root.iter(f"{SVG_NS}text"))
    for k, name in enumerate(servos.joint_names):
        assert name in texts
        for deg in (-45, 0, 45):
            ax, ay, ex, ey = segment(root, f"mark_{name}_{deg:+d}")
            angle = math.degrees(math.atan2(ex - ax, ay - ey))   # from the downward vertical, + to the right
            assert abs(angle - deg) < 1e-3, (name, deg, angle)
        ax, ay, ex, ey = segment(root, f"link_{name}")
        assert abs(math.hypot(ex - ax, ey - ay) - 1000 * links[k]) < 1e-3 and abs(ex - ax) < 1e-6
