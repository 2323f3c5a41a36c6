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

With `servo_speed` S (deg/s; `watschel-sim tune --servo-speed S`) the search is constrained instead (issue 11
item 5, watschel_sim.episodes): the twins are config/robustness.yaml's set around nominal speed S, every
segment lasts at least its min_segment_frames servo frames (the lower bound of the box), and a candidate is
feasible only if on every twin it does not fall, reaches reach_min of every commanded segment, lifts the
swing foot clearance_min_m in every step and walks forward; the long check then asks the same of the whole
check_s walk on every twin (past the 5 s, and past the re-PLAY where a long walk's keyframes fill more than one
sequence: a gait that drops into a smaller rocking there does not pass). Ranking: feasible candidates first, by their
worst-case distance; then infeasible ones by their summed normalised violation (Constraints.violation),
smallest first, so the search moves toward feasibility. Generation 0 also holds "reach seeds": each segment
as long as its largest joint travel takes at the slowest servo of the set, x REACH_SEED_MARGINS. The result
is written as profile speed_<S>; where no candidate is feasible the least-violating one is, marked so. With
`amplitudes` too, the constrained search also scales the keyframes (below) and writes a new gait file whose
profile speed_<S> is the result.

With `amplitudes` the search also scales the tuned keyframes (the start's and the cycle's, not
stand_up/stand_down) in IK variables: alpha x alpha_scale, stepp_diff_1/2 x step_scale, hip_z +
hip_z_offset (three numbers more per candidate, searched on a linear scale, rounded to 0.01 and
0.5 mm). Every candidate's keyframes go through `watschel_ik.inverse` (the paper's grid IK, eqs.
6-11) first: an unreachable candidate is rejected and redrawn, never clamped, and counted. The
result is written as a new gait file (`write_tuned_gait`), not into the source gait.

The pieces: `SearchSpace` (what is searched, in which units), `CrossEntropy` (the optimizer, ask/tell:
no processes, no files), `Evaluator` (the worker processes and their perturbed twins), `tune()` (the
loop and the long check), `TuneResult` (what it found); the gait file is written with
watschel_keyframes.gaitfile. Deterministic: numpy Generator(seed), results collected in submission
order, so the result does not depend on the worker count.
"""
from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from watschel_core.config import load_geometry
from watschel_core.numbers import number, one_of
from watschel_ik.kinematics import UnreachableError, inverse
from watschel_keyframes.gait import DEFAULT_GAIT, Gait, gait_path, load_gait
from watschel_keyframes.gaitfile import set_profile, write_gait

from .batch import tune_episodes
from .episodes import (
    EpisodeTask,
    Robustness,
    load_robustness,
    pick_profile,
    run_episode,
    speed_profile,
    tuned_speeds,
)
from .executor import make_executor
from .walk import EPISODE_S, MAX_EPISODE_S, Perturbation, perturbed_twin, play_gait, sweep_servo

FALL_SCORE = -1.0
CHECKED = 8  # the best candidates given the long check, in rank order
MAX_GENERATIONS = 1000   # generations x population x 7 episodes: 1000 x 1000 is weeks on 2 cores already
MAX_POPULATION = 1000
MAX_WORKERS = 256        # worker processes; more only thrash (each holds 7 twins)
BACKENDS = ("batch", "pool")   # episodes as native batches in this process (watschel_sim.batch), or in spawned workers
AMPLITUDE_NAMES = ("alpha_scale", "step_scale", "hip_z_offset")
NO_CHANGE = (1.0, 1.0, 0.0)
_AMP_STEP = np.array([0.01, 0.01, 0.0005])  # rounding of the amplitude parameters (factor, factor, m)
DURATION_FLOOR = 0.05  # minimum log-std of a duration in the search: keep exploring
LEGACY_BOUNDS = (0.02, 0.5)       # s, the segment box of the unconstrained search
CONSTRAINED_HIGH = 2.0            # s, the longest segment of the constrained search (a 44 deg lean at 40 deg/s: 1.1 s)
REACH_SEED_MARGINS = (1.0, 1.3, 1.7)  # generation 0 of the constrained search: travel / slowest speed x these


def default_perturbations(spread: float = 0.1) -> list[Perturbation]:
    ps = [Perturbation()]
    for k in ("friction", "mass", "servo_speed"):
        for s in (1.0 - spread, 1.0 + spread):
            ps.append(Perturbation(**{k: s}))
    return ps


@dataclass(frozen=True)
class TuneSettings:
    gait: str = DEFAULT_GAIT
    base_profile: str | None = None                   # None: start_profile(), the one it writes or the nearest
    foot: str | None = None
    generations: int = 12
    population: int = 16
    elite: int = 4
    low: float | None = None                          # s; None: 0.02 (unconstrained), min_segment_frames frames
    high: float | None = None                         # s; None: 0.5 (unconstrained), CONSTRAINED_HIGH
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
    backend: str = "batch"                            # "batch": `workers` native threads; "pool": processes
    servo_speed: float | None = None                  # deg/s: the constrained search for this nominal speed

    @property
    def constrained(self) -> bool:
        return self.servo_speed is not None

    def start_profile(self, gait: Gait) -> str:
        """The profile the search starts from: base_profile; else the one it writes (speed_<S>, or sim without
        servo_speed) where the gait has it; else the tuned speed_<S'> nearest to S; else sim, else real."""
        if self.base_profile is not None:
            return self.base_profile
        own = speed_profile(self.servo_speed) if self.constrained else "sim"
        if own in gait.profiles:
            return own
        if self.constrained and tuned_speeds(gait):
            return pick_profile(gait, None, self.servo_speed)[0]
        return "sim" if "sim" in gait.profiles else "real"

    def validate(self, robustness: Robustness | None = None) -> "TuneSettings":
        """A copy with the default bounds filled in if every setting is in range, else ValueError naming it."""
        if self.constrained:
            sweep_servo(number(self.servo_speed, "tune: 'servo_speed' (deg/s)", low=0, low_open=True),
                        "tune: 'servo_speed'")
            c = (robustness or load_robustness()).constraints
            low = c.min_segment_s if self.low is None else self.low
            number(low, "tune: 'low'", low=0, low_open=True)
            if low < c.min_segment_s - 1e-9:
                raise ValueError(f"tune: 'low' = {low:g} s is shorter than {c.min_segment_frames} servo frames "
                                 f"({c.min_segment_s:g} s, config/robustness.yaml constraints.min_segment_frames)")
            high = CONSTRAINED_HIGH if self.high is None else self.high
        else:
            low = LEGACY_BOUNDS[0] if self.low is None else self.low
            high = LEGACY_BOUNDS[1] if self.high is None else self.high
        return replace(self, low=low, high=high)._validate()

    def _validate(self) -> "TuneSettings":
        for k, high in (("generations", MAX_GENERATIONS), ("population", MAX_POPULATION), ("elite", None)):
            number(getattr(self, k), f"tune: '{k}'", low=1, high=high, integer=True)
        if self.elite > self.population:
            raise ValueError(f"tune: elite ({self.elite}) must be <= population ({self.population})")
        low = number(self.low, "tune: 'low'", low=0, low_open=True)
        if not low < number(self.high, "tune: 'high'"):
            raise ValueError(f"tune: need 0 < low < high, got low {self.low}, high {self.high}")
        number(self.seed, "tune: 'seed'", low=0, integer=True)
        number(self.episode_s, "tune: 'episode_s'", low=0, low_open=True, high=MAX_EPISODE_S)
        number(self.check_s, "tune: 'check_s'", low=0, high=MAX_EPISODE_S)
        number(self.spread, "tune: 'spread'", low=0, high=1, high_open=True)
        number(self.workers, "tune: 'workers' (0 = all cores)", low=0, high=MAX_WORKERS, integer=True)
        for k, floor in (("alpha_scale", 0.0), ("step_scale", 0.0), ("hip_z_offset", None)):
            v = getattr(self, k)
            if not (isinstance(v, (tuple, list)) and len(v) == 2):
                raise ValueError(f"tune: '{k}' must be two numbers low <= high, got {v!r}")
            lo, hi = (number(x, f"tune: '{k}'", low=floor, low_open=True) for x in v)
            if not lo <= hi:
                raise ValueError(f"tune: '{k}' must be two numbers low <= high, got {v!r}")
        number(self.local, "tune: 'local' (a log-std)", low=0, high=2)
        one_of(self.backend, "tune: 'backend'", BACKENDS)
        return self

    def amplitude_bounds(self) -> np.ndarray:
        """(3, 2) bounds of [alpha_scale, step_scale, hip_z_offset]."""
        return np.array([self.alpha_scale, self.step_scale, self.hip_z_offset], dtype=float)


