"""Run one picklable top-level function over a list of picklable items, in local worker processes or as
Ray tasks on a cluster, and get the results in submission order.

    from watschel_sim.executor import make_executor
    with make_executor(workers=2, ray_address=None, setup=(init, args)) as ex:   # or ray_address="HEAD:6379"
        rows = ex.map(fn, items, on_result=lambda i, row: bar.update(1))

`fn` and `setup`'s function must be module-level functions of an installed module (they are sent by
reference: every worker imports them), the items and `setup`'s arguments plain picklable data. `setup`
(function, args) builds per-worker state once per worker process before its first task (the twins of
`tune`); a setup that fails is raised by the first task, never retried forever.

- `LocalExecutor(workers)`: `workers` spawned processes (multiprocessing "spawn", pool_context), one
  worker included (as `tune --workers 1` always ran); `in_process=True`: the tasks run in this process
  instead (sweep and sweep-speed with one worker). Ctrl-C terminates the workers.
- `RayExecutor(address)`: each item is one Ray task (max_retries=MAX_RETRIES: the tasks of a node
  that dies are run again on another), on the cluster at `address` ("HOST:PORT", the head's
  `ray start --head --port=6379`) or on a local Ray instance (address None). Results are gathered
  by task index: a retried task's result is taken once, none is lost. `ray` is imported only here,
  when a RayExecutor starts: importing it costs about 0.3-0.7 s and 60 MB, and a local instance
  starts about 8 processes holding about 0.55-0.63 GB (docs/sweeps.md).

Deterministic in the sense the callers need: `map` returns [fn(item) for item in items] whatever the
number of workers or nodes, as long as fn(item) depends on the item (and the setup) alone.
"""
from __future__ import annotations

import logging
import multiprocessing as mp
import os
import socket
import threading
import uuid

MAX_RETRIES = 5          # Ray: runs of a task whose worker or node died, before the map fails
CONNECT_TIMEOUT_S = 5.0  # s to reach the head's port before ray.init is tried
RAY_HINT = "start one with `ray start --head --port=6379` (docs/sweeps.md)"
TERMINATE_TIMEOUT_S = 30.0   # s: Pool.terminate's last step (joining its task-handler thread) once hung past pytest's 300 s
AUTH_HINT = "RAY_AUTH_MODE=token here too, with the head's ~/.ray/auth_token (docs/sweeps.md)"

_STATE: dict = {}  # per worker process: the setup's token and its error, if it failed


def pool_context():
    """multiprocessing context for episode workers: spawn. Not "fork": a parent with threads (rclpy/DDS,
    a test runner) can leave a lock held in the forked child, which then hangs forever (seen once in
    the full test suite); with forkserver, Pool.terminate hung joining a worker (seen once too)."""
    return mp.get_context("spawn")


def check_address(text: str) -> str:
    """A Ray head address "HOST:PORT" (port 1-65535), else ValueError("must be HOST:PORT ...")."""
    host, sep, port = str(text).strip().rpartition(":")
    if "://" in str(text):
        raise ValueError(f"must be HOST:PORT of a Ray head (`ray start --head`), got {text!r} "
                         "(Ray Client ray:// addresses are not supported)")
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535 or any(c.isspace() for c in host):
        raise ValueError(f"must be HOST:PORT of a Ray head with a port in [1, 65535] "
                         f"(`ray start --head --port=6379`), got {text!r}")
    return f"{host}:{int(port)}"


def _run_setup(token, setup) -> None:
    """Build the per-worker state of `setup` once per token in this process; a failure is kept and raised
    by every task of that token (a Pool would respawn a worker whose initializer fails, forever:
    `tune --foot steel` hung that way)."""
    if _STATE.get("token") == token:
        return
    _STATE.pop("error", None)
    _STATE["token"] = token
    if setup is not None:
        fn, args = setup
        try:
            fn(*args)
        except Exception as e:  # noqa: BLE001 - raised by the tasks instead
            _STATE["error"] = e


