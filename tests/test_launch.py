"""The launch files of watschel_bringup (issue 10). launch and launch_ros are not on PyPI, so each file is
read as source (ast, without importing launch): every package, executable and parameter file it names
must be in the colcon install, and every parameter it or its parameter files set must be one the node
declares (checked on the running node, started from the install, over its parameter services). Where
launch_ros imports (a full ROS 2 install), each launch file is also run."""
import ast
import os
import re
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.srv import ListParameters
from rclpy.parameter import parameter_value_to_python

from conftest import ROOT, call_service, get_parameters, ros_shell, sh

BRINGUP = ROOT / "watschel_bringup"
LAUNCH_FILES = sorted((BRINGUP / "launch").glob("*.launch.py"))


RCLPY_PARAMETERS = {"use_sim_time", "start_type_description_service"}  # declared by every rclpy node


@dataclass
class LaunchedNode:
    """One launch_ros Node(...) of a launch file, as written there."""

    package: str
    executable: str
    param_files: list = field(default_factory=list)   # (package, name): share/<package>/config/<name>
    param_names: list = field(default_factory=list)   # set by the launch file itself ({name: ...})


def _name(func: ast.expr) -> str:
    return func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else ""


def _text(path: Path, node: ast.expr) -> str:
    assert isinstance(node, ast.Constant) and isinstance(node.value, str), \
        f"{path.name}:{node.lineno}: {ast.unparse(node)} must be a string literal for this test to check it"
    return node.value


def _node(path: Path, call: ast.Call) -> LaunchedNode:
    kw = {k.arg: k.value for k in call.keywords}
    n = LaunchedNode(_text(path, kw["package"]), _text(path, kw["executable"]))
    params = kw.get("parameters", ast.List(elts=[]))
    assert isinstance(params, ast.List), f"{path.name}:{call.lineno}: parameters must be a list"
    for item in params.elts:
        if isinstance(item, ast.Call) and _name(item.func) == "config":
            n.param_files.append(tuple(_text(path, a) for a in item.args))
        elif isinstance(item, ast.Dict):
            n.param_names += [_text(path, k) for k in item.keys]
        else:
            raise AssertionError(f"{path.name}:{item.lineno}: parameters entry {ast.unparse(item)} is neither "
                                 "config(package, file) nor a {name: value} dict")
    return n


def read_launch(path: Path) -> tuple[list[LaunchedNode], set]:
    """The Nodes of a launch file and the packages whose share directory it names."""
    calls = [c for c in ast.walk(ast.parse(path.read_text(), str(path))) if isinstance(c, ast.Call)]
    nodes = [_node(path, c) for c in calls if _name(c.func) == "Node"]
    shares = {pkg for n in nodes for pkg, _ in n.param_files}
    shares |= {c.args[0].value for c in calls if _name(c.func) == "get_package_share_directory"
               and isinstance(c.args[0], ast.Constant)}
    return nodes, shares


def all_nodes() -> dict:
    """(package, executable) -> LaunchedNode over every launch file (param files and names merged)."""
    out = {}
    for path in LAUNCH_FILES:
        for n in read_launch(path)[0]:
            m = out.setdefault((n.package, n.executable), LaunchedNode(n.package, n.executable))
            m.param_files += [f for f in n.param_files if f not in m.param_files]
            m.param_names += [p for p in n.param_names if p not in m.param_names]
    return out


def flat(params: dict, prefix: str = "") -> dict:
    """Nested ros__parameters as ROS names them: {'mapping': {'hip_z': 0.08}} -> {'mapping.hip_z': 0.08}."""
    out = {}
    for k, v in params.items():
        out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def file_parameters(path: Path) -> dict:
    data = yaml.safe_load(path.read_text())
    assert list(data) == ["/**"], f"{path}: keyed '/**:' so it applies under any node name"
    return flat(data["/**"]["ros__parameters"])


