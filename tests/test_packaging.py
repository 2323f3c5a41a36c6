"""Both install paths work: `colcon build` + the ament index (what `ros2 run` uses), and pip into a venv."""
import os
import shutil
import signal
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

from conftest import PACKAGES, ROOT, ros_shell, sh


def test_every_package_is_valid_ament_python():
    assert {"watschel_core", "watschel_ik", "watschel_keyframes", "watschel_studio", "watschel_bringup"} <= set(PACKAGES)
    for pkg in PACKAGES:
        d = ROOT / pkg
        xml = (d / "package.xml").read_text()
        assert 'format="3"' in xml and f"<name>{pkg}</name>" in xml and "ament_python" in xml
        assert (d / "resource" / pkg).is_file() and (d / pkg / "__init__.py").is_file()
        cfg = (d / "setup.cfg").read_text()
        assert f"install_scripts=$base/lib/{pkg}" in cfg and f"script_dir=$base/lib/{pkg}" in cfg


def test_colcon_install_found_by_ament_index(colcon_ws):
    lookup = ("python -c 'import sys; from ament_index_python.packages import get_package_prefix as p; "
              "print(p(sys.argv[1]))' ")
    for pkg in PACKAGES:
        r = sh(ros_shell(colcon_ws, lookup + pkg), cwd="/tmp")
        assert r.returncode == 0, r.stderr
        assert Path(r.stdout.strip()) == colcon_ws / "install" / pkg
        if pkg != "watschel_core":  # the shared base is a library only
            exes = list((colcon_ws / "install" / pkg / "lib" / pkg).iterdir())
            assert exes, f"{pkg} installs no executable"
    # the installed copy, not the source tree, is what runs; config comes from its share directory
    r = sh(ros_shell(colcon_ws, "python -c 'import watschel_core as w; print(w.__file__); print(w.config_dir())'"),
           cwd="/tmp")
    file, cfg = r.stdout.split()
    assert file.startswith(str(colcon_ws / "install")), r.stdout + r.stderr
    assert cfg == str(colcon_ws / "install/watschel_core/share/watschel_core/config")


def executables(ws):
    for pkg in PACKAGES:
        lib = ws / "install" / pkg / "lib" / pkg
        for exe in sorted(lib.iterdir()) if lib.is_dir() else ():
            yield pkg, exe


def test_ros2_run_executables_start_and_stop(colcon_ws):
    """What `ros2 run <pkg> <exe>` starts: nodes spin until SIGTERM and exit 0; CLIs answer --help."""
    for pkg, exe in executables(colcon_ws):
        if "-" in exe.name:  # command-line tool
            r = sh(ros_shell(colcon_ws, f"{exe} --help"), cwd="/tmp", timeout=60)
            assert r.returncode == 0 and "usage" in r.stdout.lower(), (exe, r.stdout, r.stderr)
            continue
        env = dict(os.environ)
        p = subprocess.Popen(["bash", "-c", ros_shell(colcon_ws, f"exec {exe}")], cwd="/tmp", env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(3.0)
        assert p.poll() is None, (exe, p.communicate()[0])
        p.send_signal(signal.SIGTERM)
        out, _ = p.communicate(timeout=20)
        assert p.returncode == 0, (exe, out)
        assert "Traceback" not in out, (exe, out)


def test_pip_install_into_fresh_venv(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys._base_executable, "-m", "venv", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    # third-party dependencies (numpy, yaml, ...) from the project venv; the Watschel packages themselves
    # are built and installed as regular (non-editable) wheels
    site = Path(subprocess.check_output([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                        text=True).strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    # build from a copy: an in-tree build would leave build/ folders in the source tree
    src = tmp_path / "src"
    for d in [*PACKAGES, "config"]:
        shutil.copytree(ROOT / d, src / d, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", *[str(src / p) for p in PACKAGES]],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    r = subprocess.run([str(venv / "bin" / "watschel-ik"), "--hip-z", "0.083", "--alpha", "0.3", "--stepp-diff",
                        "0.005", "0.005"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "right_hip_joint" in r.stdout, r.stderr
    code = ("import watschel_core, watschel_keyframes as k; print(watschel_core.__file__); print(watschel_core.config_dir());"
            "print(len(k.load_gait('paper').joint_sequence('real')))")
    r = subprocess.run([str(py), "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    file, cfg, n = r.stdout.split()
    assert file.startswith(str(venv)) and cfg == str(venv / "share/watschel_core/config") and int(n) > 8
