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
-1 m. The best candidate must also walk 30 s without falling on every twin, else the next one is taken.
Episodes run in worker processes (multiprocessing, `workers`, default: all cores); a tqdm bar shows
progress. Deterministic: numpy Generator(seed), results collected in submission order.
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
        if self.workers < 0:
            raise ValueError(f"tune: workers must be >= 0 (0 = all cores), got {self.workers}")
        return self


# ---------------------------------------------------------------------- worker side
_W = {}


def _init_worker(gait_file: str, foot, perturbations):
    from watschel_keyframes.gait import load_gait

    from .walk import perturbed_twin

    _W["gait"] = load_gait(gait_file)
    _W["twins"] = [perturbed_twin(foot, p) for p in perturbations]
    _W["poses"] = _W["gait"].joint_poses(_W["twins"][0].geometry)


def _episode(task):
    """(durations dict, twin index, seconds) -> (distance m, fell)."""
    from .walk import play_gait

    durations, k, seconds = task
    g = _W["gait"]
    g.profiles["_candidate"] = dict(durations)
    run, _, _ = play_gait(_W["twins"][k], g, "_candidate", duration=seconds, poses=_W["poses"])
    fell = bool(run.fell or run.blew_up)
    return float(run.gcom[-1, 0] - run.gcom[0, 0]), fell


# ---------------------------------------------------------------------- search
def tuned_keys(gait) -> list[str]:
    keys = []
    for n in list(gait.start) + list(gait.cycle):
        if n not in keys and n != gait.start[0]:
            keys.append(n)
    return keys


def tune(settings: TuneSettings, progress: bool = True) -> dict:
    import multiprocessing as mp

    from tqdm import tqdm
    from watschel_keyframes.gait import gait_path, load_gait

    s = settings.validate()
    path = gait_path(s.gait)
    gait = load_gait(path)
    for prof in (s.base_profile, "real"):
        if prof not in gait.profiles:
            raise ValueError(f"{path}: no timing profile '{prof}'")
    keys = tuned_keys(gait)
    base = dict(gait.profiles[s.base_profile])
    perts = default_perturbations(s.spread)
    rng = np.random.default_rng(s.seed)

    def clip(x):
        return np.round(np.clip(x, s.low, s.high), 3)

    seeds = [clip([gait.profiles[s.base_profile][k] for k in keys]), clip([gait.profiles["real"][k] for k in keys])]
    workers = s.workers or os.cpu_count() or 1
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    total = s.generations * s.population * len(perts)
    history, scored = [], {}
    lo, hi = math.log(s.low), math.log(s.high)  # the search runs on log(duration): a 20 ms and a 40 ms
    mean = np.array([(lo + hi) / 2] * len(keys))  # segment differ as much as 200 ms and 400 ms
    std = np.array([(hi - lo) / 3] * len(keys))
    with ctx.Pool(workers, initializer=_init_worker, initargs=(str(path), s.foot, perts)) as pool, \
            tqdm(total=total, desc="tune", unit="episode", disable=not progress, dynamic_ncols=True, mininterval=1.0) as bar:

        def evaluate(cands, seconds):
            tasks = [(dict(base, **dict(zip(keys, map(float, c)))), k, seconds)
                     for c in cands for k in range(len(perts))]
            out = []
            for r in pool.imap(_episode, tasks, chunksize=1):
                out.append(r)
                bar.update(1)
            res = np.array(out, dtype=object).reshape(len(cands), len(perts), 2)
            return res

        for gen in range(s.generations):
            if gen == 0:
                cands = [clip(np.exp(rng.uniform(lo, hi, len(keys)))) for _ in range(s.population)]
            else:
                cands = [clip(np.exp(rng.normal(mean, std))) for _ in range(s.population)]
            if gen == 0:
                cands[:len(seeds)] = seeds
            res = evaluate(cands, s.episode_s)
            for c, r in zip(cands, res):
                dist = [float(x) for x in r[:, 0]]
                fell = any(bool(f) for f in r[:, 1])
                score = FALL_SCORE if fell else min(dist)
                scored[tuple(c.tolist())] = {"score_m": score, "nominal_m": dist[0], "fell": fell,
                                             "distances_m": dist}
            ranked = sorted(scored.items(), key=lambda kv: -kv[1]["score_m"])
            elite = np.log(np.array([k for k, _ in ranked[:s.elite]]))
            mean = elite.mean(axis=0)
            std = np.maximum(elite.std(axis=0), 0.05)  # at least 5 % spread: keep exploring
            history.append({"generation": gen, "best_score_m": ranked[0][1]["score_m"],
                            "elite_mean_s": [round(float(v), 4) for v in np.exp(mean)]})
            bar.set_postfix(best=f"{ranked[0][1]['score_m'] * 100:.2f} cm")
        best, info, checked = None, None, []
        if s.check_s > 0:
            bar.total += len(perts) * min(len(ranked), 5)
            bar.refresh()
        for cand, inf in ranked[:5]:
            if inf["fell"]:
                break
            if s.check_s > 0:
                r = evaluate([np.array(cand)], s.check_s)[0]
                ok = not any(bool(f) for f in r[:, 1])
                checked.append({"durations": dict(zip(keys, cand)), "walked_30s": ok,
                                "check_distances_m": [float(x) for x in r[:, 0]]})
                if not ok:
                    continue
                inf = dict(inf, check_distance_m=float(r[0, 0]), check_min_distance_m=float(min(r[:, 0])))
            best, info = cand, inf
            break
    if best is None:
        raise RuntimeError("tune: no candidate walked without falling; widen the bounds or add generations")
    durations = dict(gait.profiles[s.base_profile])
    durations.update({k: float(v) for k, v in zip(keys, best)})
    walking = [(k, v) for k, v in scored.items() if not v["fell"]]
    fastest = max(walking, key=lambda kv: kv[1]["nominal_m"]) if walking else None
    return {"durations": durations, "tuned": keys, "score": info, "start_durations": {k: base[k] for k in keys},
            "fastest_nominal": ({"durations": dict(zip(keys, fastest[0])), **fastest[1]} if fastest else None), "history": history, "checked": checked,
            "settings": asdict(s), "perturbations": [p.label for p in perts], "evaluated": len(scored),
            "gait_file": str(path), "workers": workers}


