"""The firmware-in-the-loop robustness set (issue 14): open loop against the gyro-adaptive clock.

    from watschel_sim.fil_robustness import CASES, run_set
    rows = run_set(CASES)          # each case twice: PLAY without and with PLAY_ADAPT
    write_set(rows, "out/fil_robustness")   # table.md, rows.json, robustness.png

Every episode is the real firmware (its ELF on the emulated ATmega328P, `targets="firmware"`) with the
emulated MPU-6050 fed from the twin (docs/adapt.md), hand-over "edge" (causal: the chip at the
physics' time, so the IMU is read when it is sampled), the paper gait's `sim` profile for
EPISODE_S of physics. The perturbations:

- servo speed and foot friction: factors on the twin (walk.Perturbation);
- a lateral push: a force along +y on the hip bar (`base_link`) for PUSH_S from PUSH_AT_S of the
  episode; its impulse (N s) is the case's figure;
- a slope: gravity tilted by the angle about y (positive: uphill in the walking direction +x);
  the robot stands and the firmware calibrates its IMU on it;
- a constant sideways pull on the hip bar (N along +y), like the servo cables of the paper's Fig. 11.

Deterministic: fixed timestep, the IMU model's seeded noise, the chip cycle-exact.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from watschel_core.numbers import number

from .walk import EPISODE_S, Perturbation, perturbed_twin, walk

PUSH_AT_S = 2.0      # s into the episode
PUSH_S = 0.05        # s the push lasts
HIP_BODY = "base_link"


@dataclass(frozen=True)
class Case:
    name: str
    perturbation: Perturbation = field(default_factory=Perturbation)
    push_ns: float = 0.0      # N s along +y, over PUSH_S from PUSH_AT_S
    slope_deg: float = 0.0    # about y: + uphill along +x
    pull_n: float = 0.0       # N along +y on the hip bar, the whole episode

    def __post_init__(self):
        number(self.push_ns, f"case '{self.name}' push_ns")
        number(self.slope_deg, f"case '{self.name}' slope_deg", low=-10, high=10)
        number(self.pull_n, f"case '{self.name}' pull_n")


# The magnitudes: each kind at a size both clocks survive and at one where the open loop falls on at
# least one side (scanned first: docs/adapt.md, "Does it help").
CASES = (
    Case("nominal"),
    Case("servo speed -30 %", Perturbation(servo_speed=0.7)),
    Case("servo speed +30 %", Perturbation(servo_speed=1.3)),
    Case("friction -30 %", Perturbation(friction=0.7)),
    Case("friction +30 %", Perturbation(friction=1.3)),
    Case("push +0.05 N s", push_ns=0.05),
    Case("push -0.05 N s", push_ns=-0.05),
    Case("push +0.15 N s", push_ns=0.15),
    Case("push -0.15 N s", push_ns=-0.15),
    Case("slope +2 deg", slope_deg=2.0),
    Case("slope -2 deg", slope_deg=-2.0),
    Case("pull +0.3 N", pull_n=0.3),
    Case("pull -0.3 N", pull_n=-0.3),
    Case("pull +0.62 N", pull_n=0.62),
    Case("pull -0.62 N", pull_n=-0.62),
)


def case_twin(case: Case, adapt: bool):
    """The twin of a case: the firmware in the loop (hand-over edge), the perturbation applied, PLAYs
    with the adaptive clock or without."""
    twin = perturbed_twin(None, case.perturbation, targets="firmware")
    twin.firmware.handover = "edge"   # both clocks alike (walk sets it for the adaptive one anyway)
    twin.gyro_adapt = adapt
    m = twin.model
    if case.slope_deg:
        a = math.radians(case.slope_deg)
        g = float(np.linalg.norm(m.opt.gravity))
        m.opt.gravity[:] = (-g * math.sin(a), 0.0, -g * math.cos(a))
    body = m.body(HIP_BODY).id
    if case.push_ns or case.pull_n:
        push_n = case.push_ns / PUSH_S

        def force(lock):
            t = twin.time - twin._seq_t0 if twin._seq is not None else -1.0
            f = case.pull_n + (push_n if PUSH_AT_S <= t < PUSH_AT_S + PUSH_S else 0.0)
            twin.data.xfrc_applied[body, 1] = f

        twin.firmware.hooks.append(force)
    return twin   # (walk resets it: it stands, and the firmware calibrates its IMU, under the case's gravity)


def run_case(case: Case, adapt: bool, duration: float = EPISODE_S, gait: str = "paper", profile: str = "sim") -> dict:
    """One episode of a case; the adaptive one's clock correction from STATUS (walk's metrics)."""
    r = walk(gait, profile, duration=duration, compare=False, twin=case_twin(case, adapt), gyro_adapt=adapt)
    run = r.run
    return {"case": case.name, "adaptive": adapt, "fell": bool(run.fell), "fall_time_s": run.fall_time,
            "distance_m": float(r.metrics["distance_m"]), "max_tilt_rad": float(run.tilt.max()),
            "correction_ms": int(r.metrics.get("clock_correction_ms", 0)),
            "push_ns": case.push_ns, "slope_deg": case.slope_deg, "pull_n": case.pull_n,
            "perturbation": case.perturbation.label}


def run_set(cases=CASES, duration: float = EPISODE_S, progress: bool = True) -> list[dict]:
    from tqdm import tqdm

    jobs = [(c, a) for c in cases for a in (False, True)]
    rows = []
    with tqdm(total=len(jobs), desc="fil-robustness", unit="episode", disable=not progress,
              dynamic_ncols=True) as bar:
        for c, a in jobs:
            rows.append(run_case(c, a, duration))
            bar.update(1)
    return rows


def totals(rows: list[dict]) -> dict:
    out = {}
    for a, key in ((False, "open_loop"), (True, "adaptive")):
        rs = [r for r in rows if r["adaptive"] == a]
        out[key] = {"falls": sum(r["fell"] for r in rs), "distance_m": float(sum(r["distance_m"] for r in rs)),
                    "episodes": len(rs)}
    return out


def table(rows: list[dict]) -> str:
    """Markdown: one line per case, open loop | adaptive."""
    by = {}
    for r in rows:
        by.setdefault(r["case"], {})[r["adaptive"]] = r
    lines = ["| case | open loop: fell | distance mm | adaptive: fell | distance mm | clock correction ms |",
             "| --- | --- | --- | --- | --- | --- |"]

    def fell(r):
        return f"yes ({r['fall_time_s']:.2f} s)" if r["fell"] else "no"

    for name, pair in by.items():
        o, a = pair.get(False), pair.get(True)
        if o is None or a is None:
            continue
        lines.append(f"| {name} | {fell(o)} | {o['distance_m'] * 1000:.2f} | {fell(a)} | {a['distance_m'] * 1000:.2f} "
                     f"| {a['correction_ms']} |")
    t = totals(rows)
    lines.append(f"| **all** | {t['open_loop']['falls']} falls | {t['open_loop']['distance_m'] * 1000:.2f} "
                 f"| {t['adaptive']['falls']} falls | {t['adaptive']['distance_m'] * 1000:.2f} | |")
    return "\n".join(lines)


def plot(rows: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r["case"] for r in rows))
    get = {(r["case"], r["adaptive"]): r for r in rows}
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(10, 4.5))
    for off, a, label, color in ((-0.2, False, "open loop", "tab:gray"), (0.2, True, "adaptive", "tab:blue")):
        d = [get[(n, a)]["distance_m"] * 1000 for n in names]
        ax.bar(x + off, d, 0.4, label=label, color=color)
        for xi, n in zip(x, names):
            if get[(n, a)]["fell"]:
                ax.text(xi + off, max(get[(n, a)]["distance_m"] * 1000, 0) + 1, "fell", ha="center", va="bottom",
                        fontsize=8, color="tab:red", rotation=90)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_ylabel(f"distance in {EPISODE_S:g} s (mm)")
    ax.set_title("firmware in the loop: open loop vs gyro-adaptive clock (paper gait, sim profile)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_set(rows: list[dict], out) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"table": out / "table.md", "rows": out / "rows.json", "plot": out / "robustness.png"}
    files["table"].write_text(table(rows) + "\n")
    files["rows"].write_text(json.dumps({"rows": rows, "totals": totals(rows), "push_at_s": PUSH_AT_S,
                                         "push_s": PUSH_S, "cases": [asdict(c) for c in CASES]}, indent=2))
    plot(rows, files["plot"])
    return files
