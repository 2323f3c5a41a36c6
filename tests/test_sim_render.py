"""watschel-sim render: offscreen PNG + MP4 (EGL, falling back to OSMesa) and its argument checks (issue 4)."""
import json
import subprocess
import sys

import imageio.v2 as imageio
import imageio_ffmpeg

from conftest import ROOT

CLI = [sys.executable, "-m", "watschel_sim.cli", "render"]


def test_render_writes_png_and_mp4(tmp_path):
    png, mp4 = tmp_path / "run.png", tmp_path / "run.mp4"
    out = subprocess.run(CLI + ["--profile", "real", "--cycles", "0", "--stand", "0.2", "--settle", "0", "--fps", "10",
                                "--width", "160", "--height", "128", "--out", str(mp4), "--png", str(png)],
                         capture_output=True, text=True, cwd=ROOT, timeout=110)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["backend"] in ("egl", "osmesa") and not info["fell"] and info["frames"] >= 10
    img = imageio.imread(png)
    assert img.shape == (128, 160, 3) and img.std() > 10  # a scene, not a blank frame
    assert mp4.stat().st_size > 1000
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert frames == info["frames"] and seconds > 1.0


def test_render_rejects_bad_arguments(tmp_path):
    for args, message in ((["--cycles", "-1"], "argument --cycles: must be an integer >= 0"),
                          (["--foot", "steel"], "unknown foot design 'steel'"),
                          (["--stand", "-1"], "argument --stand: must be >= 0 s")):
        out = subprocess.run(CLI + args + ["--out", str(tmp_path / "x.mp4"), "--png", str(tmp_path / "x.png")],
                             capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert out.returncode == 2 and message in out.stderr, out.stderr
