"""`watschel-sim tune`: search the gait's segment durations in the twin (paper II-E/II-F: "the key
problem is finding the correct timing"; the authors used trial and error).

Search: the cross-entropy method over the durations of the keyframes played in the start and the
cycle (stand_up only waits in the standing pose and stand_down ends the walk: both stay), each in
[low, high] s, rounded to the 1 ms timestep, on log(duration). Generation 0 holds the file's current
`sim` profile, the real-robot profile and log-uniform samples; each later generation samples
`population` candidates from a per-duration log-normal around the elite, keeps the `elite` best
of all candidates so far, repeats.

Score of a candidate: the worst gCoM distance over the paper's 5 s episode across the nominal twin
and six perturbed twins (foot friction, body mass, servo speed each x0.9 and x1.1); any fall scores
-1 m. The best candidate must also walk 30 s on every twin without falling and with a positive distance,
else the next one is taken (up to CHECKED of them).
Episodes run in worker processes (multiprocessing, `workers`, default: all cores); a tqdm bar shows
progress. Deterministic: numpy Generator(seed), results collected in submission order.

With `amplitudes` the search also scales the tuned keyframes (the start's and the cycle's, not
stand_up/stand_down) in IK variables: alpha x alpha_scale, stepp_diff_1/2 x step_scale, hip_z +
hip_z_offset (three numbers more per candidate, searched on a linear scale, rounded to 0.01 and
0.5 mm). Every candidate's keyframes go through `watschel_ik.inverse` (the paper's grid IK, eqs.
6-11) first: an unreachable candidate is rejected and redrawn, never clamped, and counted. The
result is written as a new gait file (`write_tuned_gait`), not into the source gait.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .walk import EPISODE_S, Perturbation

FALL_SCORE = -1.0
CHECKED = 8  # the best candidates given the long check, in rank order


def default_perturbations(spread: float = 0.1) -> list[Perturbation]:
    ps = [Perturbation()]
    for k in ("friction", "mass", "servo_speed"):
        for s in (1.0 - spread, 1.0 + spread):
            ps.append(Perturbation(**{k: s}))
    return ps


@dataclass(frozen=True)
class TuneSettings:
    gait: str = "paper"
    base_profile: str = "sim"
    foot: str | None = None
    generations: int = 12
    population: int = 16
    elite: int = 4
    low: float = 0.02
    high: float = 0.5
    seed: int = 0
    episode_s: float = EPISODE_S
    check_s: float = 30.0
    spread: float = 0.1
    workers: int = 0
    amplitudes: bool = False                          # also search the keyframe amplitudes
    alpha_scale: tuple = (0.5, 1.2)                   # bounds of the factor on alpha
    step_scale: tuple = (0.5, 1.3)                    # bounds of the factor on stepp_diff_1, stepp_diff_2
    hip_z_offset: tuple = (-0.005, 0.005)             # m, bounds of the offset added to hip_z
    local: float = 0.0                                # > 0: generation 0 samples around the start (log-std)

    def validate(self) -> "TuneSettings":
        for k in ("generations", "population", "elite"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"tune: '{k}' must be an integer >= 1, got {v!r}")
        if self.elite > self.population:
            raise ValueError(f"tune: elite ({self.elite}) must be <= population ({self.population})")
        if not (0 < self.low < self.high):
            raise ValueError(f"tune: need 0 < low < high, got low {self.low}, high {self.high}")
        if not (self.episode_s > 0 and self.check_s >= 0):
            raise ValueError("tune: episode_s must be > 0 and check_s >= 0")
        if not (0 <= self.spread < 1):
            raise ValueError(f"tune: spread must be in [0, 1), got {self.spread}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 0:
            raise ValueError(f"tune: workers must be an integer >= 0 (0 = all cores), got {self.workers!r}")
        for k, floor in (("alpha_scale", 0.0), ("step_scale", 0.0), ("hip_z_offset", None)):
            v = getattr(self, k)
            ok = (isinstance(v, (tuple, list)) and len(v) == 2
                  and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v))
            if not ok or not v[0] <= v[1] or (floor is not None and v[0] <= floor):
                raise ValueError(f"tune: '{k}' must be two finite numbers low <= high"
                                 f"{' with low > 0' if floor is not None else ''}, got {v!r}")
        if not (math.isfinite(self.local) and 0 <= self.local <= 2):
            raise ValueError(f"tune: 'local' must be a log-std in [0, 2], got {self.local!r}")
        return self

    def amplitude_bounds(self) -> np.ndarray:
        """(3, 2) bounds of [alpha_scale, step_scale, hip_z_offset]."""
        return np.array([self.alpha_scale, self.step_scale, self.hip_z_offset], dtype=float)


# ---------------------------------------------------------------------- worker side
_W = {}


def _init_worker(gait_file: str, foot, perturbations):
    from watschel_keyframes.gait import load_gait

    from .walk import perturbed_twin

    _W["gait"] = load_gait(gait_file)
    _W["twins"] = [perturbed_twin(foot, p) for p in perturbations]
    _W["poses"] = _W["gait"].joint_poses(_W["twins"][0].geometry)


def _episode(task):
    """(durations dict, joint poses dict or None = the gait's, twin index, seconds) -> (distance m, fell)."""
    from .walk import play_gait

    durations, poses, k, seconds = task
    g = _W["gait"]
    g.profiles["_candidate"] = dict(durations)
    run, _, _ = play_gait(_W["twins"][k], g, "_candidate", duration=seconds,
                          poses=_W["poses"] if poses is None else poses)
    fell = bool(run.fell or run.blew_up)
    return float(run.gcom[-1, 0] - run.gcom[0, 0]), fell


# ---------------------------------------------------------------------- search
def tuned_keys(gait) -> list[str]:
    keys = []
    for n in list(gait.start) + list(gait.cycle):
        if n not in keys and n != gait.start[0]:
            keys.append(n)
    return keys


AMPLITUDE_NAMES = ("alpha_scale", "step_scale", "hip_z_offset")
NO_CHANGE = (1.0, 1.0, 0.0)
_AMP_STEP = np.array([0.01, 0.01, 0.0005])  # rounding of the amplitude parameters (factor, factor, m)


def scaled_keyframes(gait, keys, amplitudes) -> dict:
    """The gait's keyframes (IK variables) with `keys` scaled: alpha x a, stepp_diff_i x s, hip_z + dz."""
    a, s, dz = (float(v) for v in amplitudes)
    out = {}
    for name, pose in gait.keyframes.items():
        p = np.array(pose, dtype=float)
        if name in keys:
            p = np.array([p[0] + dz, p[1] * a, p[2] * s, p[3] * s])  # [hip_z, alpha, stepp_diff_1, stepp_diff_2]
        out[name] = p
    return out


def reachable_joint_poses(keyframes: dict, geometry):
    """Joint angles per keyframe (watschel_ik.inverse, the paper's grid IK, eqs. 6-11), or None if any is
    out of reach (the candidate is rejected, never clamped)."""
    from watschel_ik.kinematics import UnreachableError, inverse

    names = list(keyframes)
    try:
        q = inverse(np.array([keyframes[n] for n in names]), geometry)
    except UnreachableError:
        return None
    return dict(zip(names, q))


def pool_context():
    """multiprocessing context for episode workers: spawn. Not "fork": a parent with threads (rclpy/DDS,
    a test runner) can leave a lock held in the forked child, which then hangs forever (seen once in
    the full test suite); with forkserver, Pool.terminate hung joining a worker (seen once too)."""
    import multiprocessing as mp

    return mp.get_context("spawn")


def tune(settings: TuneSettings, progress: bool = True) -> dict:
    from tqdm import tqdm

    from watschel_core.config import load_geometry
    from watschel_keyframes.gait import gait_path, load_gait

    s = settings.validate()
    path = gait_path(s.gait)
    gait = load_gait(path)
    for prof in (s.base_profile, "real"):
        if prof not in gait.profiles:
            raise ValueError(f"{path}: no timing profile '{prof}'")
    keys = tuned_keys(gait)
    nd = len(keys)
    base = dict(gait.profiles[s.base_profile])
    perts = default_perturbations(s.spread)
    rng = np.random.default_rng(s.seed)
    geometry = load_geometry()
    amp_lo, amp_hi = s.amplitude_bounds().T
    if s.amplitudes and not (amp_lo[0] <= 1 <= amp_hi[0] and amp_lo[1] <= 1 <= amp_hi[1]
                             and amp_lo[2] <= 0 <= amp_hi[2]):
        seed_amps = None  # the unchanged keyframes are outside the searched box: no seed candidates
    else:
        seed_amps = list(NO_CHANGE)

    def clip(x):
        x = np.asarray(x, dtype=float)
        d = np.round(np.clip(x[:nd], s.low, s.high), 3)
        if not s.amplitudes:
            return d
        a = np.round(np.clip(x[nd:], amp_lo, amp_hi) / _AMP_STEP) * _AMP_STEP
        return np.concatenate([d, np.round(a, 4)])

    def joint_poses(c):
        """None: the gait's own keyframes; False: unreachable; else joint angles per keyframe."""
        if not s.amplitudes:
            return None
        return reachable_joint_poses(scaled_keyframes(gait, keys, c[nd:]), geometry) or False

    seeds = []
    if not s.amplitudes or seed_amps is not None:
        for prof in (s.base_profile, "real"):
            seeds.append(clip([gait.profiles[prof][k] for k in keys] + (seed_amps if s.amplitudes else [])))
    workers = s.workers or os.cpu_count() or 1
    ctx = pool_context()
    total = s.generations * s.population * len(perts)
    history, scored, rejected = [], {}, 0
    lo, hi = math.log(s.low), math.log(s.high)  # the search runs on log(duration): a 20 ms and a 40 ms
    if s.local > 0:                               # segment differ as much as 200 ms and 400 ms
        mean = np.log(np.clip([base[k] for k in keys], s.low, s.high))
        std = np.full(nd, s.local)
    else:
        mean = np.full(nd, (lo + hi) / 2)
        std = np.full(nd, (hi - lo) / 3)
    if s.amplitudes:  # amplitudes on a linear scale
        mean = np.concatenate([mean, NO_CHANGE if s.local > 0 and seed_amps is not None else (amp_lo + amp_hi) / 2])
        std = np.concatenate([std, (amp_hi - amp_lo) / (6 if s.local > 0 else 3)])
    floor = np.concatenate([np.full(nd, 0.05), _AMP_STEP * 2]) if s.amplitudes else np.full(nd, 0.05)
    to_search = (lambda c: np.concatenate([np.log(c[:nd]), c[nd:]]))
    from_search = (lambda z: np.concatenate([np.exp(z[:nd]), z[nd:]]))

    def draw(gen):
        if gen == 0 and s.local <= 0:
            z = np.concatenate([rng.uniform(lo, hi, nd)] + ([rng.uniform(amp_lo, amp_hi)] if s.amplitudes else []))
        else:
            z = rng.normal(mean, std)
        return clip(from_search(z))

    def draw_generation(gen):
        nonlocal rejected
        cands, poses = [], []
        pending = list(seeds) if gen == 0 else []
        tries = 0
        while len(cands) < s.population and tries < 100 * s.population:
            c = pending.pop(0) if pending else draw(gen)
            tries += 1
            q = joint_poses(c)
            if q is False:
                rejected += 1  # out of the IK's reach: rejected, never clamped
                continue
            cands.append(c)
            poses.append(q)
        if not cands:
            raise ValueError(f"tune: no candidate of generation {gen} is reachable ({rejected} rejected by "
                             f"watschel_ik.inverse); narrow --alpha-scale/--step-scale/--hip-z-offset")
        return cands, poses

    first = draw_generation(0)  # before any worker starts: an unreachable search box fails at once
    with ctx.Pool(workers, initializer=_init_worker, initargs=(str(path), s.foot, perts)) as pool, \
            tqdm(total=total, desc="tune", unit="episode", disable=not progress, dynamic_ncols=True, mininterval=1.0) as bar:

        def evaluate(cands, poses, seconds):
            tasks = [(dict(base, **dict(zip(keys, map(float, c[:nd])))), q, k, seconds)
                     for c, q in zip(cands, poses) for k in range(len(perts))]
            out = []
            for r in pool.imap(_episode, tasks, chunksize=1):
                out.append(r)
                bar.update(1)
            return np.array(out, dtype=object).reshape(len(cands), len(perts), 2)

        for gen in range(s.generations):
            cands, poses = first if gen == 0 else draw_generation(gen)
            res = evaluate(cands, poses, s.episode_s)
            for c, r in zip(cands, res):
                dist = [float(x) for x in r[:, 0]]
                fell = any(bool(f) for f in r[:, 1])
                score = FALL_SCORE if fell else min(dist)
                scored[tuple(c.tolist())] = {"score_m": score, "nominal_m": dist[0], "fell": fell,
                                             "distances_m": dist}
            bar.total -= (s.population - len(cands)) * len(perts)
            ranked = sorted(scored.items(), key=lambda kv: -kv[1]["score_m"])
            elite = np.array([to_search(np.array(k)) for k, _ in ranked[:s.elite]])
            mean = elite.mean(axis=0)
            std = np.maximum(elite.std(axis=0), floor)  # a minimum spread: keep exploring
            history.append({"generation": gen, "best_score_m": ranked[0][1]["score_m"], "candidates": len(cands),
                            "elite_mean": [round(float(v), 4) for v in from_search(mean)]})
            bar.set_postfix(best=f"{ranked[0][1]['score_m'] * 100:.2f} cm", rejected=rejected)
        best, info, checked = None, None, []
        if s.check_s > 0:
            bar.total += len(perts) * min(len(ranked), CHECKED)
            bar.refresh()
        for cand, inf in ranked[:CHECKED]:
            if inf["fell"]:
                break
            if s.check_s > 0:
                c = np.array(cand)
                r = evaluate([c], [joint_poses(c)], s.check_s)[0]
                # no twin may fall, nor walk backwards over the check (slow drifts show only after 5 s)
                ok = not any(bool(f) for f in r[:, 1]) and min(float(x) for x in r[:, 0]) > 0
                checked.append({"candidate": list(cand), "walked_30s": ok,
                                "check_distances_m": [float(x) for x in r[:, 0]]})
                if not ok:
                    continue
                inf = dict(inf, check_distance_m=float(r[0, 0]), check_min_distance_m=float(min(r[:, 0])))
            best, info = cand, inf
            break
    if best is None:
        raise RuntimeError("tune: no candidate walked without falling; widen the bounds or add generations")
    durations = dict(gait.profiles[s.base_profile])
    durations.update({k: float(v) for k, v in zip(keys, best[:nd])})

    def amps(c):
        return dict(zip(AMPLITUDE_NAMES, (float(v) for v in c[nd:]))) if s.amplitudes else None

    walking = [(k, v) for k, v in scored.items() if not v["fell"]]
    fastest = max(walking, key=lambda kv: kv[1]["nominal_m"]) if walking else None
    out = {"durations": durations, "tuned": keys, "score": info, "start_durations": {k: base[k] for k in keys},
           "fastest_nominal": ({"durations": dict(zip(keys, fastest[0][:nd])), "amplitudes": amps(fastest[0]),
                                **fastest[1]} if fastest else None),
           "history": history, "checked": checked,
           "settings": asdict(s), "perturbations": [p.label for p in perts], "evaluated": len(scored),
           "rejected_unreachable": rejected, "gait_file": str(path), "workers": workers,
           "amplitudes": amps(best)}
    if s.amplitudes:
        out["keyframes"] = {k: [float(x) for x in v] for k, v in scaled_keyframes(gait, keys, best[nd:]).items()}
    return out


# ---------------------------------------------------------------------- gait file
def profile_yaml(name: str, result: dict, order: list[str]) -> str:
    """The YAML text of a tuned profile, indented like config/gaits/*.yaml's `profiles` entries."""
    s, sc = result["settings"], result["score"]
    d = result["durations"]
    lines = [f"  {name}:",
             f"    note: tuned in the twin by `watschel-sim tune` (cross-entropy search over {len(result['tuned'])} "
             f"segment durations{' and 3 keyframe amplitudes' if s.get('amplitudes') else ''}; docs/walk.md)",
             "    durations:"]
    for k in order:
        if k in d:
            lines.append(f"      {k}: {d[k]:g}")
    pert = ", ".join(result["perturbations"])
    lines += ["    tuning:",
              f"      method: cross-entropy, seed {s['seed']}, {s['generations']} generations x {s['population']} "
              f"candidates, elite {s['elite']}, bounds [{s['low']:g}, {s['high']:g}] s, rounded to 1 ms",
              f"      foot: {s['foot'] or 'default'}",
              "      generation_0_seeds: the start profile below and profile 'real'"
              + (" (keyframes unchanged)" if s.get("amplitudes") else "") + ", then "
              + (f"samples around the start profile (log-std {s['local']:g})" if s.get("local", 0) > 0
                 else "log-uniform samples"),
              "      start_profile: {" + ", ".join(f"{k}: {v:g}" for k, v in result.get("start_durations", {}).items())
              + "}",
              f"      episode_s: {s['episode_s']:g}",
              f"      perturbations: [{pert}]",
              f"      score: worst-case distance over the perturbations, a fall scores {FALL_SCORE:g} m",
              f"      workers: {result['workers']}",
              f"      score_m: {sc['score_m']:.5f}",
              f"      nominal_distance_m: {sc['nominal_m']:.5f}",
              f"      nominal_speed_m_s: {sc['nominal_m'] / s['episode_s']:.5f}",
              f"      check_s: {s['check_s']:g}",
              f"      check_distance_m: {sc.get('check_distance_m', float('nan')):.5f}",
              f"      check_min_distance_m: {sc.get('check_min_distance_m', float('nan')):.5f}  # worst twin",
              f"      candidates_evaluated: {result['evaluated']}"]
    fast = result.get("fastest_nominal")
    if fast:
        lines.append(f"      fastest_nominal_distance_m: {fast['nominal_m']:.5f}  # best nominal candidate, "
                     f"worst case {fast['score_m']:.5f} m")
    if s.get("amplitudes"):
        am = result["amplitudes"]
        lines += ["      amplitude_search: {" + ", ".join(f"{k}: [{s[k][0]:g}, {s[k][1]:g}]" for k in AMPLITUDE_NAMES)
                  + f", local: {s['local']:g}" + "}",
                  "      amplitudes: {" + ", ".join(f"{k}: {am[k]:g}" for k in AMPLITUDE_NAMES) + "}",
                  f"      rejected_unreachable: {result['rejected_unreachable']}"]
        lines.append("      distances_m: {" + ", ".join(f"'{lab}': {d:.5f}" for lab, d in
                                                   zip(result["perturbations"], sc["distances_m"])) + "}")
    return "\n".join(lines) + "\n"


def write_profile(path, name: str, result: dict) -> None:
    """Replace (or append) `profiles.<name>` in the gait file, keeping every other byte."""
    from watschel_keyframes.gait import load_gait

    path = Path(path)
    text = path.read_text()
    gait = load_gait(path)
    order = list(dict.fromkeys(list(gait.start) + list(gait.cycle) + list(gait.end)))
    block = profile_yaml(name, result, order)
    lines = text.splitlines(keepends=True)
    try:
        top = next(i for i, l in enumerate(lines) if l.rstrip() == "profiles:")
    except StopIteration:
        raise ValueError(f"{path}: no top-level 'profiles:' key") from None
    start = next((i for i in range(top + 1, len(lines)) if re.match(rf"^  {re.escape(name)}:\s*$", lines[i])), None)
    if start is None:
        end = next((i for i in range(top + 1, len(lines)) if lines[i].strip() and not lines[i].startswith(" ")),
                   len(lines))
        new = lines[:end] + [block] + lines[end:]
    else:
        end = next((i for i in range(start + 1, len(lines))
                    if lines[i].strip() and not lines[i].startswith("   ")), len(lines))
        new = lines[:start] + [block] + lines[end:]
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text("".join(new))
    load_gait(tmp)  # the new file must load
    os.replace(tmp, path)


def _pose_yaml(name: str, pose, width: int) -> str:
    v = dict(zip(("hip_z", "alpha", "stepp_diff_1", "stepp_diff_2"), (round(float(x), 6) + 0.0 for x in pose)))
    return f"  {name + ':':<{width}} {{" + ", ".join(f"{k}: {x:g}" for k, x in v.items()) + "}"


def tuned_gait_yaml(result: dict, name: str, profile: str = "sim") -> str:
    """A new gait file: the source gait's keyframes as scaled by the amplitude search, its sequence and
    'real' profile, and the found timing as `profile`, with a header saying how it derives."""
    from watschel_keyframes.gait import load_gait

    if not result.get("amplitudes"):
        raise ValueError("tune: the result has no amplitudes (run the search with amplitudes=True)")
    src = load_gait(result["gait_file"])
    am, s, sc = result["amplitudes"], result["settings"], result["score"]
    tuned = result["tuned"]
    order = list(dict.fromkeys(list(src.start) + list(src.cycle) + list(src.end)))
    kf = result["keyframes"]
    width = max(len(k) for k in kf) + 1
    head = [f"# {name}: derived from {Path(result['gait_file']).name} by `watschel-sim tune --amplitudes` (docs/walk.md).",
            f"# Keyframes {', '.join(tuned)}: alpha x{am['alpha_scale']:g}, stepp_diff_1 and stepp_diff_2 "
            f"x{am['step_scale']:g}, hip_z {am['hip_z_offset'] * 1000:+g} mm",
            f"# (the others, {', '.join(k for k in src.keyframes if k not in tuned)}, as in the source). "
            "Every candidate passed watschel_ik.inverse (grid IK):",
            "# unreachable ones were rejected, never clamped.",
            f"# Search: cross-entropy, seed {s['seed']}, {s['generations']} generations x {s['population']}, elite "
            f"{s['elite']}, durations [{s['low']:g}, {s['high']:g}] s, alpha_scale {list(s['alpha_scale'])},",
            f"# step_scale {list(s['step_scale'])}, hip_z_offset {list(s['hip_z_offset'])} m, generation 0 "
            + (f"around profile '{s['base_profile']}' (log-std {s['local']:g})" if s['local'] > 0 else "log-uniform")
            + f", foot {s['foot'] or 'default'}.",
            f"# Score (worst 5 s distance over {len(result['perturbations'])} twins, nominal and friction/mass/servo "
            f"speed x{1 - s['spread']:g}/x{1 + s['spread']:g}): {sc['score_m'] * 1000:.1f} mm; nominal "
            f"{sc['nominal_m'] * 1000:.1f} mm in {s['episode_s']:g} s = {sc['nominal_m'] / s['episode_s'] * 100:.2f} cm/s.",
            f"name: {name}", "keyframes:"]
    body = [_pose_yaml(k, kf[k], width) for k in src.keyframes]
    seq = ["", "sequence:", f"  start: [{', '.join(src.start)}]", f"  cycle: [{', '.join(src.cycle)}]",
           f"  end: [{', '.join(src.end)}]", f"  cycles: {src.cycles}", "", "profiles:"]
    real = ["  real:", "    note: the source gait's real-robot timing (not tuned for these keyframes)", "    durations:"]
    real += [f"      {k}: {src.profiles['real'][k]:g}" for k in order]
    return "\n".join(head + body + seq + real) + "\n" + profile_yaml(profile, result, order)


def write_tuned_gait(path, result: dict, profile: str = "sim") -> Path:
    """Write tuned_gait_yaml to a NEW path (never the source gait); the file must load before it is placed."""
    from watschel_keyframes.gait import load_gait

    path = Path(path)
    if path.resolve() == Path(result["gait_file"]).resolve():
        raise ValueError(f"{path}: the tuned gait must go to a new file, not over its source gait")
    text = tuned_gait_yaml(result, path.stem, profile)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    g = load_gait(tmp)  # the new file must load, and its keyframes be the searched ones
    for k, v in result["keyframes"].items():
        if not np.allclose(g.keyframes[k], v, atol=1e-6):
            tmp.unlink()
            raise ValueError(f"{path}: keyframe '{k}' did not round-trip")
    g.joint_poses()  # and reachable
    os.replace(tmp, path)
    return path


def speed_of(result: dict) -> float:
    return result["score"]["nominal_m"] / result["settings"]["episode_s"]


def _fmt(x):
    return f"{x:.3f}" if isinstance(x, float) and math.isfinite(x) else str(x)