# ---------------------------------------------------------------------- what is searched
def tuned_keys(gait) -> list[str]:
    keys = []
    for n in list(gait.start) + list(gait.cycle):
        if n not in keys and n != gait.start[0]:
            keys.append(n)
    return keys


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
    names = list(keyframes)
    try:
        q = inverse(np.array([keyframes[n] for n in names]), geometry)
    except UnreachableError:
        return None
    return dict(zip(names, q))


@dataclass
class SearchSpace:
    """A candidate is a vector: the tuned keyframes' durations (s) and, with amplitudes, the three
    amplitude parameters. The search runs on log(duration) (a 20 ms and a 40 ms segment differ as much
    as 200 ms and 400 ms) and on the amplitudes as they are."""

    gait: Gait
    keys: list                # the tuned keyframes, in playback order
    base: dict                # the profile the search starts from: the durations it does not tune
    low: float
    high: float
    amplitudes: bool
    amp_lo: np.ndarray
    amp_hi: np.ndarray
    geometry: object = None
    _poses: dict = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, gait: Gait, s: TuneSettings) -> "SearchSpace":
        if s.low is None or s.high is None:
            s = s.validate()   # the default bounds filled in
        lo, hi = s.amplitude_bounds().T
        return cls(gait, tuned_keys(gait), dict(gait.durations(s.start_profile(gait))), s.low, s.high, s.amplitudes,
                   lo, hi, load_geometry())

    @property
    def nd(self) -> int:
        return len(self.keys)

    def clip(self, x) -> np.ndarray:
        """Into the box, rounded: durations to 1 ms, amplitudes to _AMP_STEP."""
        x = np.asarray(x, dtype=float)
        d = np.round(np.clip(x[:self.nd], self.low, self.high), 3)
        if not self.amplitudes:
            return d
        a = np.round(np.clip(x[self.nd:], self.amp_lo, self.amp_hi) / _AMP_STEP) * _AMP_STEP
        return np.concatenate([d, np.round(a, 4)])

    def to_search(self, c) -> np.ndarray:
        return np.concatenate([np.log(c[:self.nd]), c[self.nd:]])

    def from_search(self, z) -> np.ndarray:
        return np.concatenate([np.exp(z[:self.nd]), z[self.nd:]])

    def durations(self, c) -> dict:
        """The whole profile of candidate c: the base profile with the tuned durations replaced."""
        return dict(self.base, **dict(zip(self.keys, map(float, c[:self.nd]))))

    def amplitudes_of(self, c) -> dict | None:
        return dict(zip(AMPLITUDE_NAMES, (float(v) for v in c[self.nd:]))) if self.amplitudes else None

    def keyframes(self, c) -> dict:
        return scaled_keyframes(self.gait, self.keys, c[self.nd:])

    def joint_poses(self, c):
        """None: the gait's own keyframes; False: unreachable; else joint angles per keyframe."""
        if not self.amplitudes:
            return None
        key = tuple(float(v) for v in c[self.nd:])
        if key not in self._poses:
            self._poses[key] = reachable_joint_poses(self.keyframes(c), self.geometry) or False
        return self._poses[key]

    def reachable(self, c) -> bool:
        return self.joint_poses(c) is not False

    def unchanged_in_box(self) -> bool:
        """Whether the unchanged keyframes (NO_CHANGE) lie inside the amplitude box."""
        lo, hi = self.amp_lo, self.amp_hi
        return bool(lo[0] <= 1 <= hi[0] and lo[1] <= 1 <= hi[1] and lo[2] <= 0 <= hi[2])

    def seeds(self, profiles) -> list[np.ndarray]:
        """Generation 0's fixed candidates: the given profiles' durations with the keyframes unchanged
        (none when the unchanged keyframes are outside the searched box)."""
        if self.amplitudes and not self.unchanged_in_box():
            return []
        amps = list(NO_CHANGE) if self.amplitudes else []
        return [self.clip([self.gait.profiles[p][k] for k in self.keys] + amps) for p in profiles]


