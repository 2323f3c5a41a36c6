"""Many open-loop episodes of the twin in one native batch (MuJoCo's batch API, `mujoco.batch.Batch`).

An episode is open loop when its servo commands depend only on the commanded sequence: the firmware's
frames and the servo model's latency, deadband and speed limit (`Twin._command`). `run_batch` plans every
episode's controls up front on its own twin, along the schedule `walk.play_chunks` advances
(`walk.episode_chunks`), then steps all episodes in C on `nthread` native threads (one MjData per thread,
nothing pickled), each on its twin's model (the perturbed twins of `walk.perturbed_twin`: friction and
mass in the model, the servo's kp, kv and torque in its actuators, its speed in the controls), `window`
steps per call. Each episode's rows are then judged chunk by chunk as `Twin.advance` judges them (the
same blow-up and fall rules, `twin.blow_up_rows` / `twin.fall_index`, at the same step), so the result
equals the sequential path's: the same Run (record="full") or its Outcome (record="outcome": the gCoM at
the first and last step, the fall and blow-up, what tuning needs; sensors off, three MjData fields
recorded per window, nothing kept per step). tests/test_batch.py checks both against the sequential
Twin and the per-step Python loop to the bit.

    from watschel_sim.batch import Episode, run_batch
    from watschel_sim.walk import gait_sequences
    seqs, plan = gait_sequences(twin, gait, "sim", duration=5.0)
    [out] = run_batch([Episode(twin, seqs, plan.seconds)], nthread=2)
    out.distance_m, out.fell

Closed loop (controls computed from the state every step, e.g. an IMU adaptation) cannot be planned: it
runs on `Twin(stepping="python")` with `advance(..., feedback=f)`. `tune_episodes` is the batched
equivalent of `watschel_sim.tune._episode` for a list of tasks (`watschel-sim tune --backend batch`).
"""
from __future__ import annotations

import copy
import pickle
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from mujoco.batch import Batch

from watschel_core.numbers import number, one_of

from .model import BASE
from .twin import (
    STATE,
    Run,
    Twin,
    blow_up_message,
    blow_up_rows,
    fall_index,
    fall_message,
    tilt_of,
)
from .walk import MAX_EPISODE_S, episode_chunks, gait_sequences, play_chunks

RECORDS = ("outcome", "full")     # what run_batch returns per episode: an Outcome, or the whole Run
WINDOW = 250                      # steps per native call (the sequential path's 0.25 s chunk)
MAX_WINDOW = 100_000
MAX_THREADS = 256
MAX_BYTES = 2 * 1024 ** 3         # default bound on what a batch allocates (controls, recording, buffers)
GROUP = 128                       # episodes per run_batch call in tune_episodes
INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION   # a batch row: the whole state, warmstart and controls too
FIELDS = ("subtree_com", "xpos", "xquat")           # recorded for an Outcome: the com, base_pos, base_quat sensors


@dataclass
class Episode:
    """One open-loop episode: `seqs` played as walk.play_chunks plays them on `twin` for `seconds`."""

    twin: Twin
    seqs: list
    seconds: float
    stop_on_fall: bool = True
    chunk: float = 0.25


@dataclass(frozen=True)
class Outcome:
    """What an episode gave, as its Run would say: gCoM (x, y) at the first and the last recorded step."""

    gcom_start: tuple
    gcom_end: tuple
    steps: int                 # rows the Run would hold
    duration: float            # s, the Run's last time
    fell: bool
    fall_time: float | None    # as Run.fall_time: counted from the start of the sequence it fell in
    blew_up: bool
    message: str

    @property
    def distance_m(self) -> float:
        """gCoM x at the end minus at the start (tune's distance)."""
        return float(self.gcom_end[0] - self.gcom_start[0])

    @classmethod
    def of(cls, run: Run) -> "Outcome":
        return cls(tuple(float(v) for v in run.gcom[0]), tuple(float(v) for v in run.gcom[-1]), len(run.time),
                   run.duration, bool(run.fell), run.fall_time, bool(run.blew_up), run.message)


def _run_row_bytes(twin: Twin) -> int:
    """Bytes of one recorded step of a Run (float columns and the two contact flags)."""
    floats = 1 + 4 * 6 + len(twin.hinge_names) + 2 + 1 + 3 + 2   # time, 6 x 4 columns, hinges, gcom, com_z, base_pos, clearance
    return 8 * floats + 2


