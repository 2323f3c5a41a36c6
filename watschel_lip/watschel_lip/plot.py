"""The paper's Fig. 6: target footprints, modified footprints and the gCoM path of a plan."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .lip import LipPlan


def reported_placements(plan: LipPlan, step_x, step_y) -> np.ndarray:
    """Absolute placements (N+1, 2) rebuilt from reported modified steps s*, starting at
    p*^(0), with the y sign convention of eq. L3."""
    sx, sy = np.asarray(step_x, float), np.asarray(step_y, float)
    sign = -((-1.0) ** np.arange(1, len(sx) + 1))
    return plan.modified[0] + np.vstack([[0.0, 0.0],
                                         np.cumsum(np.column_stack([sx, sign * sy]), axis=0)])


def fig6(plan: LipPlan, path, title: str | None = None, dt: float | None = None,
         reported=None) -> Path:
    """Write the figure to ``path`` (PNG, SVG, PDF by suffix); returns the path.
    reported: optional (s_x*, s_y*) of a publication, drawn as crosses for comparison."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    path = Path(path)
    s = plan.sample(dt or plan.t_sup / 200.0)
    sizes = [np.abs(c[c != 0]).mean() for c in plan.steps.T if np.any(c != 0)]
    foot_l = 0.6 * min(sizes) if sizes else 0.1 * plan.z_c  # drawing size of a footprint
    foot_w = 0.5 * foot_l

    fig, ax = plt.subplots(figsize=(10.0, 4.8), dpi=120)
    for n, (ref, mod) in enumerate(zip(plan.reference, plan.modified)):
        ax.add_patch(Rectangle((ref[0] - foot_l / 2, ref[1] - foot_w / 2), foot_l, foot_w,
                               fill=False, ec="0.45", ls="--", lw=1.2,
                               label="target footprints p" if n == 0 else None))
        ax.add_patch(Rectangle((mod[0] - foot_l / 2, mod[1] - foot_w / 2), foot_l, foot_w,
                               fc="tab:red", ec="tab:red", alpha=0.35,
                               label="modified footprints p*" if n == 0 else None))
        ax.annotate(str(n), (mod[0], mod[1] + 0.75 * foot_w), ha="center", va="bottom",
                    fontsize=8, color="tab:red")
    if reported is not None and len(reported[0]) and len(reported[1]):
        rp = reported_placements(plan, *reported)
        ax.plot(rp[:, 0], rp[:, 1], "x", color="black", ms=7, mew=1.5,
                label="paper's modified placements (from its s*)")
    ax.plot(s.x, s.y, color="tab:green", lw=2.0, label="gCoM (3D-LIP)")
    ax.plot(plan.com[:, 0], plan.com[:, 1], "o", ms=3.5, color="darkgreen",
            label="support switches")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    ax.set_title(title or (f"3D-LIP walking pattern, T_sup = {plan.t_sup:.4g} s, "
                           f"z_c = {plan.z_c:g}, a = {plan.a:g}, b = {plan.b:g}"))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