# ---------------------------------------------------------------------- the optimizer
@dataclass(frozen=True)
class Score:
    """What the episodes of one candidate gave: the worst distance (a fall: FALL_SCORE), the nominal one; in
    the constrained search also whether it is feasible, its violation and the worst reach and clearance."""

    score_m: float
    nominal_m: float
    fell: bool
    distances_m: list            # per twin, in the order of the twins
    check_distance_m: float | None = None      # the long check, nominal twin
    check_min_distance_m: float | None = None  # the long check, worst twin
    check_reach_min: float | None = None       # constrained long check: worst twin's reach over check_s
    check_clearance_min_m: float | None = None  # and its worst step's clearance
    feasible: bool = True        # unconstrained: always
    violation: float = 0.0       # episodes.Constraints.violation, summed over twins
    reach_min: float | None = None        # worst over twins
    clearance_min_m: float | None = None  # worst over twins
    twins: list | None = None    # the outcome dict (episodes.run_episode) per twin

    @classmethod
    def of(cls, outcomes, constraints=None) -> "Score":
        """From the outcome dicts of run_episode (or (distance m, fell) pairs) per twin; with `constraints`
        (episodes.Constraints) the feasibility and the violation too."""
        outs = [o if isinstance(o, dict) else {"distance_m": o[0], "fell": o[1]} for o in outcomes]
        dist = [float(o["distance_m"]) for o in outs]
        fell = any(bool(o["fell"]) for o in outs)
        base = cls(FALL_SCORE if fell else min(dist), dist[0], fell, dist)
        if constraints is None:
            return base
        worst = [min((o[k] for o in outs), default=None) if all(o[k] is not None for o in outs) else None
                 for k in ("reach_min", "clearance_min_m")]
        return replace(base, feasible=constraints.feasible(outs), violation=constraints.violation(outs),
                       reach_min=worst[0], clearance_min_m=worst[1], twins=outs)

    def point(self) -> dict:
        """The candidate in the reach-clearance plane (worst twin) with its falls and distances."""
        return {"reach_min": self.reach_min, "clearance_min_m": self.clearance_min_m, "fell": self.fell,
                "feasible": self.feasible, "score_m": self.score_m, "nominal_m": self.nominal_m}

    def key(self) -> tuple:
        """The ranking (larger first): feasible before infeasible, then less violation, then the worst distance."""
        return (self.feasible, -round(self.violation, 9), self.score_m)

    def as_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}


@dataclass(frozen=True)
class Generation:
    generation: int
    best_score_m: float
    candidates: int
    elite_mean: list
    best_feasible: bool = True
    best_violation: float = 0.0
    feasible_so_far: int = 0


class CrossEntropy:
    """The cross-entropy method on a SearchSpace, as ask/tell: ask() draws a generation (rejecting the
    candidates `feasible` refuses, counted in `rejected`), tell() takes their scores, keeps the elite
    of all candidates so far and moves the sampling distribution to it. No processes, no files."""

    def __init__(self, space: SearchSpace, s: TuneSettings, seeds=(), feasible=lambda c: True):
        self.space, self.s, self.feasible = space, s, feasible
        self.rng = np.random.default_rng(s.seed)
        self.seeds = list(seeds)
        self.generation, self.rejected = 0, 0
        self.scored: dict = {}  # candidate tuple -> Score, in first-evaluation order
        self.history: list[Generation] = []
        self.mean, self.std, self.floor = self._initial()

    def _initial(self):
        sp, s = self.space, self.s
        lo, hi = math.log(sp.low), math.log(sp.high)
        if s.local > 0:
            mean = np.log(np.clip([sp.base[k] for k in sp.keys], sp.low, sp.high))
            std = np.full(sp.nd, s.local)
        else:
            mean = np.full(sp.nd, (lo + hi) / 2)
            std = np.full(sp.nd, (hi - lo) / 3)
        floor = np.full(sp.nd, DURATION_FLOOR)
        if sp.amplitudes:  # amplitudes on a linear scale
            local = s.local > 0 and sp.unchanged_in_box()
            mean = np.concatenate([mean, NO_CHANGE if local else (sp.amp_lo + sp.amp_hi) / 2])
            std = np.concatenate([std, (sp.amp_hi - sp.amp_lo) / (6 if s.local > 0 else 3)])
            floor = np.concatenate([floor, _AMP_STEP * 2])
        return mean, std, floor

    def _draw(self) -> np.ndarray:
        sp = self.space
        if self.generation == 0 and self.s.local <= 0:
            lo, hi = math.log(sp.low), math.log(sp.high)
            z = np.concatenate([self.rng.uniform(lo, hi, sp.nd)]
                               + ([self.rng.uniform(sp.amp_lo, sp.amp_hi)] if sp.amplitudes else []))
        else:
            z = self.rng.normal(self.mean, self.std)
        return sp.clip(sp.from_search(z))

    def ask(self) -> list[np.ndarray]:
        """`population` feasible candidates of the next generation (the seeds first in generation 0)."""
        n = self.s.population
        cands, pending, tries = [], list(self.seeds) if self.generation == 0 else [], 0
        while len(cands) < n and tries < 100 * n:
            c = pending.pop(0) if pending else self._draw()
            tries += 1
            if not self.feasible(c):
                self.rejected += 1  # out of the IK's reach: rejected, never clamped
                continue
            cands.append(c)
        if not cands:
            raise ValueError(f"tune: no candidate of generation {self.generation} is reachable ({self.rejected} "
                             "rejected by watschel_ik.inverse); narrow --alpha-scale/--step-scale/--hip-z-offset")
        return cands

    def tell(self, candidates, scores: list[Score]) -> None:
        for c, sc in zip(candidates, scores):
            self.scored[tuple(c.tolist())] = sc
        ranked = self.ranked()
        elite = np.array([self.space.to_search(np.array(k)) for k, _ in ranked[:self.s.elite]])
        self.mean = elite.mean(axis=0)
        self.std = np.maximum(elite.std(axis=0), self.floor)  # a minimum spread: keep exploring
        self.history.append(Generation(self.generation, ranked[0][1].score_m, len(candidates),
                                       [round(float(v), 4) for v in self.space.from_search(self.mean)],
                                       ranked[0][1].feasible, round(ranked[0][1].violation, 6),
                                       sum(1 for v in self.scored.values() if v.feasible)))
        self.generation += 1

    def ranked(self) -> list[tuple[tuple, Score]]:
        """Every candidate so far, best first by Score.key (ties: the first evaluated first)."""
        return sorted(self.scored.items(), key=lambda kv: tuple(-x for x in kv[1].key()))