def batch_bytes(episodes: list[Episode], record: str = "outcome", window: int = WINDOW) -> int:
    """What run_batch would allocate, in bytes: the controls planned up front, the recorded Runs (record="full")
    and the per-call buffers of `window` steps."""
    twin = episodes[0].twin
    m = twin.model
    steps = [int(round(e.seconds / m.opt.timestep)) for e in episodes]
    per_step = 8 * m.nu + (8 * 4 + _run_row_bytes(twin) if record == "full" else 0)
    rec = m.nsensordata if record == "full" else sum(getattr(twin.data, f).size for f in FIELDS)
    buffers = len(episodes) * min(window, max(steps)) * 8 * (mujoco.mj_stateSize(m, STATE) + rec + m.nu)
    return sum(steps) * per_step + buffers


def _check(episodes, nthread, record, window, max_bytes) -> None:
    if not isinstance(episodes, (list, tuple)) or not episodes or not all(isinstance(e, Episode) for e in episodes):
        raise ValueError("batch: episodes must be a non-empty list of Episode")
    number(nthread, "batch: nthread", low=1, high=MAX_THREADS, integer=True)
    one_of(record, "batch: record", RECORDS)
    number(window, "batch: window (steps per call)", low=1, high=MAX_WINDOW, integer=True)
    number(max_bytes, "batch: max_bytes", low=0, low_open=True)
    dt = episodes[0].twin.model.opt.timestep
    for i, e in enumerate(episodes):
        number(e.seconds, f"batch: episode {i} seconds", low=0, low_open=True, high=MAX_EPISODE_S)
        if getattr(e.twin, "firmware", None) is not None:
            raise ValueError(f"batch: episode {i}'s twin has targets='firmware': the emulated chip is in the loop, "
                             "nothing to plan up front; play it with walk.play_chunks")
        if e.twin.model.opt.timestep != dt:
            raise ValueError(f"batch: episode {i} has timestep {e.twin.model.opt.timestep} s, episode 0 {dt} s; "
                             "one batch steps one timestep")
    need = batch_bytes(episodes, record, window)
    if need > max_bytes:
        seconds = sum(e.seconds for e in episodes)
        raise ValueError(f"batch: {len(episodes)} episodes ({seconds:g} s of sim time) with record='{record}' need "
                         f"about {need / 1e6:.0f} MB, more than max_bytes = {max_bytes / 1e6:.0f} MB; run fewer "
                         "episodes per call (tune_episodes splits its tasks into groups)"
                         + (" or record='outcome'" if record == "full" else ""))


# ---------------------------------------------------------------------- planning (no physics)
@dataclass
class _Plan:
    episode: Episode
    state0: np.ndarray        # the INTEGRATION row the episode starts from (the twin reset to standing)
    ctrl: np.ndarray          # (N, nu) actuator controls of every step
    target: np.ndarray | None  # (N, 4) servo targets sent (record="full")
    chunks: list              # (first step, steps, Run time origin t0, episode offset) per chunk advanced

    @property
    def steps(self) -> int:
        return len(self.ctrl)


def _command_key(ep: Episode) -> bytes:
    """What an episode's controls depend on: its sequences and length, and its twin's command path (servo
    model, calibration, target source, standing pose, timestep, geometry); not the model's friction or mass."""
    t = ep.twin
    return pickle.dumps(([(q.times.tobytes(), q.positions.tobytes()) for q in ep.seqs], ep.seconds, ep.chunk,
                         t.servo, t.calibration, t.target_source, t.standing.tobytes(), t.model.opt.timestep,
                         t.geometry))


def _plans(episodes: list[Episode], full: bool) -> list[_Plan]:
    """Every episode's plan; episodes with the same command (the tuner's nominal, friction and mass twins of a
    candidate) share their controls and take only their own starting state."""
    plans, seen = [], {}
    for ep in episodes:
        key = _command_key(ep)
        if key not in seen:
            seen[key] = _plan(ep, full)
            plans.append(seen[key])
            continue
        twin = ep.twin
        twin.reset()   # what episode_chunks does first
        state0 = np.empty(mujoco.mj_stateSize(twin.model, INTEGRATION))
        mujoco.mj_getState(twin.model, twin.data, state0, INTEGRATION)
        plans.append(replace(seen[key], episode=ep, state0=state0))
    return plans


def _plan(ep: Episode, full: bool) -> _Plan:
    """Walk the episode's schedule on its twin without stepping: the controls Twin.advance would apply, chunk
    by chunk, with the twin's clock moved as mj_step moves it (time += timestep, bit for bit)."""
    twin = ep.twin
    m, d = twin.model, twin.data
    dt = m.opt.timestep
    state0, ctrl, target, chunks, start = None, [], [], [], 0
    for offset, n in episode_chunks(twin, ep.seqs, ep.seconds, ep.chunk):
        if state0 is None:
            state0 = np.empty(mujoco.mj_stateSize(m, INTEGRATION))
            mujoco.mj_getState(m, d, state0, INTEGRATION)
        sent, acted, setpoints, rows = twin._command(n)
        chunks.append((start, n, twin._t0(), offset))
        twin._sent, twin._acted, twin._ctrl = sent[-1].copy(), acted[-1].copy(), setpoints[-1].copy()
        d.ctrl[:] = rows[-1]
        t = float(d.time)
        for _ in range(n):
            t += dt
        d.time = t
        ctrl.append(rows)
        if full:
            target.append(twin.calibration.to_angle(sent))
        start += n
    twin.reset()
    if state0 is None:
        raise ValueError("batch: an episode with no steps (seconds shorter than one timestep?)")
    return _Plan(ep, state0, np.concatenate(ctrl), np.concatenate(target) if full else None, chunks)