# ---------------------------------------------------------------------- gait file
def profile_yaml(name: str, result: dict, order: list[str]) -> str:
    """The YAML text of a tuned profile, indented like config/gaits/*.yaml's `profiles` entries."""
    s, sc = result["settings"], result["score"]
    d = result["durations"]
    lines = [f"  {name}:",
             f"    note: tuned in the twin by `watschel-sim tune` (cross-entropy search over {len(result['tuned'])} "
             f"segment durations; docs/walk.md)",
             "    durations:"]
    for k in order:
        if k in d:
            lines.append(f"      {k}: {d[k]:g}")
    pert = ", ".join(result["perturbations"])
    lines += ["    tuning:",
              f"      method: cross-entropy, seed {s['seed']}, {s['generations']} generations x {s['population']} "
              f"candidates, elite {s['elite']}, bounds [{s['low']:g}, {s['high']:g}] s, rounded to 1 ms",
              f"      foot: {s['foot'] or 'default'}",
              "      generation_0_seeds: the start profile below and profile 'real', then log-uniform samples",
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
              f"      candidates_evaluated: {result['evaluated']}"]
    fast = result.get("fastest_nominal")
    if fast:
        lines.append(f"      fastest_nominal_distance_m: {fast['nominal_m']:.5f}  # best nominal candidate, "
                     f"worst case {fast['score_m']:.5f} m")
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


def speed_of(result: dict) -> float:
    return result["score"]["nominal_m"] / result["settings"]["episode_s"]


def _fmt(x):
    return f"{x:.3f}" if isinstance(x, float) and math.isfinite(x) else str(x)