def _call(token, setup, fn, item):
    """One task in a worker: the setup (once per process and token), then fn(item)."""
    _run_setup(token, setup)
    if "error" in _STATE:
        raise _STATE["error"]
    return fn(item)


def _pool_init(token, setup) -> None:
    _run_setup(token, setup)


def _pool_task(task):
    token, fn, item = task
    return _call(token, None, fn, item)  # the pool's initializer ran the setup of this token


class LocalExecutor:
    """`workers` spawned processes, each running `setup` once (in_process: this process). Context manager."""

    def __init__(self, workers: int, setup=None, in_process: bool = False):
        self.workers = 1 if in_process else max(1, int(workers))
        self.setup = setup
        self.in_process = bool(in_process)
        self.token = uuid.uuid4().hex
        self.pool = None

    def __enter__(self) -> "LocalExecutor":
        if not self.in_process:
            self.pool = pool_context().Pool(self.workers, initializer=_pool_init, initargs=(self.token, self.setup))
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        """Normal end: the workers exit; an error or Ctrl-C: they are terminated (nothing queued runs on)."""
        if self.pool is None:
            return
        if exc_type is None:
            self.pool.close()
        elif not self._terminated():
            self.pool = None   # the workers are gone (terminate kills them before it joins its threads)
            return
        self.pool.join()
        self.pool = None

    def _terminated(self) -> bool:
        """Pool.terminate(), given TERMINATE_TIMEOUT_S: False if it did not return. It kills the workers first
        and then joins the pool's handler threads; that join once hung (a fresh-clone CI run, 2026-12-23, a
        setup error with 2 workers; not reproduced in 8 runs), so it runs in a daemon thread that is left
        behind if it hangs."""
        t = threading.Thread(target=self.pool.terminate, name="pool-terminate", daemon=True)
        t.start()
        t.join(TERMINATE_TIMEOUT_S)
        if t.is_alive():
            logging.getLogger(__name__).warning("worker pool: terminate did not return in %g s; left behind",
                                                TERMINATE_TIMEOUT_S)
            return False
        return True

    def map(self, fn, items, on_result=None) -> list:
        """[fn(item) for item in items], computed by the workers; on_result(index, result) as each arrives."""
        items = list(items)
        out = []
        if self.pool is None:
            results = (_call(self.token, self.setup, fn, item) for item in items)
        else:
            results = self.pool.imap(_pool_task, [(self.token, fn, item) for item in items], chunksize=1)
        for i, r in enumerate(results):
            out.append(r)
            if on_result is not None:
                on_result(i, r)
        return out