# ---------------------------------------------------------------------- the evaluator (worker processes)
_W = {}


def _init_worker(gait_file: str, foot, perturbations):
    """The per-worker state (executor setup: once per worker process; a failure is raised by the first episode)."""
    _W["gait"] = load_gait(gait_file)
    _W["twins"] = [perturbed_twin(foot, p) for p in perturbations]
    _W["poses"] = _W["gait"].joint_poses(_W["twins"][0].geometry)


def _episode(task):
    """(durations dict, joint poses dict or None = the gait's, twin index, seconds) -> (distance m, fell)."""
    durations, poses, k, seconds = task
    g = _W["gait"].with_profile("_candidate", durations)
    run, _, _ = play_gait(_W["twins"][k], g, "_candidate", duration=seconds,
                          poses=_W["poses"] if poses is None else poses)
    fell = bool(run.fell or run.blew_up)
    return float(run.gcom[-1, 0] - run.gcom[0, 0]), fell


class Evaluator:
    """Episodes on the nominal and the perturbed twins: in this process as native batches on `workers`
    threads (backend "batch", watschel_sim.batch.tune_episodes: the same outcomes bit for bit), or on an
    executor (backend "pool", or any backend with `ray_address`; watschel_sim.executor: `workers` spawned
    processes, or Ray tasks) whose workers each build the twins once. Use as a context manager; run()
    returns outcomes in submission order."""

    def __init__(self, gait_file, foot, perturbations: list[Perturbation], workers: int, on_episode=None,
                 ray_address: str | None = None, backend: str = "pool"):
        self.gait_file, self.foot, self.perturbations = str(gait_file), foot, list(perturbations)
        self.workers, self.on_episode = workers, on_episode
        self.backend = one_of(backend, "tune: 'backend'", BACKENDS)
        self.executor = None   # backend "batch" without Ray: the twins live here
        if backend != "batch" or ray_address is not None:
            self.executor = make_executor(workers, ray_address, setup=(_init_worker, (self.gait_file, self.foot,
                                                                                      self.perturbations)))

    def __enter__(self) -> "Evaluator":
        if self.executor is None:   # the workers' state, built here once (a failure is raised here)
            _W.clear()
            _init_worker(self.gait_file, self.foot, self.perturbations)
            return self
        self.executor.__enter__()
        self.workers = self.executor.workers
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        """Workers exit; after an error or Ctrl-C they are stopped at once."""
        if self.executor is None:
            _W.clear()
            return
        self.executor.__exit__(exc_type, exc, tb)

    def run(self, jobs, seconds: float) -> list[list[tuple[float, bool]]]:
        """jobs: (durations, joint poses or None) per candidate; per candidate, (distance m, fell) per twin."""
        p = len(self.perturbations)
        tasks = [(d, q, k, seconds) for d, q in jobs for k in range(p)]
        if self.executor is None:
            out = tune_episodes(tasks, _W["gait"], _W["twins"], _W["poses"], self.workers, on_episode=self.on_episode)
            return [out[i * p:(i + 1) * p] for i in range(len(jobs))]
        tick = None if self.on_episode is None else (lambda i, r: self.on_episode())
        out = self.executor.map(_episode, tasks, on_result=tick)
        return [out[i * p:(i + 1) * p] for i in range(len(jobs))]


class ConstrainedEvaluator:
    """The constrained search's episodes: episodes.run_episode (the whole recording: reach and step clearance
    need it, which the batch backend's Outcome does not keep) of one EpisodeTask per candidate and twin, on
    an executor (watschel_sim.executor: `workers` spawned processes, in this process for one worker, or Ray
    tasks); each worker keeps the twins it built. Context manager; run() returns outcomes in submission order."""

    def __init__(self, gait_file, foot, perturbations: list[Perturbation], workers: int, on_episode=None,
                 ray_address: str | None = None, servo_speed: float | None = None):
        self.gait_file, self.foot, self.perturbations = str(gait_file), foot, list(perturbations)
        self.workers, self.on_episode, self.servo_speed = workers, on_episode, servo_speed
        self.executor = make_executor(workers, ray_address, in_process=workers == 1 and ray_address is None)

    def __enter__(self) -> "ConstrainedEvaluator":
        self.executor.__enter__()
        self.workers = self.executor.workers
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.executor.__exit__(exc_type, exc, tb)

    def tasks(self, jobs, seconds: float) -> list[EpisodeTask]:
        """jobs: (durations, joint poses or None) per candidate -> one EpisodeTask per candidate and twin."""
        out = []
        for d, q in jobs:
            poses = None if q is None else tuple((k, tuple(float(x) for x in v)) for k, v in q.items())
            for p in self.perturbations:
                out.append(EpisodeTask(self.gait_file, tuple(sorted(d.items())), self.foot, p, self.servo_speed,
                                       float(seconds), poses))
        return out

    def run(self, jobs, seconds: float) -> list[list[dict]]:
        """Per candidate, the outcome dict (episodes.run_episode) per twin."""
        p = len(self.perturbations)
        tick = None if self.on_episode is None else (lambda i, r: self.on_episode())
        out = self.executor.map(run_episode, self.tasks(jobs, seconds), on_result=tick)
        return [out[i * p:(i + 1) * p] for i in range(len(jobs))]