# ---------------------------------------------------------------------- judging (after the physics)
class _Judge:
    """One episode's rows as they come window by window, judged in the chunks of its plan as Twin.advance
    judges them (Twin._judge for a Run; for an Outcome the same rules on the recorded fields)."""

    def __init__(self, plan: _Plan, full: bool):
        self.plan, self.full = plan, full
        self.twin = plan.episode.twin
        self.k = 0                      # the next chunk to judge
        self.rows = None                # (states, extra) from that chunk's first step on
        self.runs: list[Run] = []       # full: the chunk Runs
        self.first = self.last = None   # outcome: gCoM at the first and the last kept step
        self.steps, self.duration = 0, 0.0
        self.fell, self.fall_time, self.blew_up, self.message = False, None, False, "ok"
        self.done, self.replay = False, False

    def feed(self, s: int, states: np.ndarray, extra, rose: np.ndarray) -> None:
        """The rows of steps s, s + 1, ... (states (W, nstate); extra: sensordata (W, n) or the FIELDS of the
        base body) and which warning counters rose in that call."""
        valid = min(len(states), self.plan.steps - s)
        stop = None   # the step where a warning stopped the rollout (its rows repeat from there)
        if rose.any():
            same = states[:, 0] == states[-1, 0]
            stop = s + (len(same) - int(np.argmin(same[::-1])) if not same.all() else 0)
            if stop >= s + valid:
                stop = None                            # in the idle rows after the episode's end
            elif not rose[_INSTABILITY].any():         # a warning Twin.advance goes on after: replay it
                self.replay = self.done = True
                return
        new = (states[:valid], _slice(extra, 0, valid))
        self.rows = new if self.rows is None else (np.concatenate([self.rows[0], new[0]]),
                                                   _join(self.rows[1], new[1]))
        have = s + valid
        while self.k < len(self.plan.chunks) and not self.done:
            start, n, t0, offset = self.plan.chunks[self.k]
            warned = stop is not None and start <= stop < start + n
            if have < start + n and not warned:
                return
            st, ex = self.rows
            got = min(len(st), n)
            chunk, more = st[:got], _slice(ex, 0, got)
            if got < n:   # the rollout stopped: as mujoco.rollout records, its last row repeats to the chunk's end
                chunk, more = _repeat_last(chunk, n - got), _repeat_last(more, n - got)
            self.rows = (st[got:], _slice(ex, got, None))
            self._judge(chunk, more, warned, t0, offset)
            self.k += 1
        if self.k == len(self.plan.chunks):
            self.done = True

    def _judge(self, states, extra, warned: bool, t0: float, offset: float) -> None:
        start, n = self.plan.chunks[self.k][0], len(states)
        stop_on_fall = self.plan.episode.stop_on_fall
        if self.full:
            ctrl = self.plan.ctrl[start:start + n][:, self.twin._act]
            run, _ = self.twin._judge(states, extra, self.plan.target[start:start + n], ctrl, warned, t0)
            run.time = run.time + offset
            self.runs.append(run)
            self.done = run.blew_up or (run.fell and stop_on_fall)
            return
        com, pos, quat = extra
        kept = blow_up_rows(states, warned)
        keep = n if kept is None else kept
        if self.first is None:
            self.first = com[0, :2].copy()
        self.last = com[keep - 1, :2].copy()
        self.steps += keep
        self.duration = float(states[keep - 1, 0] - t0 + offset)
        if kept is not None:   # as Twin._judge: the message says where the data stands after the chunk
            self.blew_up, self.done = True, True
            self.message = blow_up_message(float(states[-1, 0])) if self.message == "ok" else self.message
            return
        tilt, height = tilt_of(quat), pos[:, 2]
        k = fall_index(tilt, height, self.twin.config)
        if k is not None:
            if not self.fell:   # as Run.concat: the first fall's time and message
                self.fell, self.fall_time = True, float(states[k, 0] - t0)
                self.message = fall_message(self.fall_time, tilt[k], height[k])
            self.done = stop_on_fall

    def result(self):
        ep = self.plan.episode
        if self.replay:
            run = play_chunks(ep.twin, ep.seqs, ep.seconds, ep.stop_on_fall, ep.chunk)
            return run if self.full else Outcome.of(run)
        if self.full:
            return Run.concat(self.runs)
        return Outcome(tuple(float(v) for v in self.first), tuple(float(v) for v in self.last), self.steps,
                       self.duration, self.fell, self.fall_time, self.blew_up, self.message)


