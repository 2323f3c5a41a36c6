"""The keyframe studio's editing state, without any GUI: the current pose both ways through the
kinematics (PoseState), and a gait file being edited with undo/redo and a validated,
comment-preserving save (GaitDocument).

Everything here is plain Python (numpy; the YAML through watschel_keyframes.gaitfile, the one gait-file
writer) and is tested without a browser; `app.py` only wires it to viser widgets, `body.py` draws the robot.
"""
from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from watschel_core.config import Geometry, ServoCalibration, load_geometry, load_servos
from watschel_core.names import JOINT_NAMES, POSE_NAMES
from watschel_core.sequence import KeyframeSequence, SequenceError
from watschel_ik.kinematics import UnreachableError, forward, inverse
from watschel_keyframes.gait import Gait, GaitError, gait_path, load_gait
from watschel_keyframes.gaitfile import DECIMALS, IK_METHOD, flow, number_value, read_document, save_document

SECTIONS = ("start", "cycle", "end")
"""The three parts of a gait's sequence, played start once, cycle `cycles` times, end once."""
JOINT_SYMBOLS = ("δ11", "δ12", "δ21", "δ22")


class StudioError(ValueError):
    """An edit, load or save the studio refuses; the message says what and why. Nothing changed."""


# ----------------------------------------------------------------------------- pose (IK <-> FK)
def pose_ranges(geometry: Geometry, n: int = 9) -> np.ndarray:
    """(4, 2) [min, max] of each IK variable over the joint limits (slider ranges), via forward()."""
    axes = [np.linspace(lo, hi, n) for lo, hi in zip(geometry.lower, geometry.upper)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 4)
    p = forward(grid, geometry)  # eqs. (1)-(5)
    return np.stack([p.min(axis=0), p.max(axis=0)], axis=1)


class PoseState:
    """The studio's current pose, kept consistent both ways: IK variables <-> joint angles <-> pulses.

    Moving an IK variable solves the IK (paper eqs. 6-11, the pulse-grid search); moving a joint
    runs the FK (eqs. 1-5). A request the robot cannot reach raises StudioError and keeps the last
    valid pose.
    """

    def __init__(self, geometry: Geometry, servos: ServoCalibration, pose=None):
        self.geometry, self.servos = geometry, servos
        self.pose = np.zeros(4)
        self.joints = np.zeros(4)
        if pose is None:
            self.set_joints(np.clip(np.zeros(4), geometry.lower, geometry.upper))
        else:
            self.set_pose(pose)

    @property
    def pulses(self) -> np.ndarray:
        """Integer servo pulse widths (µs), JOINT_NAMES order."""
        return self.servos.to_pulse(self.joints)

    def set_pose(self, pose) -> None:
        """Set all four IK variables [hip_z, alpha, stepp_diff_1, stepp_diff_2]; StudioError if unreachable."""
        pose = np.asarray(pose, dtype=float).reshape(4)
        try:
            q = inverse(pose, self.geometry, method=IK_METHOD, servos=self.servos)
        except UnreachableError as e:
            raise StudioError(f"unreachable: {e}; kept the last valid pose") from None
        except ValueError as e:
            raise StudioError(f"invalid pose: {e}") from None
        self._check_pulses(q)
        self.pose, self.joints = pose.copy(), q

    def set_ik(self, var: str | int, value: float) -> None:
        """Change one IK variable (by name or index), solve the IK."""
        i = POSE_NAMES.index(var) if isinstance(var, str) else int(var)
        pose = self.pose.copy()
        pose[i] = float(value)
        self.set_pose(pose)

    def set_joints(self, joints) -> None:
        """Set all four joint angles (rad); FK gives the IK variables. StudioError outside the limits."""
        q = np.asarray(joints, dtype=float).reshape(4)
        g = self.geometry
        for j in range(4):
            if not math.isfinite(q[j]):
                raise StudioError(f"{JOINT_SYMBOLS[j]} ({JOINT_NAMES[j]}) must be a finite angle, got {q[j]}")
            if not g.lower[j] - 1e-9 <= q[j] <= g.upper[j] + 1e-9:
                raise StudioError(f"{JOINT_SYMBOLS[j]} ({JOINT_NAMES[j]}) = {q[j]:.4f} rad is outside its limits "
                                  f"[{g.lower[j]:.4f}, {g.upper[j]:.4f}]; kept the last valid pose")
        q = np.clip(q, g.lower, g.upper)
        self._check_pulses(q)
        self.joints, self.pose = q, forward(q, g)  # eqs. (1)-(5)

    def _check_pulses(self, q) -> None:
        try:
            self.servos.to_pulse(q)
        except ValueError as e:  # calibration narrower than the joint limits
            raise StudioError(f"no servo pulse for it: {e}; kept the last valid pose") from None

    def set_joint(self, j: int, value: float) -> None:
        q = self.joints.copy()
        q[int(j)] = float(value)
        self.set_joints(q)


