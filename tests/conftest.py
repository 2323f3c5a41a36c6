"""Shared fixtures: geometry, calibration, and real ROS 2 processes over DDS (loopback, own domain)."""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

# the emulated-chip fixtures (chip, bridge) for every test module
pytest_plugins = ["conftest_firmware"]

ROOT = Path(__file__).resolve().parents[1]

# Same isolation as `make test` when pytest is run directly.
os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 100)))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


PACKAGES = sorted(p.parent.name for p in ROOT.glob("watschel_*/package.xml"))


def sh(cmd, cwd, env=None, timeout=300):
    return subprocess.run(["bash", "-c", cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="session")
def colcon_ws(tmp_path_factory):
    """`colcon build` of every package, once per session (test_packaging, test_launch): the workspace folder."""
    ws = tmp_path_factory.mktemp("colcon")
    colcon = Path(sys.executable).parent / "colcon"
    r = sh(f"{colcon} --log-base {ws}/log build --base-paths {' '.join(str(ROOT / p) for p in PACKAGES)} "
           f"--build-base {ws}/build --install-base {ws}/install", cwd=ws)
    assert r.returncode == 0, r.stdout + r.stderr
    return ws


def ros_shell(ws, body):
    """A bash that sourced the workspace like a ROS user (setup.bash without `set -u`)."""
    venv = Path(sys.executable).parent.parent
    return f"source {venv}/bin/activate; export AMENT_PREFIX_PATH={venv}; source {ws}/install/setup.bash; {body}"


@pytest.fixture(scope="session")
def geometry():
    from watschel_core.config import load_geometry
    return load_geometry()


@pytest.fixture(scope="session")
def servos():
    from watschel_core.config import load_servos
    return load_servos()


class NodeProcess:
    """A Watschel node started as `python -m <module> --ros-args ...` in its own process."""

    def __init__(self, module: str, params: dict | None = None, log_dir: Path | None = None, extra=()):
        args = [sys.executable, "-m", module, "--ros-args"]
        for k, v in (params or {}).items():
            args += ["-p", f"{k}:={v}"]
        args += list(extra)
        self.log = (log_dir or Path("/tmp")) / f"{module.replace('.', '_')}-{os.getpid()}-{time.time_ns()}.log"
        self._fh = open(self.log, "w")
        self.proc = subprocess.Popen(args, stdout=self._fh, stderr=subprocess.STDOUT, cwd=ROOT)

    def output(self) -> str:
        self._fh.flush()
        return self.log.read_text()

    def wait_for_output(self, text: str, timeout: float = 20.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in self.output():
                return True
            if self.proc.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def stop(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._fh.close()
        return self.proc.returncode


@pytest.fixture
def start_node(tmp_path):
    """start_node(module, params) -> NodeProcess; every node is stopped (SIGTERM) after the test."""
    started = []

    def _start(module, params=None, extra=()):
        n = NodeProcess(module, params, tmp_path, extra)
        started.append(n)
        return n

    yield _start
    for n in started:
        n.stop()


@pytest.fixture
def ros_node():
    """An rclpy node in a fresh context of this test process: (node, context, executor)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f"test_{os.getpid()}_{time.time_ns()}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    yield node, ctx, ex
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def spin_for(executor, predicate, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while not predicate() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    return predicate()


def parameter_value(v):
    """A Python value as the rcl_interfaces ParameterValue a ROS tool would send (bool, int, float, str, lists)."""
    from rcl_interfaces.msg import ParameterType as T
    from rcl_interfaces.msg import ParameterValue
    if isinstance(v, bool):
        return ParameterValue(type=T.PARAMETER_BOOL, bool_value=v)
    if isinstance(v, int):
        return ParameterValue(type=T.PARAMETER_INTEGER, integer_value=v)
    if isinstance(v, float):
        return ParameterValue(type=T.PARAMETER_DOUBLE, double_value=v)
    if isinstance(v, str):
        return ParameterValue(type=T.PARAMETER_STRING, string_value=v)
    if all(isinstance(x, str) for x in v) and v:
        return ParameterValue(type=T.PARAMETER_STRING_ARRAY, string_array_value=v)
    if all(isinstance(x, int) and not isinstance(x, bool) for x in v) and v:
        return ParameterValue(type=T.PARAMETER_INTEGER_ARRAY, integer_array_value=v)
    return ParameterValue(type=T.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(x) for x in v])


def call_service(node, executor, srv_type, name: str, request, timeout: float = 10.0, tries: int = 3,
                 wait: float = 10.0, alive=None, client=None):
    """The response to `request` on service `name`, sent again when no answer came within `timeout` s,
    up to `tries` sends in all.

    Why resend: a DDS service can lose the response to a client whose response reader the server has
    not matched yet (`service_is_ready` sees only the request side); seen on a loaded CI machine, where
    twin_node's get_parameters went unanswered for 20 s. Only idempotent calls may go through here:
    the parameter services' get / list / set (setting the same value again gives the same state; a node
    that republishes on a change may republish once more). Every send is a new `call_async` on the same
    client (the server answers each); an answer to an earlier send counts too.

    Waits up to `wait` s for the service (spinning `executor`), stopping early when `alive()` is False
    (e.g. the server's process ended). Uses `client` when given, else creates one and destroys it.
    Raises AssertionError naming the service, the tries and the time waited when nothing answered."""
    def dead():
        return alive is not None and not alive()

    own = client is None
    if own:
        client = node.create_client(srv_type, name)
    futures = []
    try:
        t0 = time.monotonic()
        spin_for(executor, lambda: client.service_is_ready() or dead(), wait)
        if not client.service_is_ready():
            why = "its server's process ended" if dead() else f"not up within {wait:g} s"
            raise AssertionError(f"no service {name}: {why}")
        t1 = time.monotonic()
        for _ in range(tries):
            futures.append(client.call_async(request))
            if spin_for(executor, lambda: any(f.done() for f in futures), timeout):
                return next(f for f in futures if f.done()).result()
        raise AssertionError(f"no answer from {name} in {tries} tries of {timeout:g} s "
                             f"({time.monotonic() - t1:.1f} s of calls, {time.monotonic() - t0:.1f} s in all)")
    finally:
        for f in futures:
            if not f.done():
                client.remove_pending_request(f)
        if own:
            node.destroy_client(client)


def _parameter_service(node_name_or_service: str, kind: str) -> str:
    """'/lip_node/set_parameters' stays as it is; 'lip_node' or '/lip_node' becomes '/lip_node/<kind>'."""
    if node_name_or_service.endswith(f"/{kind}"):
        return node_name_or_service
    return f"/{node_name_or_service.strip('/')}/{kind}"


def set_parameters(node, executor, node_name_or_service: str, params: dict, timeout: float = 10.0, **kw):
    """SetParameters on a node ('lip_node') or its service ('/lip_node/set_parameters'): the per-parameter
    results (rcl_interfaces SetParametersResult), in the order of `params`. Resent as `call_service` does
    (`timeout` per try; `tries`, `wait`, `alive`, `client` pass through): setting is idempotent."""
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters
    req = SetParameters.Request(parameters=[Parameter(name=k, value=parameter_value(v)) for k, v in params.items()])
    service = _parameter_service(node_name_or_service, "set_parameters")
    return call_service(node, executor, SetParameters, service, req, timeout=timeout, **kw).results


def get_parameters(node, executor, node_name_or_service: str, names, timeout: float = 10.0, **kw):
    """GetParameters of `names` on a node ('lip_node') or its service ('/lip_node/get_parameters'): the
    rcl_interfaces ParameterValue list, in the order of `names`. Resent as `call_service` does."""
    from rcl_interfaces.srv import GetParameters
    service = _parameter_service(node_name_or_service, "get_parameters")
    req = GetParameters.Request(names=list(names))
    return call_service(node, executor, GetParameters, service, req, timeout=timeout, **kw).values
