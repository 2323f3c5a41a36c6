#!/usr/bin/env python3
"""Sweep benchmark (docs/sweeps.md): one grid of `watschel-sim sweep` run in this process, on 2 spawned
worker processes, and as Ray tasks (a local instance of 2 CPUs, or the cluster at --ray HOST:PORT), in
one run; wall times, their ratios, whether the tables are identical, and what Ray costs (import time,
start time, memory of its processes).

    .venv/bin/python bench/sweep.py [--quick] [--ray HOST:PORT]
"""
import argparse
import json
import subprocess
import sys
import time

from watschel_keyframes.gait import load_gait
from watschel_sim.executor import LocalExecutor, RayExecutor
from watschel_sim.sweep import make_grid, sweep_point, sweep_tasks


def ray_rss_mb() -> float:
    """Resident memory (MB) of the Ray processes on this machine: GCS, raylet, agents, workers."""
    out = subprocess.run(["ps", "-eo", "rss,args"], capture_output=True, text=True).stdout
    keys = ("gcs_server", "raylet", "ray::", "ray/_private", "ray/autoscaler", "ray/dashboard")
    return sum(int(line.split()[0]) for line in out.splitlines()[1:] if any(k in line for k in keys)) / 1024


def import_ray_s() -> float:
    """Seconds to import ray in a fresh interpreter, less the interpreter's own start."""
    def run(code):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        return time.perf_counter() - t
    return min(run("import ray") for _ in range(3)) - min(run("pass") for _ in range(3))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="12 points of 2 s instead of 24 of 5 s")
    ap.add_argument("--ray", default=None, metavar="HOST:PORT", help="a running cluster instead of a local instance")
    args = ap.parse_args()
    axes = {"foot": ["tpu_mat", "pla_table"], "servo_speed_deg_s": [50.0, 100.0, 200.0], "timing_scale": [0.8, 1.2]}
    if not args.quick:
        axes["friction"] = [0.9, 1.1]
    duration = 2.0 if args.quick else 5.0
    tasks = sweep_tasks(load_gait("paper"), "sim", make_grid(axes), duration)
    wall, rows = {}, {}
    for label, ex in (("in_process", LocalExecutor(1, in_process=True)), ("2_processes", LocalExecutor(2))):
        t = time.perf_counter()
        with ex:
            rows[label] = ex.map(sweep_point, tasks)
        wall[label] = time.perf_counter() - t
    t = time.perf_counter()
    with RayExecutor(args.ray, workers=2) as ex:
        started = time.perf_counter() - t
        rss = ray_rss_mb()
        t1 = time.perf_counter()
        rows["ray"] = ex.map(sweep_point, tasks)
        wall["ray_map"] = time.perf_counter() - t1
        cpus = ex.workers
    wall["ray"] = time.perf_counter() - t
    print(json.dumps({
        "points": len(tasks), "episode_s": duration, "ray_cluster": args.ray or f"local instance, {cpus} CPUs",
        "wall_s": {k: round(v, 2) for k, v in wall.items()}, "ray_start_s": round(started, 2),
        "points_per_s": {k: round(len(tasks) / v, 2) for k, v in wall.items()},
        "ratio_in_process_over_2_processes": round(wall["in_process"] / wall["2_processes"], 2),
        "ratio_in_process_over_ray": round(wall["in_process"] / wall["ray"], 2),
        "ratio_in_process_over_ray_map": round(wall["in_process"] / wall["ray_map"], 2),
        "identical_tables": rows["in_process"] == rows["2_processes"] == rows["ray"],
        "ray_processes_rss_mb": round(rss, 1), "import_ray_s": round(import_ray_s(), 2)}, indent=2))


if __name__ == "__main__":
    main()
