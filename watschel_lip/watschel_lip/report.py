"""The LIP plan as the paper's footstep table and as JSON (used by `watschel-lip` and `make demo`)."""
from __future__ import annotations

from .config import load_config
from .lip import LipPlan


def _row(label, values, width=9):
    return f"{label:<11}" + "".join(" " * width if v is None else f"{v:{width}.3f}" for v in values)


def format_table(plan: LipPlan, header: str = "", reported=None) -> str:
    """The footstep table: columns n = 0..N; s, s* for n >= 1 and p, p* for n >= 0.
    reported: optional (s_x*, s_y*) of a publication, printed below ours."""
    n_steps = plan.n_steps
    ms = plan.modified_steps()
    lines = []
    if header:
        lines.append(header)
    lines.append(f"T_sup = {plan.t_sup:.6g} s, z_c = {plan.z_c:g}, T_c = {plan.t_c:.4f} s, "
                 f"g = {plan.g:g}, a = {plan.a:g}, b = {plan.b:g}, last step: "
                 + ("stop (s^(N+1) = 0)" if plan.stop_at_end else "walk on (s^(N+1) = s^(N))"))
    lines.append(f"{'n':<11}" + "".join(f"{n:9d}" for n in range(n_steps + 1)))
    lines.append(_row("s_x", [None] + list(plan.steps[:, 0])))
    lines.append(_row("s_y", [None] + list(plan.steps[:, 1])))
    lines.append(_row("s_x*", [None] + list(ms[:, 0])))
    lines.append(_row("s_y*", [None] + list(ms[:, 1])))
    if reported is not None and len(reported[0]):
        lines.append(_row("paper s_x*", [None] + list(reported[0])))
    if reported is not None and len(reported[1]):
        lines.append(_row("paper s_y*", [None] + list(reported[1])))
    lines.append(_row("p_x", plan.reference[:, 0]))
    lines.append(_row("p_y", plan.reference[:, 1]))
    lines.append(_row("p*_x", plan.modified[:, 0]))
    lines.append(_row("p*_y", plan.modified[:, 1]))
    lines.append("s: target steps; s*: modified steps p*^(n) - p*^(n-1), y signed like s_y; "
                 "p, p*: target and modified placements (y left, REP 103)")
    if reported is not None and (len(reported[0]) or len(reported[1])):
        lines.append("paper: the modified steps the publication reports (docs/lip.md compares them)")
    return "\n".join(lines)


def footstep_table(config_path=None) -> str:
    """The paper-form footstep table of a LIP parameter file (None: config/lip_paper.yaml;
    used by `make demo`)."""
    cfg = load_config(config_path)
    return format_table(cfg.plan(), header=f"3D-LIP footsteps of {cfg.source}",
                        reported=(cfg.reported_step_x, cfg.reported_step_y))


def plan_json(plan: LipPlan, reported=((), ())) -> dict:
    return {
        "reported_modified_steps": {"x": list(reported[0]), "y": list(reported[1])},
        "t_sup": plan.t_sup, "z_c": plan.z_c, "g": plan.g, "a": plan.a, "b": plan.b,
        "t_c": plan.t_c, "stop_at_end": plan.stop_at_end,
        "steps": plan.steps.tolist(),
        "modified_steps": plan.modified_steps().tolist(),
        "reference": plan.reference.tolist(),
        "modified": plan.modified.tolist(),
        "target": plan.target.tolist(),
        "target_velocity": plan.target_velocity.tolist(),
        "switch_times": plan.switch_times.tolist(),
        "com": plan.com.tolist(),
        "com_velocity": plan.com_velocity.tolist(),
    }
