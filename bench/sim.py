#!/usr/bin/env python3
"""Twin benchmark: episodes/s per core of the per-step Python loop, the sequential Twin and the batched
native path (watschel_sim.batch), native threads 2 vs 1, the twin's real-time factor on one core and where
a step goes (MuJoCo's timers, solver variants), `tune` throughput per backend, and the numerical-stability
measurements behind the twin's units and timestep (docs/sim.md). Ratios within one run; times per core
are CPU seconds of this process (the machine is shared), wall times are printed beside them.

    .venv/bin/python bench/sim.py [--quick]
"""
import argparse
import json
import os
import resource
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout
from mujoco.batch import Batch
from tqdm import tqdm

from watschel_keyframes.gait import load_gait
from watschel_sim.batch import Episode, run_batch
from watschel_sim.model import hinge_map, load_spec, load_twin_config
from watschel_sim.tune import TuneSettings, default_perturbations, tune
from watschel_sim.twin import Twin
from watschel_sim.walk import gait_sequences, perturbed_twin, play_chunks, walk

ROOT = Path(__file__).resolve().parents[1]
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


class Clock:
    """Wall and CPU seconds (all threads of this process) of a block."""

    def __enter__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall, self.cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu


def real_time_factor(seq, repeats=3):
    """Best of `repeats`: Twin.play of the paper gait (wall and CPU), and the same controls in one bare rollout."""
    twin = Twin()
    twin.play(seq, duration=0.5)  # warm up
    best_cpu, runs = np.inf, []
    for _ in range(repeats):
        with Clock() as c:
            runs.append(twin.play(seq, settle=1.0))
        best_cpu = min(best_cpu, c.cpu)
    run = max(runs, key=lambda r: r.real_time_factor)
    m = twin.model
    twin.reset()
    state0 = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, twin.data, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    best, bare_cpu = np.inf, np.inf
    for _ in range(repeats):
        with Clock() as c:
            rollout.rollout(m, mujoco.MjData(m), state0[None], run.ctrl[None])
        best, bare_cpu = min(best, c.wall), min(bare_cpu, c.cpu)
    return {"twin_play_rtf": run.real_time_factor, "twin_play_rtf_cpu": run.duration / best_cpu,
            "bare_rollout_rtf": run.duration / best, "bare_rollout_rtf_cpu": run.duration / bare_cpu,
            "twin_overhead": best_cpu / bare_cpu, "sim_s": run.duration,
            "us_per_step": 1e6 * run.wall_time / len(run.time), "us_per_step_cpu": 1e6 * best_cpu / len(run.time),
            "goal_rtf": 60.0, "load_average": os.getloadavg()[0]}


def episode_throughput(quick=False):
    """Open-loop 5 s episodes of the paper gait on the tuner's 7 twins (x `rounds`): per-step Python loop
    (Twin(stepping="python")), the sequential Twin (mujoco.rollout per 0.25 s chunk), and the batched native
    path on 1 and 2 threads; episodes per CPU second (per core), the ratios, and the largest gCoM difference
    of the batched runs from the Python loop's."""
    rounds = 1 if quick else 2
    gait = load_gait("paper")
    twins = [perturbed_twin(None, p) for p in default_perturbations()]
    eps = []
    for _ in range(rounds):
        for tw in twins:
            seqs, plan = gait_sequences(tw, gait, "sim", duration=5.0)
            eps.append(Episode(tw, seqs, plan.seconds))
    out, ref = {}, []
    for stepping in ("python", "native"):
        with Clock() as c:
            for e in tqdm(eps, desc=f"episodes, {stepping} Twin", unit="episode", leave=False):
                e.twin.stepping = stepping
                run = play_chunks(e.twin, e.seqs, e.seconds)
                if stepping == "python":
                    ref.append(run)
                e.twin.stepping = "native"
        out[stepping] = c
    run_batch(eps[:2], nthread=1)   # warm up
    for nthread in (1, 2):
        best = None
        for _ in range(2):   # best of 2: the machine is shared
            with Clock() as c:
                run_batch(eps, nthread=nthread)
            best = c if best is None or c.wall < best.wall else best
        out[f"batch_{nthread}"] = best
    full = run_batch(eps, nthread=2, record="full")
    diff = max(float(np.abs(f.gcom - r.gcom).max()) for f, r in zip(full, ref))
    n = len(eps)
    per_core = {k: n / c.cpu for k, c in out.items()}
    return {"episodes": n, "episode_s": 5.0,
            "episodes_per_cpu_s": per_core, "episodes_per_wall_s": {k: n / c.wall for k, c in out.items()},
            "batch_1_thread_over_python_loop_per_core": per_core["batch_1"] / per_core["python"],
            "batch_1_thread_over_sequential_twin_per_core": per_core["batch_1"] / per_core["native"],
            "goal_batch_over_python_loop": 3.0,
            "threads_2_over_1_wall": out["batch_1"].wall / out["batch_2"].wall, "goal_threads_2_over_1": 1.8,
            "cores_busy_2_threads": out["batch_2"].cpu / out["batch_2"].wall,
            "max_gcom_diff_batch_vs_python_loop_m": diff, "load_average": os.getloadavg()[0]}