# ----------------------------------------------------------------------------- gait draft
@dataclass
class Draft:
    """The editable content of a gait file (what undo snapshots)."""

    keyframes: dict        # name -> np.ndarray (4,) IK variables, file order
    sections: dict         # "start"/"cycle"/"end" -> list of keyframe names
    cycles: int
    durations: dict        # profile -> {keyframe name: seconds}

    @classmethod
    def from_gait(cls, gait: Gait) -> "Draft":
        return cls(keyframes={k: np.array(v, float) for k, v in gait.keyframes.items()},
                   sections={"start": list(gait.start), "cycle": list(gait.cycle), "end": list(gait.end)},
                   cycles=int(gait.cycles), durations={p: dict(d) for p, d in gait.profiles.items()})

    def copy(self) -> "Draft":
        return Draft(keyframes={k: v.copy() for k, v in self.keyframes.items()},
                     sections={k: list(v) for k, v in self.sections.items()}, cycles=self.cycles,
                     durations={p: dict(d) for p, d in self.durations.items()})

    def timeline(self) -> list[tuple[str, str]]:
        """One pass through the sequence: (section, keyframe name) for start, one cycle, end."""
        return [(s, n) for s in SECTIONS for n in self.sections[s]]

    def referenced(self) -> set:
        return {n for s in SECTIONS for n in self.sections[s]}


