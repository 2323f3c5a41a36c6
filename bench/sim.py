#!/usr/bin/env python3
"""Twin benchmark: real-time factor headless on one core, mujoco.rollout on 2 threads vs 1, walk episode
and `tune` throughput on 2 processes vs 1 (docs/walk.md), and the numerical-stability measurements
behind the twin's units and timestep (docs/sim.md). Ratios within one run.

    .venv/bin/python bench/sim.py [--quick]
"""
import argparse
import json
import resource
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from watschel_keyframes.gait import load_gait
from watschel_sim.model import hinge_map, load_spec, load_twin_config
from watschel_sim.tune import TuneSettings, tune
from watschel_sim.twin import Twin
from watschel_sim.walk import walk

ROOT = Path(__file__).resolve().parents[1]


def real_time_factor(seq, repeats=3):
    """Best of `repeats`: Twin.play of the paper gait, and the same controls in one bare rollout call."""
    twin = Twin()
    twin.play(seq, duration=0.5)  # warm up
    runs = [twin.play(seq, settle=1.0) for _ in range(repeats)]
    run = max(runs, key=lambda r: r.real_time_factor)
    m = twin.model
    twin.reset()
    state0 = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, twin.data, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        rollout.rollout(m, mujoco.MjData(m), state0[None], run.ctrl[None])
        best = min(best, time.perf_counter() - t)
    return {"twin_play_rtf": run.real_time_factor, "bare_rollout_rtf": run.duration / best,
            "twin_overhead": (run.wall_time / run.duration) / (best / run.duration), "sim_s": run.duration,
            "us_per_step": 1e6 * run.wall_time / len(run.time)}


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


def walk_and_tune(quick=False):
    """Walk episode real-time factor, and `watschel-sim tune` throughput on 2 worker processes vs 1."""
    r = min((walk("paper", "sim", duration=5.0, compare=False) for _ in range(3)),
            key=lambda r: r.run.wall_time)
    out = {"walk_5s_rtf": r.run.real_time_factor, "walk_5s_distance_m": r.metrics["distance_m"]}
    st = dict(generations=1, population=4 if quick else 8, elite=1, episode_s=5.0, check_s=0.0)
    wall, cores = {}, {}
    for workers in (1, 2):
        best = np.inf
        for _ in range(2):  # best of 2: the machine is shared
            cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            tune(TuneSettings(workers=workers, **st), progress=False)
            dt = time.perf_counter() - t
            cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            if dt < best:  # CPU seconds of the worker processes per wall second: cores in use
                best, cores[workers] = dt, (cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime) / dt
        wall[workers] = best
    episodes = st["population"] * 7
    out.update(tune_episodes_per_s_1_worker=episodes / wall[1], tune_episodes_per_s_2_workers=episodes / wall[2],
               tune_ratio_2_over_1=wall[1] / wall[2], tune_cores_used_1_worker=cores[1],
               tune_cores_used_2_workers=cores[2])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the timestep sweep")
    args = ap.parse_args()
    # the real-robot timing: the profile docs/sim.md measured (the `sim` profile is now the tuned one)
    seq = load_gait(str(ROOT / "config" / "gaits" / "paper.yaml")).joint_sequence("real")
    result = {"mujoco": mujoco.__version__, "real_time_factor_one_core": real_time_factor(seq),
              "rollout_2_vs_1_threads": rollout_scaling(), "walk_and_tune": walk_and_tune(args.quick)}
    if not args.quick:
        result["stability_si_units"] = stability(seq)
        result["units_si_vs_x100"] = units(seq)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