# ---------------------------------------------------------------------- the search
@dataclass(frozen=True)
class Check:
    candidate: list
    walked: bool                 # no twin fell and every twin walked forward over check_s (constrained: and met
    distances_m: list            # every constraint over the whole check_s, Constraints.met)
    reach_min: float | None = None        # constrained: the worst twin's, over check_s
    clearance_min_m: float | None = None

    def as_dict(self) -> dict:
        d = {"candidate": self.candidate, "walked_30s": self.walked, "check_distances_m": self.distances_m}
        if self.reach_min is not None or self.clearance_min_m is not None:
            d.update(check_reach_min=self.reach_min, check_clearance_min_m=self.clearance_min_m)
        return d


@dataclass(frozen=True)
class Found:
    """A candidate as a profile: the tuned durations, the amplitudes (None: timing only), its score."""

    durations: dict
    amplitudes: dict | None
    score: Score

    def as_dict(self) -> dict:
        return {"durations": self.durations, "amplitudes": self.amplitudes, **self.score.as_dict()}


@dataclass(frozen=True)
class TuneResult:
    durations: dict              # the whole tuned profile (s)
    tuned: list                  # the keyframes searched
    score: Score
    start_durations: dict        # the tuned keyframes' durations in the start profile
    fastest_nominal: Found | None  # the fastest non-falling candidate on the nominal twin
    history: list                # Generation per generation
    checked: list                # Check per candidate given the long check
    settings: TuneSettings
    perturbations: list          # labels, in Score.distances_m order
    evaluated: int
    rejected_unreachable: int
    gait_file: str
    workers: int
    amplitudes: dict | None
    keyframes: dict | None       # with amplitudes: every keyframe (IK variables) as searched
    constraints: dict | None = None   # the constrained search: episodes.Constraints.as_dict()
    feasible: bool = True             # the constrained search: whether the result meets every constraint
    trade_off: dict | None = None     # the constrained search: what limits it (trade_off())
    points: list | None = None        # the constrained search: per candidate played, Score.point()

    @property
    def speed_m_s(self) -> float:
        return self.score.nominal_m / self.settings.episode_s

    @property
    def profile(self) -> str:
        """The profile the result is meant for: speed_<S> for the constrained search, else 'sim'."""
        return speed_profile(self.settings.servo_speed) if self.settings.constrained else "sim"

    def as_dict(self) -> dict:
        """JSON-ready (`watschel-sim tune --json`)."""
        out = {"durations": self.durations, "tuned": self.tuned, "score": self.score.as_dict(),
               "start_durations": self.start_durations,
               "fastest_nominal": self.fastest_nominal.as_dict() if self.fastest_nominal else None,
               "history": [asdict(h) for h in self.history], "checked": [c.as_dict() for c in self.checked],
               "settings": asdict(self.settings), "perturbations": self.perturbations, "evaluated": self.evaluated,
               "rejected_unreachable": self.rejected_unreachable, "gait_file": self.gait_file,
               "workers": self.workers, "amplitudes": self.amplitudes}
        if self.keyframes is not None:
            out["keyframes"] = self.keyframes
        if self.settings.constrained:
            out.update(constraints=self.constraints, feasible=self.feasible, trade_off=self.trade_off,
                       points=self.points)
        return out


def _scores(ev: Evaluator, space: SearchSpace, cands, seconds: float, constraints=None) -> list[Score]:
    return [Score.of(r, constraints)
            for r in ev.run([(space.durations(c), space.joint_poses(c)) for c in cands], seconds)]


def _check_best(ev: Evaluator, space: SearchSpace, ranked, check_s: float, constraints=None):
    """The best candidate that walks `check_s` s on every twin (no fall, forward; with `constraints`, also every
    constraint met over the whole check: a gait whose steps stop lifting after a while, or after the re-PLAY of
    a long walk's next sequence, does not pass): (candidate, Score, checks). Only feasible candidates (the
    unconstrained search: all) that do not fall in the short episode are tried."""
    checks = []
    for cand, sc in ranked[:CHECKED]:
        if sc.fell or not sc.feasible:
            break
        if check_s > 0:
            c = np.array(cand)
            r = [o if isinstance(o, dict) else {"distance_m": o[0], "fell": o[1]}
                 for o in ev.run([(space.durations(c), space.joint_poses(c))], check_s)[0]]
            d = [float(o["distance_m"]) for o in r]
            # no twin may fall, nor walk backwards over the check (slow drifts show only after 5 s)
            ok = not any(bool(o["fell"]) for o in r) and min(d) > 0
            if constraints is not None:   # Score.of: feasible (every constraint on every twin), worst reach, clearance
                long = Score.of(r, constraints)
                ok = ok and long.feasible
                checks.append(Check(list(cand), ok, d, long.reach_min, long.clearance_min_m))
            else:
                checks.append(Check(list(cand), ok, d))
            if not ok:
                continue
            sc = replace(sc, check_distance_m=d[0], check_min_distance_m=min(d), check_reach_min=checks[-1].reach_min,
                         check_clearance_min_m=checks[-1].clearance_min_m)
        return cand, sc, checks
    return None, None, checks