class RayExecutor:
    """Each item one Ray task on the cluster at `address` (None: a local instance of `workers` CPUs, 0 = all).
    Context manager: connects on enter (ray.init), disconnects on exit (ray.shutdown, unless this process
    was already connected), cancelling the tasks still pending after an error or Ctrl-C."""

    def __init__(self, address: str | None = None, setup=None, workers: int = 0):
        try:
            self.address = None if address in (None, "") else check_address(address)
        except ValueError as e:
            raise ValueError(f"--ray: {e}") from None
        self.setup = setup
        self.local_cpus = int(workers) or None
        self.token = uuid.uuid4().hex
        self.workers = 0       # CPUs of the cluster, once connected
        self.nodes: dict = {}  # node id -> results computed there (the last map)
        self._ray = None
        self._owned = False
        self._pending: list = []

    def __enter__(self) -> "RayExecutor":
        try:
            import ray  # heavy (module doc): only when a Ray run is asked for
        except ImportError as e:
            raise RuntimeError(f"--ray needs the `ray` package (requirements.txt): {e}") from None
        self._ray = ray
        if not ray.is_initialized():
            if self.address is not None:
                reach(self.address)
                kw = {"address": self.address}
            else:
                kw = {"num_cpus": self.local_cpus, "include_dashboard": False}
            try:
                ray.init(logging_level=logging.WARNING, log_to_driver=True, **kw)
            except (ConnectionError, RuntimeError, ValueError) as e:
                where = f"the Ray cluster at {self.address}" if self.address else "a local Ray instance"
                hint = (f"; if its head uses token authentication, set {AUTH_HINT}" if self.address else "")
                raise RuntimeError(f"--ray: cannot start or join {where}: {_first_line(e)}{hint}") from None
            self._owned = True
        self.workers = int(ray.cluster_resources().get("CPU", 0))
        self._remote = ray.remote(max_retries=MAX_RETRIES, retry_exceptions=False)(_ray_task)
        self._setup_ref = ray.put(self.setup)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        ray = self._ray
        for ref in self._pending:
            ray.cancel(ref, force=True)
        self._pending = []
        if self._owned:
            ray.shutdown()
            self._owned = False

    def map(self, fn, items, on_result=None) -> list:
        """[fn(item) for item in items] as Ray tasks; on_result(index, result) once per item as it arrives.
        A task's own exception is raised as it is (its type and message); a task lost more than
        MAX_RETRIES times is a RuntimeError naming it."""
        ray = self._ray
        items = list(items)
        refs = [self._remote.remote(self.token, self._setup_ref, fn, item) for item in items]
        index = {ref: i for i, ref in enumerate(refs)}
        out, have = [None] * len(refs), [False] * len(refs)
        self._pending, self.nodes = list(refs), {}
        while self._pending:
            ready, self._pending = ray.wait(self._pending, num_returns=1)
            for ref in ready:
                i = index[ref]
                try:
                    node, value = ray.get(ref)
                except ray.exceptions.RayTaskError as e:
                    cause = getattr(e, "cause", None)
                    if isinstance(cause, Exception):
                        raise cause from None
                    raise RuntimeError(f"ray: task {i} of {len(refs)} ({_name(fn)}) failed: {_first_line(e)}") from None
                except ray.exceptions.RayError as e:
                    raise RuntimeError(f"ray: task {i} of {len(refs)} ({_name(fn)}) was lost after {MAX_RETRIES} "
                                       f"retries: {_first_line(e)}") from None
                if have[i]:  # one ref per item, each ready once: cannot happen, but never count a result twice
                    raise RuntimeError(f"ray: task {i} returned twice")
                out[i], have[i] = value, True
                self.nodes[node] = self.nodes.get(node, 0) + 1
                if on_result is not None:
                    on_result(i, value)
        return out


def _ray_task(token, setup, fn, item):
    """A Ray task: (the node it ran on, fn(item)); the setup runs once per worker process."""
    import ray

    return ray.get_runtime_context().get_node_id(), _call(token, setup, fn, item)


def reach(address: str | None) -> None:
    """ConnectionError (an OSError: one line, exit 2 in the CLIs) unless the head at `address` answers on its
    port (None or "": a local instance, nothing to reach). The CLIs call it before any work starts."""
    if not address:
        return
    host, _, port = check_address(address).rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as e:
        raise ConnectionError(f"--ray: cannot reach a Ray head at {address} ({e.strerror or e}); {RAY_HINT}") from None


def _name(fn) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', fn)}"


def _first_line(e) -> str:
    lines = [x for x in str(e).splitlines() if x.strip()]
    return lines[-1].strip() if lines else type(e).__name__


def make_executor(workers: int = 0, ray_address: str | None = None, setup=None, in_process: bool = False):
    """The executor of a CLI: ray_address None: LocalExecutor(workers, 0 = all cores; in_process: this process);
    "" (`--ray` alone): a local Ray instance of `workers` CPUs (0 = all); "HOST:PORT": that Ray cluster
    (workers: ignored)."""
    if ray_address is None:
        return LocalExecutor(workers or os.cpu_count() or 1, setup, in_process)
    return RayExecutor(ray_address or None, setup, workers=workers)