def test_the_launch_files_exist_and_are_installed(colcon_ws):
    assert {p.name for p in LAUNCH_FILES} == {"twin.launch.py", "robot.launch.py"}
    share = colcon_ws / "install/watschel_bringup/share/watschel_bringup"
    for path in LAUNCH_FILES:
        assert (share / "launch" / path.name).read_text() == path.read_text()
    for path in (BRINGUP / "config").glob("*.yaml"):
        assert (share / "config" / path.name).read_text() == path.read_text()


def test_launch_files_name_what_the_install_has(colcon_ws):
    install = colcon_ws / "install"
    for path in LAUNCH_FILES:
        nodes, shares = read_launch(path)
        assert nodes, f"{path.name} starts no node"
        for pkg in shares | {n.package for n in nodes}:
            assert (install / pkg / "share/ament_index/resource_index/packages" / pkg).is_file(), \
                f"{path.name}: package {pkg} is not in the install"
        for n in nodes:
            exe = install / n.package / "lib" / n.package / n.executable
            assert exe.is_file() and os.access(exe, os.X_OK), f"{path.name}: no executable {n.package}/{n.executable}"
            assert n.param_files, f"{path.name}: {n.executable} gets no parameter file"
            for pkg, name in n.param_files:
                assert (install / pkg / "share" / pkg / "config" / name).is_file(), \
                    f"{path.name}: {n.executable}: no parameter file share/{pkg}/config/{name} in the install"
    # robot.launch.py takes the serial port as a launch argument and hands it to the bridge
    robot = {n.executable: n for n in read_launch(BRINGUP / "launch/robot.launch.py")[0]}
    assert "port" in robot["servo_bridge_node"].param_names


def test_every_parameter_file_is_used_and_commented():
    used = {name for n in all_nodes().values() for pkg, name in n.param_files if pkg == "watschel_bringup"}
    files = sorted((BRINGUP / "config").glob("*.yaml"))
    assert {p.name for p in files} == used, "a parameter file no launch file uses, or a missing one"
    for path in files:
        names = set(file_parameters(path))
        lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        for ln in lines[2:]:  # after '/**:' and 'ros__parameters:'
            assert " # " in ln, f"{path.name}: '{ln.strip()}' has no comment saying its unit or meaning"
        assert len(lines) - 2 == len(names), path


def _declared(node, ex, name: str, proc) -> dict:
    """name -> value of every parameter the running node `name` declared (its parameter services)."""
    def alive():
        return proc.poll() is None

    names = list(call_service(node, ex, ListParameters, f"/{name}/list_parameters", ListParameters.Request(),
                              wait=30.0, alive=alive).result.names)
    values = get_parameters(node, ex, name, names, wait=30.0, alive=alive)
    return {n: parameter_value_to_python(v) for n, v in zip(names, values)}


def _same(a, b) -> bool:
    """A declared value (arrays as array.array) equals the YAML's."""
    return list(a) == list(b) if isinstance(b, list) else a == b