def reach_seeds(space: SearchSpace, speed_rad_s: float, margins=REACH_SEED_MARGINS) -> list[np.ndarray]:
    """Candidates whose every segment lasts `margin` x its largest joint travel / speed_rad_s (the travel from
    each keyframe that precedes it in the playback order), clipped into the box; with amplitudes, the keyframes
    unchanged (none when that is outside the amplitude box)."""
    if space.amplitudes and not space.unchanged_in_box():
        return []   # the seeds time the unchanged keyframes
    g = space.gait
    poses = g.joint_poses()
    order = list(g.start) + list(g.cycle) * 2
    travel = {k: 0.0 for k in space.keys}
    for a, b in zip(order[:-1], order[1:]):
        if b in travel:
            travel[b] = max(travel[b], float(np.max(np.abs(poses[b] - poses[a]))))
    amps = list(NO_CHANGE) if space.amplitudes else []
    return [space.clip([m * travel[k] / speed_rad_s for k in space.keys] + amps) for m in margins]


def trade_off(scored: dict, space: SearchSpace, constraints) -> dict:
    """What limits the constrained search, measured over every candidate it played: the best worst-twin
    clearance among candidates that reach reach_min on every twin, the best worst-twin reach among those that
    clear clearance_min_m, and the least-violating candidate of each kind (durations, reach, clearance)."""
    def best(pool, key):
        if not pool:
            return None
        c, sc = max(pool, key=lambda kv: key(kv[1]))
        return {"durations": dict(zip(space.keys, c[:space.nd])), "reach_min": sc.reach_min,
                "clearance_min_m": sc.clearance_min_m, "score_m": sc.score_m, "nominal_m": sc.nominal_m,
                "fell": sc.fell, "feasible": sc.feasible}

    items = [(k, v) for k, v in scored.items() if v.reach_min is not None and v.clearance_min_m is not None]
    reaching = [kv for kv in items if kv[1].reach_min >= constraints.reach_min and not kv[1].fell]
    lifting = [kv for kv in items if kv[1].clearance_min_m >= constraints.clearance_min_m and not kv[1].fell]
    return {"candidates": len(scored), "feasible": sum(1 for v in scored.values() if v.feasible),
            "reaching_on_every_twin": len(reaching), "lifting_on_every_twin": len(lifting),
            "best_clearance_when_reaching": best(reaching, lambda v: v.clearance_min_m),
            "best_reach_when_lifting": best(lifting, lambda v: v.reach_min),
            "most_clearance": best([kv for kv in items if not kv[1].fell], lambda v: v.clearance_min_m),
            "most_reach": best([kv for kv in items if not kv[1].fell], lambda v: v.reach_min)}


def _result(space: SearchSpace, search: CrossEntropy, best, score: Score, checks, s: TuneSettings, path,
            perts, workers, constraints=None) -> TuneResult:
    nd = space.nd
    walking = [(k, v) for k, v in search.scored.items() if not v.fell]
    fastest = max(walking, key=lambda kv: kv[1].nominal_m) if walking else None
    return TuneResult(
        durations=space.durations(best), tuned=list(space.keys), score=score,
        start_durations={k: space.base[k] for k in space.keys},
        fastest_nominal=(Found(dict(zip(space.keys, fastest[0][:nd])), space.amplitudes_of(fastest[0]), fastest[1])
                         if fastest else None),
        history=list(search.history), checked=checks, settings=s, perturbations=[p.label for p in perts],
        evaluated=len(search.scored), rejected_unreachable=search.rejected, gait_file=str(path), workers=workers,
        amplitudes=space.amplitudes_of(best),
        keyframes=({k: [float(x) for x in v] for k, v in space.keyframes(best).items()} if s.amplitudes else None),
        constraints=constraints.as_dict() if constraints is not None else None,
        feasible=bool(score.feasible and (not checks or checks[-1].walked)) if constraints is not None else True,
        trade_off=trade_off(search.scored, space, constraints) if constraints is not None else None,
        points=[v.point() for v in search.scored.values()] if constraints is not None else None)


def tune(settings: TuneSettings, progress: bool = True, ray_address: str | None = None) -> TuneResult:
    """Run the search (module doc). Unconstrained: RuntimeError if no candidate walks without falling.
    Constrained: the best feasible candidate that passes the long check, else the least-violating one
    (TuneResult.feasible False). ray_address: run the episodes as Ray tasks ("" a local instance, "HOST:PORT"
    a cluster; watschel_sim.executor)."""
    rob = load_robustness() if settings.constrained else None
    s = settings.validate(rob)
    path = gait_path(s.gait)
    gait = load_gait(path)
    s = replace(s, base_profile=s.start_profile(gait))
    for prof in (s.base_profile, "real"):
        gait.durations(prof)
    space = SearchSpace.of(gait, s)
    if s.constrained:
        own = speed_profile(s.servo_speed)
        profiles = [p for p in (own, s.base_profile, "real") if p in gait.profiles]
        speed = math.radians(s.servo_speed) * min(rob.levels["servo_speed"])
        seeds = list(dict.fromkeys(tuple(c) for c in space.seeds(profiles) + reach_seeds(space, speed)))
        seeds = [np.array(c) for c in seeds]
        perts, constraints = rob.twins(), rob.constraints
    else:
        seeds, perts, constraints = space.seeds((s.base_profile, "real")), default_perturbations(s.spread), None
    search = CrossEntropy(space, s, seeds, space.reachable)
    first = search.ask()  # before any worker starts: an unreachable search box fails at once
    workers = s.workers or os.cpu_count() or 1
    bar = tqdm(total=s.generations * s.population * len(perts), desc="tune", unit="episode", disable=not progress,
               dynamic_ncols=True, mininterval=1.0)
    evaluator = (ConstrainedEvaluator(path, s.foot, perts, workers, on_episode=lambda: bar.update(1),
                                      ray_address=ray_address, servo_speed=s.servo_speed) if s.constrained else
                 Evaluator(path, s.foot, perts, workers, on_episode=lambda: bar.update(1), ray_address=ray_address,
                           backend=s.backend))
    with bar, evaluator as ev:
        for gen in range(s.generations):
            cands = first if gen == 0 else search.ask()
            search.tell(cands, _scores(ev, space, cands, s.episode_s, constraints))
            bar.total -= (s.population - len(cands)) * len(perts)
            h = search.history[-1]
            bar.set_postfix(best=f"{h.best_score_m * 100:.2f} cm", rejected=search.rejected,
                            **({"feasible": h.feasible_so_far, "violation": f"{h.best_violation:.3f}"}
                               if constraints is not None else {}))
        ranked = search.ranked()
        if s.check_s > 0:
            bar.total += len(perts) * min(len(ranked), CHECKED)
            bar.refresh()
        best, score, checks = _check_best(ev, space, ranked, s.check_s, constraints)
    if best is None and constraints is not None:   # nothing feasible walks: the least-violating one, marked
        best, score = ranked[0]
    if best is None:
        raise RuntimeError("tune: no candidate walked without falling; widen the bounds or add generations")
    return _result(space, search, np.array(best), score, checks, s, path, perts, ev.workers, constraints)