class GaitDocument:
    """A gait file being edited: the Draft, its undo/redo history, the selection, and the YAML round-trip."""

    def __init__(self, path: str | os.PathLike, geometry: Geometry | None = None,
                 servos: ServoCalibration | None = None, max_undo: int = 200):
        self.geometry = geometry or load_geometry()
        self.servos = servos or load_servos()
        self.path = gait_path(path)
        try:
            gait = load_gait(self.path)
        except GaitError as e:
            raise StudioError(f"cannot open gait: {e}") from None
        try:  # the round-trip document the save writes the draft into; its text keeps untouched lines
            self._text, self._doc = read_document(self.path)
        except GaitError as e:  # load_gait read it a moment ago: only a race gets here
            raise StudioError(f"cannot open gait: {e}") from None
        self.name = gait.name
        self.draft = Draft.from_gait(gait)
        self.saved = self.draft.copy()
        self.selected = 0
        self._undo: list[tuple[Draft, int, str]] = []
        self._redo: list[tuple[Draft, int, str]] = []
        self.max_undo = max_undo

    # -- queries
    @property
    def profiles(self) -> list[str]:
        return list(self.draft.durations)

    @property
    def dirty(self) -> bool:
        d, s = self.draft, self.saved
        return not (d.sections == s.sections and d.cycles == s.cycles and d.durations == s.durations
                    and list(d.keyframes) == list(s.keyframes)
                    and all(np.array_equal(d.keyframes[k], s.keyframes[k]) for k in d.keyframes))

    def timeline(self) -> list[tuple[str, str]]:
        return self.draft.timeline()

    def entry(self, index: int | None = None) -> tuple[str, str]:
        tl = self.timeline()
        i = self.selected if index is None else index
        if not tl:
            raise StudioError("the sequence is empty")
        if not 0 <= i < len(tl):
            raise StudioError(f"no keyframe at position {i}; the sequence has {len(tl)}")
        return tl[i]

    def pose_of(self, index: int | None = None) -> np.ndarray:
        return self.draft.keyframes[self.entry(index)[1]].copy()

    def labels(self) -> list[str]:
        """One label per timeline entry, e.g. '04 cycle  lean_left' (unique, for a dropdown)."""
        return [f"{i:02d} {s:<5} {n}" for i, (s, n) in enumerate(self.timeline())]

    def gait(self, source: str | None = None) -> Gait:
        """The draft as a Gait (what load_gait would return for the saved file)."""
        d = self.draft
        return Gait(name=self.name, keyframes={k: v.copy() for k, v in d.keyframes.items()},
                    start=tuple(d.sections["start"]), cycle=tuple(d.sections["cycle"]), end=tuple(d.sections["end"]),
                    cycles=d.cycles, profiles={p: dict(v) for p, v in d.durations.items()},
                    source=source or str(self.path))

    def sequence(self, profile: str, cycles: int | None = None) -> KeyframeSequence:
        """The validated joint-space sequence of the draft; StudioError naming what is wrong."""
        if profile not in self.draft.durations:
            raise StudioError(f"no timing profile '{profile}'; have {self.profiles}")
        try:
            return self.gait().joint_sequence(profile, cycles, self.geometry, method=IK_METHOD, servos=self.servos)
        except (GaitError, SequenceError, UnreachableError) as e:
            raise StudioError(str(e)) from None

    # -- history
    def _push(self, what: str) -> None:
        self._undo.append((self.draft.copy(), self.selected, what))
        del self._undo[:-self.max_undo]
        self._redo.clear()

    def _rollback(self) -> None:
        """Restore the snapshot the failing edit pushed (the edit changed nothing, so forget it)."""
        self.draft, self.selected, _ = self._undo.pop()

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    def undo(self) -> str:
        if not self._undo:
            raise StudioError("nothing to undo")
        draft, sel, what = self._undo.pop()
        self._redo.append((self.draft, self.selected, what))
        self.draft, self.selected = draft, sel
        return what

    def redo(self) -> str:
        if not self._redo:
            raise StudioError("nothing to redo")
        draft, sel, what = self._redo.pop()
        self._undo.append((self.draft, self.selected, what))
        self.draft, self.selected = draft, sel
        return what

    # -- edits (each one undoable; a refused edit raises StudioError and changes nothing)
    def select(self, index: int) -> tuple[str, str]:
        e = self.entry(index)
        self.selected = index
        return e

    def _new_name(self, name: str | None, base: str) -> str:
        if name:
            name = name.strip()
            if not name.isidentifier():
                raise StudioError(f"keyframe name {name!r} must be letters, digits and '_' (not starting with a digit)")
            if name in self.draft.keyframes:
                raise StudioError(f"a keyframe named '{name}' exists already")
            return name
        k = 1
        while f"{base}_{k}" in self.draft.keyframes:
            k += 1
        return f"{base}_{k}"

    def _check_reachable(self, name: str, pose) -> np.ndarray:
        try:
            return inverse(np.asarray(pose, float), self.geometry, method=IK_METHOD, servos=self.servos)
        except UnreachableError as e:
            raise StudioError(f"keyframe '{name}' would be unreachable: {e}") from None

    def _insert_after_selected(self, name: str, pose, durations: dict) -> int:
        tl = self.timeline()
        if tl:
            sec, _ = tl[self.selected]
            pos_in_sec = sum(1 for s, _ in tl[:self.selected] if s == sec) + 1
        else:
            sec, pos_in_sec = "cycle", 0
        kf = self.draft.keyframes
        items = list(kf.items())
        after = tl[self.selected][1] if tl else None
        at = next((i + 1 for i, (k, _) in enumerate(items) if k == after), len(items))
        items.insert(at, (name, np.asarray(pose, float).copy()))
        self.draft.keyframes = dict(items)
        self.draft.sections[sec].insert(pos_in_sec, name)
        for p, d in self.draft.durations.items():
            d[name] = durations[p]
        self.selected = sum(len(self.draft.sections[s]) for s in SECTIONS[:SECTIONS.index(sec)]) + pos_in_sec
        return self.selected

    def _segment_defaults(self) -> dict:
        tl = self.timeline()
        if tl:
            n = tl[self.selected][1]
            return {p: d.get(n, min(d.values(), default=0.3)) for p, d in self.draft.durations.items()}
        return {p: min(d.values(), default=0.3) for p, d in self.draft.durations.items()}

    def add(self, pose, name: str | None = None) -> str:
        """Insert a new keyframe holding `pose` after the selected one (same section), select it."""
        name = self._new_name(name, "keyframe")
        self._check_reachable(name, pose)
        self._push(f"add '{name}'")
        self._insert_after_selected(name, np.round(np.asarray(pose, float), DECIMALS), self._segment_defaults())
        return name

    def duplicate(self, name: str | None = None) -> str:
        """Copy the selected keyframe (pose and durations) under a new name, right after it."""
        _, src = self.entry()
        name = self._new_name(name, src)
        self._push(f"duplicate '{src}' as '{name}'")
        self._insert_after_selected(name, self.draft.keyframes[src], self._segment_defaults())
        return name

    def delete(self) -> str:
        """Remove the selected entry from the sequence; its keyframe too if nothing else plays it."""
        sec, name = self.entry()
        if len(self.timeline()) == 1:
            raise StudioError(f"cannot delete '{name}': a gait must play at least one keyframe")
        self._push(f"delete '{name}'")
        pos = sum(1 for s, _ in self.timeline()[:self.selected] if s == sec)
        del self.draft.sections[sec][pos]
        if name not in self.draft.referenced():
            del self.draft.keyframes[name]
            for d in self.draft.durations.values():
                d.pop(name, None)
        self.selected = min(self.selected, len(self.timeline()) - 1)
        return name

    def move(self, delta: int) -> tuple[str, str]:
        """Move the selected entry one place earlier (-1) or later (+1); at a section border it
        changes section (the last of `start` moved down becomes the first of `cycle`)."""
        if delta not in (-1, 1):
            raise StudioError(f"move by -1 or +1, got {delta!r}")
        sec, name = self.entry()
        tl = self.timeline()
        i = self.selected
        si = SECTIONS.index(sec)
        pos = sum(1 for s, _ in tl[:i] if s == sec)
        items = self.draft.sections[sec]
        j = pos + delta
        if 0 <= j < len(items):
            self._push(f"move '{name}'")
            items[pos], items[j] = items[j], items[pos]
            self.selected = i + delta
        else:
            nsi = si + delta
            if not 0 <= nsi < len(SECTIONS):
                raise StudioError(f"'{name}' is already the {'first' if delta < 0 else 'last'} keyframe")
            self._push(f"move '{name}' to {SECTIONS[nsi]}")
            del items[pos]
            target = self.draft.sections[SECTIONS[nsi]]
            if delta < 0:
                target.append(name)
            else:
                target.insert(0, name)
            # the flat position is unchanged: the entry stays between the same neighbours
        return self.timeline()[self.selected]

    def set_pose(self, pose, index: int | None = None) -> str:
        """Store `pose` into the keyframe at `index` (default: the selected one)."""
        _, name = self.entry(index)
        pose = np.round(np.asarray(pose, float).reshape(4), DECIMALS)
        self._check_reachable(name, pose)
        if np.array_equal(pose, self.draft.keyframes[name]):
            return name
        self._push(f"set pose of '{name}'")
        self.draft.keyframes[name] = pose
        return name

    def set_duration(self, profile: str, seconds: float, index: int | None = None) -> str:
        """Segment duration (s) into the keyframe at `index` (default: selected) in timing profile `profile`."""
        _, name = self.entry(index)
        if profile not in self.draft.durations:
            raise StudioError(f"no timing profile '{profile}'; have {self.profiles}")
        try:
            seconds = float(seconds)
        except (TypeError, ValueError):
            raise StudioError(
                f"duration of '{name}' in profile '{profile}' must be a number, got {seconds!r}") from None
        if not math.isfinite(seconds) or seconds <= 0:
            raise StudioError(f"duration of '{name}' in profile '{profile}' must be > 0 s, got {seconds}")
        if self.draft.durations[profile].get(name) == seconds:
            return name
        self._push(f"duration of '{name}' ({profile})")
        self.draft.durations[profile][name] = seconds
        return name

    def set_cycles(self, cycles: int) -> int:
        if isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)) or cycles < 0:
            raise StudioError(f"cycles must be an integer >= 0, got {cycles!r}")
        if int(cycles) != self.draft.cycles:
            self._push("cycles")
            self.draft.cycles = int(cycles)
        return self.draft.cycles

    # -- save
    def _updated_doc(self):
        """The loaded YAML document with the draft written in: comments, notes and unknown keys kept."""
        doc = copy.deepcopy(self._doc)
        d = self.draft
        kfs = doc["keyframes"]
        for k in [k for k in kfs if k not in d.keyframes]:
            del kfs[k]
        for i, (k, pose) in enumerate(d.keyframes.items()):
            values = {v: number_value(x) for v, x in zip(POSE_NAMES, pose)}
            if k in kfs and isinstance(kfs[k], dict):
                for v, x in values.items():
                    if kfs[k].get(v) != x:
                        kfs[k][v] = x
            else:
                kfs.insert(min(i, len(kfs)), k, flow(values))
        # file order = draft order (only new keys were inserted; deletions keep the rest in order)
        seq = doc["sequence"]
        for s in SECTIONS:
            if s in seq and isinstance(seq[s], list):
                seq[s][:] = d.sections[s]
            elif d.sections[s] or s in seq:
                seq[s] = flow(d.sections[s])
        seq["cycles"] = d.cycles
        for p, durs in d.durations.items():
            target = doc["profiles"][p]["durations"]
            for k in [k for k in target if k not in durs]:
                del target[k]
            for k, v in durs.items():
                if target.get(k) != v:
                    target[k] = number_value(v)
        return doc

    def save(self, path: str | os.PathLike | None = None) -> Path:
        """Write the draft to `path` (default: the file it came from), validated before it replaces anything.

        watschel_keyframes.gaitfile.save_document writes the YAML to a temporary file beside the
        target; load_gait() and every profile's joint_sequence() must accept it, else StudioError (the
        target file is untouched). Lines the edits did not touch keep their bytes.
        """
        target = Path(path) if path is not None else self.path
        doc = self._updated_doc()
        try:
            text = save_document(target, doc, self._text, geometry=self.geometry, method=IK_METHOD,
                                 servos=self.servos)
        except GaitError as e:
            raise StudioError(str(e)) from None
        self._text, self._doc = text, doc
        self.path = target
        self.saved = self.draft.copy()
        return target
