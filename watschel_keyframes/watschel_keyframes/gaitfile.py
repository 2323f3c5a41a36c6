"""The one gait-file writer: round-trip YAML that keeps comments, key order and unknown keys.

    from watschel_keyframes.gaitfile import set_profile, write_gait
    set_profile("config/gaits/paper.yaml", "sim", {"stand_up": 0.3, ...}, note="tuned", tuning={...})
    write_gait("config/gaits/new.yaml", "new", keyframes, sequence, profiles, header="how it derives")

Every write goes through `save_document`: the YAML is written to a temporary file beside the target,
`load_gait` must accept it and every profile's `joint_sequence` must build (IK reachable, within the
firmware's limits), and only then does it atomically replace the target; a refused or failed write
raises GaitError ("not saved, <path> unchanged: ...") and leaves the target byte for byte as it was.
Lines the change does not touch keep their exact bytes (hand-aligned keyframe tables stay aligned).
"""
from __future__ import annotations

import difflib
import io
import os
from pathlib import Path

import yaml
from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.error import YAMLError

from watschel_core.config import ConfigError, Geometry, ServoCalibration
from watschel_core.files import replace_checked
from watschel_core.names import POSE_NAMES
from watschel_core.sequence import SequenceError
from watschel_ik.kinematics import UnreachableError

from .gait import GaitError, load_gait

DECIMALS = 6  # written numbers are rounded to 1 µm / 1 µrad / 1 µs, far below one servo pulse
IK_METHOD = "grid"  # the paper's pulse-grid search (eqs. 6-11): what joint_sequence() sends


def round_trip_yaml() -> YAML:
    """ruamel's round-trip mode: comments, key order, flow style and unknown keys survive a load + dump."""
    y = YAML()
    y.preserve_quotes = True
    y.width = 4096  # never wrap a line (a wrapped line would end in a space)
    y.indent(mapping=2, sequence=4, offset=2)
    y.representer.add_representer(float, _represent_float)
    return y


def _represent_float(representer, value: float):
    """Floats in plain decimal notation: YAML 1.1 readers (PyYAML, load_gait) take '1e-05' for a string."""
    text = repr(float(value))
    if "e" in text or "E" in text:
        text = f"{value:.{DECIMALS + 3}f}".rstrip("0")
        text += "0" if text.endswith(".") else ""
    return representer.represent_scalar("tag:yaml.org,2002:float", text)


def number_value(x: float) -> float:
    """A float as it is written: rounded to DECIMALS, -0.0 as 0.0."""
    v = round(float(x), DECIMALS)
    return 0.0 if v == 0 else v


def read_document(path: str | os.PathLike) -> tuple[str, CommentedMap]:
    """(text, round-trip document) of a gait file; GaitError if it cannot be read or is not a mapping."""
    path = Path(path)
    try:
        text = path.read_text()
        doc = round_trip_yaml().load(text)
    except (OSError, YAMLError) as e:
        raise GaitError(f"{path}: cannot read: {e}") from None
    if not isinstance(doc, CommentedMap):
        raise GaitError(f"{path}: a gait file must be a YAML mapping")
    return text, doc


def dump(doc) -> str:
    out = io.StringIO()
    round_trip_yaml().dump(doc, out)
    return out.getvalue()


def keep_untouched_lines(base_text: str, new_text: str) -> str:
    """`new_text` with every line that did not change against `base_text` taken byte for byte from it.

    ruamel normalises spacing inside flow mappings; dumping `base_text` once shows what it would
    rewrite, a line diff against that finds the lines the edit changed. The result must parse to the
    same data as `new_text`, else `new_text` is returned as it is.
    """
    base = base_text.splitlines(keepends=True)
    try:
        norm = dump(round_trip_yaml().load(base_text)).splitlines(keepends=True)
    except YAMLError:
        return new_text
    if len(norm) != len(base):
        return new_text
    new = new_text.splitlines(keepends=True)
    out = []
    for tag, i1, i2, j1, j2 in difflib.SequenceMatcher(None, norm, new, autojunk=False).get_opcodes():
        if tag != "equal":
            out += new[j1:j2]
            continue
        out += [b if b.split() == n.split() else n for b, n in zip(base[i1:i2], new[j1:j2])]
    merged = "".join(out)
    try:
        same = yaml.safe_load(merged) == yaml.safe_load(new_text)
    except yaml.YAMLError:
        same = False
    return merged if same else new_text


def check_gait_file(path: Path, geometry: Geometry | None = None, method: str = IK_METHOD,
                    servos: ServoCalibration | None = None) -> None:
    """load_gait(path) and every profile's joint_sequence(); GaitError/SequenceError/... if any fails."""
    gait = load_gait(path)
    for p in gait.profiles:
        gait.joint_sequence(p, geometry=geometry, method=method, servos=servos)