# ---------------------------------------------------------------------- gait files (watschel_keyframes.gaitfile)
def _r5(x) -> float:
    return round(float(x), 5)


def _r(x, n=5):
    return None if x is None else round(float(x), n)


def constrained_record(result: TuneResult) -> dict:
    """The `tuning:` record of a profile of the constrained search (docs/walk.md "Tuning per servo speed")."""
    s, sc = result.settings, result.score
    twins = {o["perturbation"]: {"distance_m": _r(o["distance_m"]), "fell": o["fell"], "reach_min": _r(o["reach_min"], 3),
                                 "clearance_min_m": _r(o["clearance_min_m"], 5)}
             for o in (sc.twins or [])}
    t = {"method": f"constrained cross-entropy, seed {s.seed}, {s.generations} generations x {s.population} "
                   f"candidates, elite {s.elite}, bounds [{s.low:g}, {s.high:g}] s, rounded to 1 ms",
         "servo_speed_deg_s": float(s.servo_speed), "foot": s.foot or "default",
         "generation_0_seeds": "profiles " + ", ".join(dict.fromkeys((result.profile, s.base_profile, "real")))
                               + f" where present (clipped into the box), reach seeds x{list(REACH_SEED_MARGINS)}, "
                               "then log-uniform samples",
         "constraints": result.constraints, "episode_s": s.episode_s, "twins": result.perturbations,
         "rank": "feasible first by worst-case distance, then infeasible by summed normalised violation",
         "feasible": result.feasible, "violation": _r(sc.violation, 4), "score_m": _r(sc.score_m),
         "nominal_distance_m": _r(sc.nominal_m), "nominal_speed_m_s": _r(result.speed_m_s),
         "reach_min": _r(sc.reach_min, 3), "clearance_min_m": _r(sc.clearance_min_m), "check_s": s.check_s}
    if sc.check_distance_m is not None:
        t.update(check_distance_m=_r(sc.check_distance_m), check_min_distance_m=_r(sc.check_min_distance_m))
        if sc.check_reach_min is not None:
            t.update(check_reach_min=_r(sc.check_reach_min, 3), check_clearance_min_m=_r(sc.check_clearance_min_m))
    elif result.checked:
        t["check_failed"] = [c.as_dict() for c in result.checked]
    t["candidates_evaluated"] = result.evaluated
    if s.amplitudes:
        t["amplitude_search"] = {**{k: list(getattr(s, k)) for k in AMPLITUDE_NAMES}, "local": s.local}
        t["amplitudes"] = result.amplitudes
        t["rejected_unreachable"] = result.rejected_unreachable
    t["twin_outcomes"] = twins
    to = result.trade_off or {}
    t["trade_off"] = {k: to.get(k) for k in ("candidates", "feasible", "reaching_on_every_twin", "lifting_on_every_twin")}
    for k in ("best_clearance_when_reaching", "best_reach_when_lifting"):
        b = to.get(k)
        t["trade_off"][k] = None if b is None else {"reach_min": _r(b["reach_min"], 3),
                                                    "clearance_min_m": _r(b["clearance_min_m"]),
                                                    "durations": {n: _r(v, 3) for n, v in b["durations"].items()}}
    return t


def tuning_record(result: TuneResult) -> dict:
    """The `tuning:` record of a tuned profile: how it was searched and what it scored (docs/walk.md)."""
    if result.settings.constrained:
        return constrained_record(result)
    s, sc = result.settings, result.score
    seeds = ("the start profile below and profile 'real'" + (" (keyframes unchanged)" if s.amplitudes else "")
             + ", then " + (f"samples around the start profile (log-std {s.local:g})" if s.local > 0
                            else "log-uniform samples"))
    t = {"method": f"cross-entropy, seed {s.seed}, {s.generations} generations x {s.population} candidates, elite "
                   f"{s.elite}, bounds [{s.low:g}, {s.high:g}] s, rounded to 1 ms",
         "foot": s.foot or "default", "generation_0_seeds": seeds, "start_profile": result.start_durations,
         "episode_s": s.episode_s, "perturbations": result.perturbations,
         "score": f"worst-case distance over the perturbations, a fall scores {FALL_SCORE:g} m",
         "workers": result.workers, "score_m": _r5(sc.score_m), "nominal_distance_m": _r5(sc.nominal_m),
         "nominal_speed_m_s": _r5(result.speed_m_s), "check_s": s.check_s}
    if sc.check_distance_m is not None:
        t.update(check_distance_m=_r5(sc.check_distance_m), check_min_distance_m=_r5(sc.check_min_distance_m))
    t["candidates_evaluated"] = result.evaluated
    if result.fastest_nominal:
        t.update(fastest_nominal_distance_m=_r5(result.fastest_nominal.score.nominal_m),
                 fastest_nominal_score_m=_r5(result.fastest_nominal.score.score_m))
    if s.amplitudes:
        t["amplitude_search"] = {**{k: list(getattr(s, k)) for k in AMPLITUDE_NAMES}, "local": s.local}
        t["amplitudes"] = result.amplitudes
        t["rejected_unreachable"] = result.rejected_unreachable
    t["distances_m"] = {lab: _r5(d) for lab, d in zip(result.perturbations, sc.distances_m)}
    return t