_INSTABILITY = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                 mujoco.mjtWarning.mjWARN_BADQACC)]


def _slice(extra, a, b):
    return extra[a:b] if isinstance(extra, np.ndarray) else tuple(x[a:b] for x in extra)


def _join(a, b):
    return np.concatenate([a, b]) if isinstance(a, np.ndarray) else tuple(np.concatenate([x, y]) for x, y in zip(a, b))


def _repeat_last(extra, n):
    if isinstance(extra, np.ndarray):
        return np.concatenate([extra, np.repeat(extra[-1:], n, axis=0)])
    return tuple(_repeat_last(x, n) for x in extra)


# ---------------------------------------------------------------------- the batch
def _outcome_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of `model` with the sensors off: the same physics bit for bit, FIELDS hold what an Outcome needs."""
    m = copy.copy(model)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    return m


def run_batch(episodes: list[Episode], nthread: int = 1, record: str = "outcome", window: int = WINDOW,
              max_bytes: float = MAX_BYTES) -> list:
    """Play open-loop episodes natively, all in one batch: per episode an Outcome (record="outcome") or its
    Run (record="full"), each equal to walk.play_chunks(ep.twin, ep.seqs, ep.seconds, ...) on that twin.

    nthread: native threads, the caller's included (results do not depend on it). window: steps per native
    call. A batch whose controls, recording and buffers would exceed max_bytes is refused before anything
    is allocated (ValueError naming the size). The episodes' twins are left reset to standing.
    """
    _check(episodes, nthread, record, window, max_bytes)
    full = record == "full"
    plans = _plans(episodes, full)
    twin0 = episodes[0].twin
    models, own = [], {}
    for e in episodes:   # one model per distinct twin: sensors off for an Outcome (a copy), else the twin's
        key = id(e.twin.model)
        if key not in own:
            own[key] = e.twin.model if full else _outcome_model(e.twin.model)
        models.append(own[key])
    b = Batch(twin0.model, nsim=len(plans), nthread=int(nthread))
    b.set_models(models)
    b.state[:] = np.stack([p.state0 for p in plans])
    base = twin0.model.body(BASE).id
    judges = [_Judge(p, full) for p in plans]
    items = (int(STATE), "sensordata") if full else (int(STATE),) + FIELDS
    nu = twin0.model.nu
    active = list(range(len(plans)))
    s = 0
    while active:
        w = min(window, max(plans[i].steps - s for i in active))
        ids = np.array(active, np.int32)
        control = np.empty((len(ids), w, nu))
        for r, i in enumerate(active):
            rows = plans[i].ctrl[s:s + w]
            control[r, :len(rows)] = rows
            control[r, len(rows):] = rows[-1]   # past its end an episode idles; those rows are dropped
        warn0 = b.warning[ids, :, 1].copy()
        out = b.rollout(w, control, record=items, ids=ids)
        rose = b.warning[ids, :, 1] > warn0
        for r, i in enumerate(active):
            extra = out["sensordata"][r] if full else tuple(out[f][r][:, base] for f in FIELDS)
            judges[i].feed(s, out[int(STATE)][r], extra, rose[r])
        active = [i for i in active if not judges[i].done]
        s += w
    return [j.result() for j in judges]


# ---------------------------------------------------------------------- tuning
def tune_episodes(tasks, gait, twins: list[Twin], poses: dict, nthread: int = 1, group: int = GROUP,
                  on_episode=None) -> list[tuple[float, bool]]:
    """The batched watschel_sim.tune._episode: each task (durations dict, joint poses dict or None = `poses`,
    twin index, seconds) -> (distance m, fell), in task order, `group` episodes per run_batch call."""
    number(group, "batch: group", low=1, integer=True)
    out = []
    tasks = list(tasks)
    for i in range(0, len(tasks), int(group)):
        eps = []
        for durations, q, k, seconds in tasks[i:i + int(group)]:
            g = gait.with_profile("_candidate", durations)
            seqs, plan = gait_sequences(twins[k], g, "_candidate", duration=seconds, poses=poses if q is None else q)
            eps.append(Episode(twins[k], seqs, plan.seconds))
        for o in run_batch(eps, nthread):
            out.append((o.distance_m, bool(o.fell or o.blew_up)))
            if on_episode is not None:
                on_episode()
    return out