def _timed_variant(ctrl, edit=None, spec=None, repeats=3):
    """µs per step (CPU, best of repeats) of a fresh twin's model (edited) on `ctrl`, and its gCoM rows."""
    twin = Twin(spec=spec) if spec is not None else Twin()
    if edit is not None:
        edit(twin.model)
    m = twin.model
    twin.reset()
    s0 = np.empty(mujoco.mj_stateSize(m, INTEGRATION))
    mujoco.mj_getState(m, twin.data, s0, INTEGRATION)
    best = np.inf
    for _ in range(repeats):
        b = Batch(m, nsim=1, nthread=1)
        b.state[:] = s0
        with Clock() as c:
            out = b.rollout(ctrl.shape[0], ctrl[None], record=("subtree_com",))
        best = min(best, c.cpu)
    return 1e6 * best / ctrl.shape[0], out["subtree_com"][0, :, m.body("base_link").id, :2]


def _flag(bit, on):
    def edit(m):
        m.opt.disableflags = (m.opt.disableflags | int(bit)) if on else (m.opt.disableflags & ~int(bit))
    return edit


def _no_pins():
    """The twin with its four parallelogram pins welded to their support bars (joints and mimic constraints
    removed, masses kept): what the pins cost."""
    spec = load_spec()
    for side in ("right", "left"):
        for level in ("upper", "lower"):
            spec.delete(spec.joint(f"{side}_{level}_pin_joint"))
            spec.delete(spec.equality(f"{side}_{level}_pin_joint_mimic"))
    for key in list(spec.keys):
        spec.delete(key)   # the standing keyframe has the old qpos size; Twin.reset stands it anyway
    return spec


def step_profile(seq):
    """Where one step of the paper gait goes (MuJoCo's mjTIMER_* per step, the twin as configured) and what
    solver and model variants cost, each against the same controls: µs per step and the largest gCoM
    difference from the twin as configured."""
    twin = Twin()
    run = twin.play(seq, settle=1.0)
    m, d = twin.model, twin.data
    twin.reset()
    iterations = []
    for k in range(len(run.ctrl)):   # the timers need the per-step path
        d.ctrl[:] = run.ctrl[k]
        mujoco.mj_step(m, d)
        iterations.append(int(d.solver_niter[0]))
    timers = {}
    for name in sorted(mujoco.mjtTimer.__members__, key=lambda n: int(mujoco.mjtTimer.__members__[n])):
        i = int(mujoco.mjtTimer.__members__[name])
        t = d.timer[i] if i < len(d.timer) else None   # mjNTIMER is not a timer
        if t is not None and t.number:
            timers[name[len("mjTIMER_"):].lower()] = 1e6 * t.duration / t.number
    D = mujoco.mjtDisableBit
    variants = {
        "as configured (no islands)": dict(),
        "island discovery on (MuJoCo's default)": dict(edit=_flag(D.mjDSBL_ISLAND, False)),
        "sensors off (the batch's Outcome record)": dict(edit=_flag(D.mjDSBL_SENSOR, True)),
        "sparse Jacobian": dict(edit=lambda m: setattr(m.opt, "jacobian", int(mujoco.mjtJacobian.mjJAC_SPARSE))),
        "CG solver": dict(edit=lambda m: setattr(m.opt, "solver", int(mujoco.mjtSolver.mjSOL_CG))),
        "solver tolerance 1e-6": dict(edit=lambda m: setattr(m.opt, "tolerance", 1e-6)),
        "pins welded (not used)": dict(spec=_no_pins()),
    }
    rows, base = {}, None
    for label, kw in tqdm(variants.items(), desc="step variants", leave=False):
        us, gcom = _timed_variant(run.ctrl, **kw)
        base = (us, gcom) if base is None else base
        rows[label] = {"us_per_step_cpu": us, "rtf_cpu": 1e3 / us, "vs_configured": base[0] / us,
                       "max_gcom_diff_m": float(np.abs(gcom - base[1]).max())}
    return {"timers_us_per_step": timers, "solver_iterations_mean": float(np.mean(iterations)),
            "constraint_rows": int(d.nefc), "contacts": int(d.ncon), "variants": rows}


