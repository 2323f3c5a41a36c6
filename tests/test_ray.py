"""Sweeps and tuning on a real Ray cluster: two nodes on this machine (ray.cluster_utils.Cluster, 1 CPU and a
small object store each). The sweep's CSV equals the local one; a worker node removed in the middle of a
sweep leaves the result unchanged, every grid point exactly once; task errors surface as the task's own."""
import dataclasses
import math

import pytest

from watschel_keyframes.gait import gait_path, load_gait
from watschel_sim.cli import main
from watschel_sim.executor import RayExecutor
from watschel_sim.sweep import make_grid, sweep_point, sweep_tasks, write_results
from watschel_sim.tune import TuneSettings, _episode, _init_worker, tune
from watschel_sim.walk import Perturbation

MB = 1024 ** 2
NODE = {"num_cpus": 1, "object_store_memory": 80 * MB}
GRID = ["--feet", "tpu_mat,pla_table", "--servo-speeds", "50,100", "--friction", "0.9,1.1", "--duration", "1"]


@pytest.fixture(scope="module")
def cluster():
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args=dict(NODE, include_dashboard=False))
    c.add_node(**NODE)
    c.wait_for_nodes()
    yield c
    c.shutdown()


def test_sweep_on_two_nodes_equals_local(cluster, tmp_path):
    local, ray = tmp_path / "local", tmp_path / "ray"
    assert main(["sweep", *GRID, "--workers", "1", "--out", str(local), "--quiet", "--no-plots"]) == 0
    assert main(["sweep", *GRID, "--ray", cluster.address, "--out", str(ray), "--quiet", "--no-plots"]) == 0
    assert (ray / "results.csv").read_bytes() == (local / "results.csv").read_bytes()
    assert len((local / "results.csv").read_text().splitlines()) == 1 + 8


def test_task_errors_surface_as_the_tasks_own(cluster):
    with RayExecutor(cluster.address) as ex:
        assert ex.workers == 2
        items = [3000, 5, 2000, 1, 700, 10]
        assert ex.map(math.factorial, items) == [math.factorial(x) for x in items]
        with pytest.raises(ValueError) as e:
            ex.map(math.sqrt, [4.0, -1.0, 9.0])
        assert str(e.value) == "math domain error"   # the task's type and message, not Ray's traceback
    # a worker setup that fails (the tuner's twins of an unknown foot): raised by the first task, not retried
    setup = (_init_worker, (str(gait_path("paper")), "steel", [Perturbation()]))
    with pytest.raises(ValueError, match="unknown foot design 'steel'"), RayExecutor(cluster.address, setup) as ex:
        ex.map(_episode, [({}, None, 0, 0.5)] * 4)


def test_tune_on_ray_equals_local(cluster):
    st = TuneSettings(generations=2, population=2, elite=1, episode_s=0.5, check_s=0.5, workers=1, seed=4)
    local = tune(st, progress=False).as_dict()
    on_ray = tune(dataclasses.replace(st, workers=0), progress=False, ray_address=cluster.address).as_dict()
    assert on_ray.pop("workers") == 2 and local.pop("workers") == 1
    on_ray["settings"].pop("workers"), local["settings"].pop("workers")
    assert on_ray == local


def test_worker_node_lost_mid_sweep(cluster, tmp_path):
    """A third node joins, takes part, and is removed after k results: Ray runs its tasks again elsewhere
    (max_retries); the table equals the local one, each point once, each result counted once."""
    gait = load_gait("paper")
    grid = make_grid({"foot": ["tpu_mat", "pla_table"], "timing_scale": [0.8, 1.0, 1.25], "friction": [0.9, 1.1]})
    tasks = sweep_tasks(gait, "sim", grid, 1.5)
    expect = [sweep_point(t) for t in tasks]
    node = cluster.add_node(**NODE)
    cluster.wait_for_nodes()
    seen, removed, last = [], [], [0]
    with RayExecutor(cluster.address) as ex:
        assert ex.workers == 3
        ex.map(math.factorial, [20000] * 6)   # every node's worker process started before the sweep

        def arrived(i, row):
            seen.append(i)
            mine = ex.nodes.get(node.node_id, 0)
            if not removed and len(seen) >= 3 and mine > last[0]:   # this result came from the third node,
                cluster.remove_node(node)     # which runs its next task now: its raylet and workers are killed
                removed.append(len(seen))
            last[0] = mine

        rows = ex.map(sweep_point, tasks, on_result=arrived)
        import ray

        alive = [n["Alive"] for n in ray.nodes() if n["NodeID"] == node.node_id]
    assert removed, f"the third node delivered no result before the sweep ended: {ex.nodes}"
    assert alive == [False]
    assert sorted(seen) == list(range(len(tasks))) and len(seen) == len(tasks) == 12   # nothing twice, none lost
    assert sum(ex.nodes.values()) == len(tasks) and ex.nodes[node.node_id] < len(tasks)
    assert rows == expect
    a, b = write_results(rows, tmp_path / "ray.csv"), write_results(expect, tmp_path / "local.csv")
    assert a.read_bytes() == b.read_bytes()