def profile_note(result: TuneResult) -> str:
    if result.settings.constrained:
        return (f"tuned for a {result.settings.servo_speed:g} deg/s servo by `watschel-sim tune --servo-speed "
                f"{result.settings.servo_speed:g}{' --amplitudes' if result.settings.amplitudes else ''}` (constrained "
                f"search over {len(result.tuned)} segment durations"
                f"{' and 3 keyframe amplitudes' if result.settings.amplitudes else ''} on the "
                "robustness set of config/robustness.yaml; docs/walk.md): "
                + ("meets every constraint" if result.feasible else "INFEASIBLE: the least-violating candidate found"))
    return (f"tuned in the twin by `watschel-sim tune` (cross-entropy search over {len(result.tuned)} segment durations"
            f"{' and 3 keyframe amplitudes' if result.settings.amplitudes else ''}; docs/walk.md)")


def _played(gait: Gait) -> list[str]:
    """Each keyframe the gait plays, once, in playback order."""
    return list(dict.fromkeys(list(gait.start) + list(gait.cycle) + list(gait.end)))


def write_profile(path, name: str, result: TuneResult) -> Path:
    """Set `profiles.<name>` of the gait file to the tuned durations with its note and tuning record."""
    gait = load_gait(path)
    durations = {k: result.durations[k] for k in _played(gait) if k in result.durations}
    return set_profile(path, name, durations, note=profile_note(result), tuning=tuning_record(result))


def _text(x, scale: float, fmt: str) -> str:
    return "none measured" if x is None else format(x * scale, fmt)


def tuned_gait_header(result: TuneResult, name: str) -> str:
    """The comment at the top of a tuned gait file: how it derives from its source."""
    if not result.amplitudes:
        raise ValueError("tune: the result has no amplitudes (run the search with amplitudes=True)")
    src = load_gait(result.gait_file)
    am, s, sc = result.amplitudes, result.settings, result.score
    if s.constrained:
        score_line = (f"Constrained search for a {s.servo_speed:g} deg/s servo on the {len(result.perturbations)} twins "
                      "of config/robustness.yaml: "
                      + ("meets every constraint" if result.feasible else f"INFEASIBLE, violation {sc.violation:.3f}")
                      + f"; worst reach {_text(sc.reach_min, 1, '.2f')}, worst clearance "
                      f"{_text(sc.clearance_min_m, 1000, '.2f')} mm; nominal {sc.nominal_m * 1000:.1f} mm in "
                      f"{s.episode_s:g} s.")
    else:
        score_line = (f"Score (worst {s.episode_s:g} s distance over {len(result.perturbations)} twins, nominal and "
                      f"friction/mass/servo speed x{1 - s.spread:g}/x{1 + s.spread:g}): {sc.score_m * 1000:.1f} mm; "
                      f"nominal {sc.nominal_m * 1000:.1f} mm in {s.episode_s:g} s = {result.speed_m_s * 100:.2f} cm/s.")
    return "\n".join([
        f"{name}: derived from {Path(result.gait_file).name} by `watschel-sim tune --amplitudes"
        + (f" --servo-speed {s.servo_speed:g}" if s.constrained else "") + "` (docs/walk.md).",
        f"Keyframes {', '.join(result.tuned)}: alpha x{am['alpha_scale']:g}, stepp_diff_1 and stepp_diff_2 "
        f"x{am['step_scale']:g}, hip_z {am['hip_z_offset'] * 1000:+g} mm",
        f"(the others, {', '.join(k for k in src.keyframes if k not in result.tuned)}, as in the source). "
        "Every candidate passed watschel_ik.inverse (grid IK):",
        "unreachable ones were rejected, never clamped.",
        f"Search: cross-entropy, seed {s.seed}, {s.generations} generations x {s.population}, elite {s.elite}, "
        f"durations [{s.low:g}, {s.high:g}] s, alpha_scale {list(s.alpha_scale)},",
        f"step_scale {list(s.step_scale)}, hip_z_offset {list(s.hip_z_offset)} m, generation 0 "
        + (f"around profile '{s.base_profile}' (log-std {s.local:g})" if s.local > 0 else "log-uniform")
        + f", foot {s.foot or 'default'}.",
        score_line])


def write_tuned_gait(path, result: TuneResult, profile: str = "sim") -> Path:
    """A NEW gait file (never the source gait): the source's keyframes as scaled by the amplitude search, its
    sequence and 'real' profile, and the found timing as `profile`, with a header saying how it derives."""
    path = Path(path)
    if path.resolve() == Path(result.gait_file).resolve():
        raise ValueError(f"{path}: the tuned gait must go to a new file, not over its source gait")
    header = tuned_gait_header(result, path.stem)
    src = load_gait(result.gait_file)
    order = _played(src)
    real = {"note": "the source gait's real-robot timing (not tuned for these keyframes)",
            "durations": {k: src.profiles["real"][k] for k in order}}
    tuned = {"note": profile_note(result), "durations": {k: result.durations[k] for k in order if k in result.durations},
             "tuning": tuning_record(result)}
    sequence = {"start": list(src.start), "cycle": list(src.cycle), "end": list(src.end), "cycles": src.cycles}
    return write_gait(path, path.stem, result.keyframes, sequence, {"real": real, profile: tuned}, header=header)