def save_document(path: str | os.PathLike, doc, base_text: str | None = None, *, geometry: Geometry | None = None,
                  method: str = IK_METHOD, servos: ServoCalibration | None = None) -> str:
    """Write `doc` to `path`, validated before it replaces anything; returns the text written.

    base_text: the text `doc` was loaded from; its untouched lines keep their bytes (keep_untouched_lines).
    """
    target = Path(path)
    if target.suffix not in (".yaml", ".yml"):
        raise GaitError(f"not saved: {target}: a gait file must end in .yaml or .yml")
    if not target.parent.is_dir():
        raise GaitError(f"not saved: {target.parent} is not a directory")
    text = dump(doc)
    if base_text is not None:
        text = keep_untouched_lines(base_text, text)
    replace_checked(target, text, lambda tmp: check_gait_file(tmp, geometry, method, servos), GaitError,
                    (GaitError, SequenceError, UnreachableError, ConfigError))
    return text


def flow(value):
    """Nested dicts and lists as YAML flow collections ({a: 1}, [x, y]); numbers as written (number_value)."""
    if isinstance(value, dict):
        m = CommentedMap((str(k), flow(v)) for k, v in value.items())
        m.fa.set_flow_style()
        return m
    if isinstance(value, (list, tuple)):
        s = CommentedSeq(flow(v) for v in value)
        s.fa.set_flow_style()
        return s
    if isinstance(value, float):
        return number_value(value)
    return value


def block(value: dict) -> CommentedMap:
    """A mapping in block style whose nested dicts and lists are flow collections."""
    return CommentedMap((str(k), flow(v)) for k, v in value.items())


def _set_durations(entry: CommentedMap, durations: dict) -> None:
    """Write `durations` into entry['durations'] in place: keys kept in their order, comments kept."""
    target = entry.get("durations")
    if not isinstance(target, CommentedMap):
        target = CommentedMap()
        entry["durations"] = target
    for k in [k for k in target if k not in durations]:
        del target[k]
    for k, v in durations.items():
        if target.get(k) != number_value(v):
            target[str(k)] = number_value(v)


def set_profile(path: str | os.PathLike, profile: str, durations: dict, note: str | None = None,
                tuning: dict | None = None, **check) -> Path:
    """Set (or add) timing profile `profile` of the gait file at `path`: its durations, optionally its note
    and its `tuning` record (replaced whole). Everything else in the file stays as it was."""
    path = Path(path)
    text, doc = read_document(path)
    profiles = doc.get("profiles")
    if not isinstance(profiles, CommentedMap):
        raise GaitError(f"{path}: no 'profiles' mapping to write profile '{profile}' into")
    entry = profiles.get(profile)
    if not isinstance(entry, CommentedMap):
        entry = CommentedMap()
        profiles[str(profile)] = entry
    if note is not None:
        entry["note"] = str(note)
    _set_durations(entry, durations)
    if tuning is not None:
        entry["tuning"] = block(tuning)
    save_document(path, doc, text, **check)
    return path


def write_gait(path: str | os.PathLike, name: str, keyframes: dict, sequence: dict, profiles: dict,
               header: str | None = None, **check) -> Path:
    """Write a new gait file (replacing one that exists).

    keyframes: {name: [hip_z, alpha, stepp_diff_1, stepp_diff_2]}; sequence: {start, cycle, end, cycles};
    profiles: {name: {"note": str, "durations": {keyframe: s}, "tuning": {...}}} (note and tuning optional);
    header: comment lines at the top of the file (without '# ').
    """
    doc = CommentedMap()
    doc["name"] = str(name)
    doc["keyframes"] = CommentedMap((str(k), flow(dict(zip(POSE_NAMES, (float(x) for x in v)))))
                                    for k, v in keyframes.items())
    doc["sequence"] = block({k: sequence[k] for k in ("start", "cycle", "end", "cycles")})
    doc["profiles"] = CommentedMap()
    for p, prof in profiles.items():
        entry = doc["profiles"][str(p)] = CommentedMap()
        if prof.get("note") is not None:
            entry["note"] = str(prof["note"])
        entry["durations"] = block(prof["durations"])
        if prof.get("tuning") is not None:
            entry["tuning"] = block(prof["tuning"])
    for key in ("sequence", "profiles"):
        doc.yaml_set_comment_before_after_key(key, before="\n")
    if header:
        doc.yaml_set_start_comment(header)
    path = Path(path)
    save_document(path, doc, **check)
    return path