def rollout_scaling(nbatch=32, nstep=2000):
    twin = Twin()
    m = twin.model
    rng = np.random.default_rng(0)
    state0 = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, twin.data, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    ctrl = np.repeat(rng.uniform(lo, hi, size=(nbatch, nstep // 200, m.nu)), 200, axis=1)
    out = {1: 0.0, 2: 0.0}
    pools = {n: [mujoco.MjData(m) for _ in range(n)] for n in (1, 2)}
    for _ in range(3):  # best of 3: the machine is shared
        for nthread, datas in pools.items():
            rollout.rollout(m, datas, np.tile(state0, (nbatch, 1)), ctrl[:, :10])  # warm up the pool
            t = time.perf_counter()
            rollout.rollout(m, datas, np.tile(state0, (nbatch, 1)), ctrl)
            out[nthread] = max(out[nthread], nbatch * nstep / (time.perf_counter() - t))
    return {"steps_per_s_1_thread": out[1], "steps_per_s_2_threads": out[2], "ratio_2_over_1": out[2] / out[1]}


def stability(seq, timesteps=(0.0005, 0.001, 0.002)):
    """SI units, unscaled: mimic-constraint error, sole penetration and warnings per timestep."""
    rows = []
    base = load_twin_config()
    for dt in timesteps:
        cfg = type(base)(**{**base.__dict__, "timestep": dt,
                            "equality_solref": (max(base.equality_solref[0], 2 * dt), base.equality_solref[1])})
        twin = Twin(config=cfg)
        stand = twin.hold(10.0)
        run = twin.play(seq, settle=1.0)
        _, adr, mimic = hinge_map(twin.model)
        col = {a: k for k, a in enumerate(adr)}
        err = max(np.abs(run.hinges[:, col[a1]] - (c0 + c1 * run.hinges[:, col[a2]])).max()
                  for a1, a2, c0, c1 in mimic)
        # penetration: the lowest sole point below the floor, over the stand + gait
        rows.append({"timestep_s": dt, "warnings": int(sum(w.number for w in twin.data.warning)),
                     "stand_sag_mm": 1e3 * (stand.base_pos[0, 2] - stand.base_pos[-1, 2]),
                     "gait_mimic_err_rad": float(err), "gait_fell": run.fell, "gait_dx_mm": 1e3 * (
                         run.base_pos[-1, 0] - run.base_pos[0, 0]), "rtf": run.real_time_factor})
    return rows


def scaled_spec(length: float, mass: float, scale_gravity: bool) -> mujoco.MjSpec:
    """The twin with every length x `length` and every mass x `mass` (the paper: 100 and 100, gravity kept).

    With gravity x `length` too the model is dynamically similar to the SI one (time unchanged), so any
    difference in the results is numerical. Torques scale with mass x length^2 (x gravity/length when
    gravity is kept, which the paper's servo gains cannot know; we scale them as for similarity).
    """
    spec = load_spec()
    L, M = length, mass
    torque = M * L * L
    for b in spec.bodies:
        if b.name == "world":
            continue
        b.pos = np.asarray(b.pos) * L
        b.ipos = np.asarray(b.ipos) * L
        b.mass = b.mass * M
        b.fullinertia = np.asarray(b.fullinertia) * M * L * L
    for mesh in spec.meshes:
        mesh.scale = np.asarray(mesh.scale) * L
    for g in spec.geoms:
        g.pos = np.asarray(g.pos) * L
        if g.type != mujoco.mjtGeom.mjGEOM_MESH:
            g.size = np.asarray(g.size) * L
        imp = list(g.solimp)
        imp[2] *= L  # impedance width is a distance
        g.solimp = imp
    for st in spec.sites:
        st.pos = np.asarray(st.pos) * L
        st.size = np.asarray(st.size) * L
    for j in spec.joints:
        j.armature = j.armature * torque
        j.damping = np.asarray(j.damping) * torque
        j.actfrcrange = np.asarray(j.actfrcrange) * torque  # the URDF effort, a joint-level clamp
    for a in spec.actuators:
        gp, bp = list(a.gainprm), list(a.biasprm)
        gp[0] *= torque
        bp[1] *= torque
        a.gainprm, a.biasprm = gp, bp
        a.forcerange = np.asarray(a.forcerange) * torque
    for k in spec.keys:
        q = list(k.qpos)
        q[0:3] = [v * L for v in q[0:3]]
        k.qpos = q
    if scale_gravity:
        spec.option.gravity = np.asarray(spec.option.gravity) * L
    return spec


def units(seq):
    """SI against the paper's x100 units: same keyframes, same 1 ms step. Lengths reported back in SI."""
    rows = []
    for label, L, M, grav in (("SI", 1.0, 1.0, False), ("x100, gravity x100 (similar)", 100.0, 100.0, True),
                              ("x100, gravity 9.81 (paper)", 100.0, 100.0, False)):
        twin = Twin(spec=scaled_spec(L, M, grav))
        twin.reset()
        twin.data.qpos[:] = twin.model.key_qpos[0]
        mujoco.mj_forward(twin.model, twin.data)
        stand = twin.hold(2.0)
        run = twin.play(seq, settle=1.0, stop_on_fall=False, reset=False)
        _, adr, mimic = hinge_map(twin.model)
        col = {a: k for k, a in enumerate(adr)}
        err = max(np.abs(run.hinges[:, col[a1]] - (c0 + c1 * run.hinges[:, col[a2]])).max()
                  for a1, a2, c0, c1 in mimic)
        rows.append({"units": label, "warnings": int(sum(w.number for w in twin.data.warning)),
                     "stand_sag_mm": 1e3 * (stand.base_pos[0, 2] - stand.base_pos[-1, 2]) / L,
                     "gait_dx_mm": 1e3 * (run.base_pos[-1, 0] - run.base_pos[0, 0]) / L,
                     "gait_max_tilt_rad": float(run.tilt.max()), "gait_mimic_err_rad": float(err),
                     "fell": run.fell, "rtf": run.real_time_factor})
    return rows


def _cpu_s(who) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def walk_and_tune(quick=False):
    """Walk episode real-time factor, and `watschel-sim tune` throughput (one generation, check off, the pool
    start or the twins' build included) per backend on 1 and 2 workers (processes or native threads)."""
    r = min((walk("paper", "sim", duration=5.0, compare=False) for _ in range(3)),
            key=lambda r: r.run.wall_time)
    out = {"walk_5s_rtf": r.run.real_time_factor, "walk_5s_distance_m": r.metrics["distance_m"]}
    st = dict(generations=1, population=4 if quick else 8, elite=1, episode_s=5.0, check_s=0.0)
    episodes = st["population"] * 7
    for backend in ("pool", "batch"):
        wall, cores = {}, {}
        for workers in (1, 2):
            best = np.inf
            for _ in range(2):  # best of 2: the machine is shared
                cpu0 = _cpu_s(resource.RUSAGE_CHILDREN) + _cpu_s(resource.RUSAGE_SELF)
                t = time.perf_counter()
                tune(TuneSettings(workers=workers, backend=backend, **st), progress=False)
                dt = time.perf_counter() - t
                cpu = _cpu_s(resource.RUSAGE_CHILDREN) + _cpu_s(resource.RUSAGE_SELF) - cpu0
                if dt < best:  # CPU seconds (workers and this process) per wall second: cores in use
                    best, cores[workers] = dt, cpu / dt
            wall[workers] = best
        out[backend] = {"episodes_per_s_1_worker": episodes / wall[1], "episodes_per_s_2_workers": episodes / wall[2],
                        "ratio_2_over_1": wall[1] / wall[2], "cores_used_1_worker": cores[1],
                        "cores_used_2_workers": cores[2],   # per CPU second: what a loaded machine cannot blur
                        "episodes_per_cpu_s_1_worker": episodes / (cores[1] * wall[1]),
                        "episodes_per_cpu_s_2_workers": episodes / (cores[2] * wall[2])}
    out["batch_over_pool_1_worker"] = out["batch"]["episodes_per_s_1_worker"] / out["pool"]["episodes_per_s_1_worker"]
    out["batch_over_pool_per_cpu_s_1_worker"] = (out["batch"]["episodes_per_cpu_s_1_worker"]
                                                 / out["pool"]["episodes_per_cpu_s_1_worker"])
    out["batch_over_pool_2_workers"] = (out["batch"]["episodes_per_s_2_workers"]
                                        / out["pool"]["episodes_per_s_2_workers"])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer episodes, skip the timestep sweep")
    args = ap.parse_args()
    # the real-robot timing: the profile docs/sim.md measured (the `sim` profile is now the tuned one)
    seq = load_gait(str(ROOT / "config" / "gaits" / "paper.yaml")).joint_sequence("real")
    result = {"mujoco": mujoco.__version__, "cpus": os.cpu_count(), "load_average_start": os.getloadavg()[0],
              "episodes_per_core": episode_throughput(args.quick),
              "real_time_factor_one_core": real_time_factor(seq), "step_profile": step_profile(seq),
              "rollout_2_vs_1_threads": rollout_scaling(), "walk_and_tune": walk_and_tune(args.quick)}
    if not args.quick:
        result["stability_si_units"] = stability(seq)
        result["units_si_vs_x100"] = units(seq)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