def test_every_parameter_set_is_one_the_node_declares(colcon_ws, ros_node, tmp_path):
    """Each launched node, started from the install with its parameter files as the launch file gives them:
    it runs, it declares every parameter the files and the launch file set, and it read the files' values."""
    node, _, ex = ros_node
    install = colcon_ws / "install"
    procs = {}
    for (pkg, exe), n in all_nodes().items():
        name = f"launch_test_{exe}_{os.getpid()}"
        files = " ".join(f"--params-file {install / p / 'share' / p / 'config' / f}" for p, f in n.param_files)
        log = open(tmp_path / f"{exe}.log", "w")
        procs[name] = (n, subprocess.Popen(["bash", "-c", ros_shell(colcon_ws, f"exec {install / pkg / 'lib' / pkg / exe} "
                                                                          f"--ros-args {files} -r __node:={name}")],
                                           cwd="/tmp", stdout=log, stderr=subprocess.STDOUT), log)
    try:
        for name, (n, proc, log) in procs.items():
            try:
                declared = _declared(node, ex, name, proc)
            finally:
                assert proc.poll() is None, (n.executable, (tmp_path / f"{n.executable}.log").read_text())
            for pkg, f in n.param_files:
                in_file = file_parameters(install / pkg / "share" / pkg / "config" / f)
                for key, value in in_file.items():
                    assert key in declared, f"{f}: {n.executable} declares no parameter '{key}'"
                    assert _same(declared[key], value), (f, key, declared[key], value)
                if pkg == "watschel_bringup":  # the node's own file lists all it declares
                    missing = set(declared) - set(in_file) - RCLPY_PARAMETERS
                    assert not missing, f"{f} lacks {sorted(missing)}, which {n.executable} declares"
            for key in n.param_names:
                assert key in declared, f"launch file: {n.executable} declares no parameter '{key}'"
    finally:
        for n, proc, log in procs.values():
            proc.send_signal(signal.SIGTERM)
        for n, proc, log in procs.values():
            assert proc.wait(20) == 0, (n.executable, (tmp_path / f"{n.executable}.log").read_text())
            log.close()


RUN_LAUNCH = """
import sys
from launch import LaunchDescription, LaunchService
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource

ls = LaunchService()
ls.include_launch_description(LaunchDescription([IncludeLaunchDescription(
    PythonLaunchDescriptionSource(sys.argv[1]),
    launch_arguments=[tuple(a.split(":=", 1)) for a in sys.argv[2:]])]))
sys.exit(ls.run())
"""


@pytest.mark.parametrize("name, args, started", [
    ("twin.launch.py", [], {"keyframe_publisher", "twin_node"}),
    ("twin.launch.py", ["source:=lip"], {"lip_node", "ik_node", "twin_node"}),
    ("robot.launch.py", ["port:=/dev/watschel_test_no_such_port"], {"keyframe_publisher", "servo_bridge_node"}),
])
def test_the_launch_file_runs_where_launch_ros_imports(colcon_ws, tmp_path, name, args, started):
    """What `ros2 launch watschel_bringup <name> <args>` does: the nodes start, run, and stop on Ctrl-C."""
    r = sh(ros_shell(colcon_ws, "python -c 'import launch, launch_ros'"), cwd="/tmp", timeout=60)
    if r.returncode != 0:
        reason = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit code {r.returncode}"
        pytest.skip("launch_ros does not import here (launch and launch_ros are not on PyPI; a full ROS 2 "
                    f"install has them): {reason}")
    launch = colcon_ws / "install/watschel_bringup/share/watschel_bringup/launch" / name
    script = tmp_path / "run_launch.py"
    script.write_text(RUN_LAUNCH)
    log = tmp_path / "launch.log"
    with open(log, "w") as fh:
        p = subprocess.Popen(["bash", "-c", ros_shell(colcon_ws, f"exec python {script} {launch} {' '.join(args)}")],
                             cwd="/tmp", stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            time.sleep(10.0)
            running = p.poll() is None
            os.killpg(p.pid, signal.SIGINT)  # Ctrl-C in a terminal: to launch and every node of its group
            code = p.wait(40)
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    out = log.read_text()
    assert running, out
    for exe in started:
        assert re.search(rf"\[{exe}-\d+\]: process started", out), (exe, out)
    assert not started ^ set(re.findall(r"\[(\w+)-\d+\]: process started", out)), out
    assert "process has died" not in out and "failed to terminate" not in out and "Traceback" not in out, out
    assert len(re.findall(r"process has finished cleanly", out)) == len(started), out
    complaints = [ln for ln in out.splitlines() if re.match(r"\[(WARNING|ERROR)\] \[launch", ln)
                  and "user interrupted with ctrl-c" not in ln]
    assert not complaints, out  # e.g. "Parameter file path is not a file"
    assert code == 0, out
