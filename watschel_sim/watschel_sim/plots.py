"""The paper's evaluation figures from a WalkResult (matplotlib, headless Agg backend).

Fig. 14: the twin's gCoM in the x-y plane (blue) over the LIP's gCoM (red: config/lip_paper.yaml
mapped to Watschel, evaluate.lip_reference) and its modified footsteps p*; Fig. 15: y(t) of both;
Fig. 16: the CoM height z(t) of the twin and the LIP's z_c. Beyond the paper,
fig_reach_clearance: the keyframe reach per commanded segment and each sole's clearance over time;
fig_distance_vs_speed (sweep-speed), fig_sweep_heatmap (sweep: a metric over two grid axes) and fig_throw
(throw: the lean-throw map, clearance against the throw's segment time per servo speed).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

TWIN_COLOR, LIP_COLOR = "tab:blue", "tab:red"
FOOT_COLORS = {"right": "tab:orange", "left": "tab:green"}


def _bars():
    """(reach, clearance m): the constraints of config/robustness.yaml (issue 11: 80 % of every move, 2 mm of lift)."""
    from .episodes import load_robustness

    c = load_robustness().constraints
    return c.reach_min, c.clearance_min_m


def _plt():
    import matplotlib  # optional heavy dependency: only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _title(result, what):
    m = result.metrics
    return (f"{what}\n{m['gait']}/{m['profile'] or '-'}, foot {result.foot}: "
            f"{m['distance_m'] * 100:.2f} cm in {m['duration_s']:.1f} s")


def _finish(fig, ax, result, what, path, xlabel, ylabel, legend_y, ncol):
    """Labels, grid, legend below the axes, title, save, close: the same for every figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, legend_y), fontsize=8, ncol=ncol)
    ax.set_title(_title(result, what), fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    _plt().close(fig)
    return str(path)


def fig14(result, path):
    plt = _plt()
    run, ref = result.run, result.reference
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    if ref is not None:
        lipxyz = ref.at(run.time)
        ax.plot(lipxyz[:, 0] * 100, lipxyz[:, 1] * 100, color=LIP_COLOR, lw=1.6, label="3D-LIP gCoM (lip_paper.yaml, mapped)")
        fs = ref.footsteps()
        t_ph = ref.t_offset + np.arange(len(fs)) * ref.t_sup
        keep = t_ph <= min(run.duration, ref.t_end)
        ax.scatter(fs[keep, 0] * 100, fs[keep, 1] * 100, marker="s", s=36, facecolor="none",
                   edgecolor=LIP_COLOR, label="LIP footsteps p*")
    ax.plot(run.gcom[:, 0] * 100, run.gcom[:, 1] * 100, color=TWIN_COLOR, lw=0.9, label="twin gCoM")
    ax.plot(run.gcom[0, 0] * 100, run.gcom[0, 1] * 100, "o", color=TWIN_COLOR, ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    return _finish(fig, ax, result, "Fig. 14: ground projection of the CoM, twin vs 3D-LIP", path,
                   "x (cm, forward)", "y (cm, left)", -0.14, 3)


def fig15(result, path):
    plt = _plt()
    run, ref = result.run, result.reference
    fig, ax = plt.subplots(figsize=(8, 3.5), dpi=110)
    if ref is not None:
        ax.plot(run.time, ref.at(run.time)[:, 1] * 100, color=LIP_COLOR, lw=1.4, label="3D-LIP (independent plan)")
        ax.axvspan(*ref.window, color="0.9", zorder=0, label="compared window")
        ax.axvline(ref.t_offset, color="0.4", ls=":", lw=0.9, label="first lean commanded")
    ax.plot(run.time, run.gcom[:, 1] * 100, color=TWIN_COLOR, lw=0.9, label="twin")
    c = result.comparison
    extra = (f"; amplitude {c['y_amplitude_twin_m'] * 1000:.1f} vs {c['y_amplitude_lip_m'] * 1000:.1f} mm, "
             f"period {c['y_period_twin_s']:.3f} vs {c['y_period_lip_s']:.3f} s, lag {c['y_lag_s'] * 1000:.0f} ms") if c else ""
    return _finish(fig, ax, result, "Fig. 15: gCoM along y" + extra, path, "t (s)", "gCoM y (cm, left)", -0.2, 4)


def fig16(result, path):
    plt = _plt()
    run, ref = result.run, result.reference
    fig, ax = plt.subplots(figsize=(8, 3.5), dpi=110)
    if ref is not None:
        ax.axhline(ref.z_c * 100, color=LIP_COLOR, lw=1.4, label=f"3D-LIP z_c = {ref.z_c * 100:.2f} cm")
    ax.plot(run.time, run.com_z * 100, color=TWIN_COLOR, lw=0.9, label="twin CoM z")
    lo, hi = float(run.com_z.min()), float(run.com_z.max())
    if ref is not None:
        lo, hi = min(lo, ref.z_c), max(hi, ref.z_c)
    pad = max(0.25 * (hi - lo), 0.002)
    ax.set_ylim((lo - pad) * 100, (hi + pad) * 100)
    c = result.comparison
    extra = f"; variation {c['z_variation_twin_m'] * 1000:.1f} mm peak-to-peak" if c else ""
    return _finish(fig, ax, result, "Fig. 16: height of the CoM" + extra, path, "t (s)", "CoM z (cm)", -0.2, 2)


def fig_reach_clearance(result, path):
    """Top: keyframe reach per commanded segment (at its end time); bottom: both soles' clearance over time."""
    plt = _plt()
    run, m = result.run, result.metrics
    reach_bar, clear_bar = _bars()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), dpi=110, sharex=True)
    seg = m["keyframe_reach"]["segments"]
    ax1.plot([x["t_end_s"] for x in seg], [x["reach"] * 100 for x in seg], "o-", color=TWIN_COLOR, ms=3, lw=0.7,
             label="reach of the commanded joint travel")
    ax1.axhline(reach_bar * 100, color="0.4", ls="--", lw=0.8, label=f"{reach_bar:.0%}")
    ax1.set_ylabel("keyframe reach (%)")
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=8, loc="lower right")
    lo = m["keyframe_reach"]["min"]
    ax1.set_title(_title(result, "Keyframe reach and foot clearance" + (f"; reach min {lo:.0%}" if lo is not None
                                                                          else "")), fontsize=9)
    if run.clearance is not None:
        for j, side in enumerate(FOOT_COLORS):
            ax2.plot(run.time, run.clearance[:, j] * 1000, color=FOOT_COLORS[side], lw=0.8, label=f"{side} sole")
    ax2.axhline(clear_bar * 1000, color="0.4", ls="--", lw=0.8, label=f"{clear_bar * 1000:g} mm")
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("lowest sole point above floor (mm)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8, loc="upper right", ncol=3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)


def write_figures(result, out) -> dict:
    out = Path(out)
    return {"fig_reach_clearance_png": fig_reach_clearance(result, out / "fig_reach_clearance.png"),
            "fig14_png": fig14(result, out / "fig14_gcom_xy.png"),
            "fig15_png": fig15(result, out / "fig15_gcom_y.png"),
            "fig16_png": fig16(result, out / "fig16_com_z.png")}


def fig_distance_vs_speed(rows: list[dict], path, title: str):
    """Distance of each timing profile against the servo speed (walk.sweep_episode rows); x marks a fall."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    for profile in dict.fromkeys(r["profile"] for r in rows):
        mine = sorted((r for r in rows if r["profile"] == profile), key=lambda r: r["servo_speed_deg_s"])
        v = [r["servo_speed_deg_s"] for r in mine]
        line, = ax.plot(v, [r["distance_m"] * 100 for r in mine], "o-", lw=1, ms=4, label=f"profile {profile}")
        fell = [r for r in mine if r["fell"]]
        ax.plot([r["servo_speed_deg_s"] for r in fell], [r["distance_m"] * 100 for r in fell], "x",
                color=line.get_color(), ms=10, mew=2, label=f"{profile}: fell" if fell else None)
    ax.axhline(0, color="0.5", lw=0.7)
    ax.set_xlabel("servo speed (deg/s)")
    ax.set_ylabel("distance (cm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)


def fig_robustness(rows: list[dict], path, title: str):
    """One profile on the robustness set (episodes.run_episode rows, one per twin): distance, worst reach and
    worst step clearance per twin, the constraints dashed; x marks a fall."""
    plt = _plt()
    reach_bar, clear_bar = _bars()
    labels = [r["perturbation"] for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(3, 1, figsize=(max(7.0, 0.55 * len(rows) + 2), 7.5), dpi=110, sharex=True)
    series = [("distance_m", 100, "distance (cm)", 0.0), ("reach_min", 100, "reach min (%)", reach_bar * 100),
              ("clearance_min_m", 1000, "clearance min (mm)", clear_bar * 1000)]
    for ax, (key, scale, label, bar) in zip(axes, series):
        v = np.array([np.nan if r[key] is None else r[key] * scale for r in rows])
        ax.bar(x, v, color=[("tab:red" if r["fell"] else TWIN_COLOR) for r in rows], width=0.6)
        fell = [i for i, r in enumerate(rows) if r["fell"]]
        ax.plot(fell, [0.0] * len(fell), "kx", ms=9, mew=2, label="fell" if fell else None)
        ax.axhline(bar, color="0.3", ls="--", lw=0.9, label=None if key == "distance_m" else "constraint")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
        if fell or key != "distance_m":
            ax.legend(fontsize=8, loc="best")
    axes[-1].set_xticks(x)
    axes[-1].set_xticklabels(labels, rotation=35, ha="right", fontsize=7)
    axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)


def fig_tradeoff(points: list[dict], path, title: str):
    """Every candidate of a constrained search in the reach-clearance plane (worst twin of the robustness set):
    the constraints dashed, the feasible corner top right; red x: fell on some twin."""
    plt = _plt()
    reach_bar, clear_bar = _bars()
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    pts = [p for p in points if p["reach_min"] is not None and p["clearance_min_m"] is not None]
    for fell, style in ((False, dict(marker="o", color=TWIN_COLOR, ms=4, ls="", alpha=0.6, label="no fall")),
                        (True, dict(marker="x", color="tab:red", ms=5, ls="", alpha=0.7, label="fell on a twin"))):
        mine = [p for p in pts if p["fell"] == fell]
        ax.plot([p["reach_min"] * 100 for p in mine], [max(p["clearance_min_m"], -1e-3) * 1000 for p in mine], **style)
    ax.axvline(reach_bar * 100, color="0.3", ls="--", lw=0.9)
    ax.axhline(clear_bar * 1000, color="0.3", ls="--", lw=0.9, label="constraints (feasible: top right)")
    ax.set_yscale("symlog", linthresh=0.1)
    ax.set_xlabel("keyframe reach, worst segment of the worst twin (%)")
    ax.set_ylabel("swing-foot clearance, worst step of the worst twin (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)


MAX_PANELS = 12   # heat-map panels per figure: one per value combination of the other varying axes


def _outline():
    from matplotlib import patheffects

    return patheffects.withStroke(linewidth=1.5, foreground="black")


def _tick(v) -> str:
    return v if isinstance(v, str) else f"{v:g}"


def fig_sweep_heatmap(rows: list[dict], axes: dict, x: str, y: str, metric: str, path, title: str, labels: dict):
    """Heat map of `metric` (sweep.sweep_point rows) over axes x and y (`axes`: axis -> values in grid order),
    one panel per value combination of the other varying axes (their mean beyond MAX_PANELS); x marks a point
    that fell (in a mean panel: any of its points). An empty metric (no reach measured) is left blank."""
    import itertools

    plt = _plt()
    others = [a for a, v in axes.items() if a not in (x, y) and len(v) > 1]
    combos = list(itertools.product(*(axes[a] for a in others)))
    mean = len(combos) > MAX_PANELS
    panels = [()] if mean else combos
    ncol = min(len(panels), 3)
    nrow = -(-len(panels) // ncol)
    xs, ys = axes[x], axes[y]
    size = (min(2.0 + ncol * (0.6 * len(xs) + 1.2), 20.0), min(1.2 + nrow * (0.45 * len(ys) + 1.1), 20.0))
    fig, axs = plt.subplots(nrow, ncol, figsize=size, dpi=110, squeeze=False, layout="constrained")
    vals = [r[metric] for r in rows if r[metric] is not None]
    lo, hi = (min(vals), max(vals)) if vals else (0.0, 1.0)
    scale = 100.0 if metric == "distance_m" else (1000.0 if metric.endswith("_m") else 1.0)
    im = None
    for k, combo in enumerate(panels):
        ax = axs[k // ncol][k % ncol]
        fixed = dict(zip(others, combo))
        z = np.full((len(ys), len(xs)), np.nan)
        fell = np.zeros((len(ys), len(xs)), dtype=bool)
        for i, yv in enumerate(ys):
            for j, xv in enumerate(xs):
                mine = [r for r in rows if r[x] == xv and r[y] == yv and all(r[a] == v for a, v in fixed.items())]
                got = [r[metric] for r in mine if r[metric] is not None]
                if got:
                    z[i, j] = float(np.mean(got)) * scale
                fell[i, j] = any(r["fell"] for r in mine)
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis", vmin=lo * scale, vmax=hi * scale)
        for i, j in zip(*np.nonzero(fell)):
            ax.text(j, i + 0.25, "x", ha="center", va="center", color="red", fontsize=11, fontweight="bold")
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(z[i, j]) and len(xs) * len(ys) <= 64:
                    ax.text(j, i, f"{z[i, j]:.3g}", ha="center", va="center", color="white", fontsize=7,
                            path_effects=[_outline()])
        ax.set_xticks(range(len(xs)), [_tick(v) for v in xs], fontsize=7, rotation=30 if len(xs) > 6 else 0)
        ax.set_yticks(range(len(ys)), [_tick(v) for v in ys], fontsize=7)
        ax.set_xlabel(labels.get(x, x), fontsize=8)
        ax.set_ylabel(labels.get(y, y), fontsize=8)
        ax.set_title(f"mean over {', '.join(others)}" if mean else
                     (", ".join(f"{a} {_tick(v)}" for a, v in fixed.items()) or " "), fontsize=8)
    for k in range(len(panels), nrow * ncol):
        axs[k // ncol][k % ncol].axis("off")
    unit = {100.0: " (cm)", 1000.0: " (mm)"}.get(scale, "")
    fig.colorbar(im, ax=axs, shrink=0.8, label=f"{metric.removesuffix('_m')}{unit}")
    fig.suptitle(f"{title}\n{metric}, x = fell", fontsize=9)
    fig.savefig(path)
    plt.close(fig)
    return str(path)


VARIANT_STYLES = {"pure": "-", "drag": "--", "from_stand": ":"}


def fig_throw(rows: list[dict], path, title: str):
    """The lean-throw map (throw.throw_map rows): per servo speed a panel of the left foot's clearance against the
    throw's segment time, one line per alpha (and line style per variant); a filled marker where the throw
    reaches reach_min, an open one where not, x where the twin fell; the clearance constraint dashed."""
    plt = _plt()
    reach_bar, clear_bar = _bars()
    done = [r for r in rows if not r["skipped"]]
    speeds = list(dict.fromkeys(r["servo_speed_deg_s"] for r in rows))
    alphas = sorted({r["alpha_rad"] for r in rows})
    colors = {a: plt.get_cmap("viridis")(i / max(len(alphas) - 1, 1)) for i, a in enumerate(alphas)}
    ncol = min(len(speeds), 3)
    nrow = -(-len(speeds) // ncol)
    fig, axs = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.6 * nrow + 0.8), dpi=110, squeeze=False,
                            layout="constrained")
    for k, s in enumerate(speeds):
        ax = axs[k // ncol][k % ncol]
        for a in alphas:
            for v in dict.fromkeys(r["variant"] for r in done):
                mine = sorted((r for r in done if r["servo_speed_deg_s"] == s and r["alpha_rad"] == a
                               and r["variant"] == v and r["clearance_m"] is not None), key=lambda r: r["segment_s"])
                if not mine:
                    continue
                c = colors[a]
                x = [r["segment_s"] * 1000 for r in mine]
                y = [r["clearance_m"] * 1000 for r in mine]
                ax.plot(x, y, VARIANT_STYLES.get(v, "-"), color=c, lw=1,
                        label=f"alpha {a:g}" + ("" if v == "pure" else f" {v}"))
                for r, xi, yi in zip(mine, x, y):
                    if r["fell"]:
                        ax.plot(xi, yi, "x", color=c, ms=8, mew=2)
                    else:
                        reached = r["reach"] is not None and r["reach"] >= reach_bar
                        ax.plot(xi, yi, "o", ms=5, color=c, mfc=c if reached else "none")
        ax.axhline(clear_bar * 1000, color="0.3", ls="--", lw=0.9)
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xlabel("throw segment (ms)")
        ax.set_ylabel("left foot clearance, max (mm)")
        ax.set_title(f"{s:g} deg/s", fontsize=9)
        ax.grid(alpha=0.3)
    for k in range(len(speeds), nrow * ncol):
        axs[k // ncol][k % ncol].axis("off")
    lines = {}
    for ax in axs.flat:
        for h, label in zip(*ax.get_legend_handles_labels()):
            lines.setdefault(label, h)
    if lines:
        fig.legend(lines.values(), lines.keys(), loc="outside lower center", fontsize=7, ncol=min(len(lines), 5))
    fig.suptitle(f"{title}\nfilled: reach >= {reach_bar:g}, open: less, x: fell; dashed: "
                 f"{clear_bar * 1000:g} mm", fontsize=9)
    fig.savefig(path)
    plt.close(fig)
    return str(path)


def fig_sensitivity(rows: list[dict], path, title: str):
    """`watschel-sim sensitivity` (sensitivity.run_changes rows): per change (one bar row each, the nominal twin
    first) the worst reach and the worst step clearance, green where every constraint is met, red where not,
    an x where the twin fell; the constraints dashed. Skipped changes are left out."""
    plt = _plt()
    reach_bar, clear_bar = _bars()
    done = [r for r in rows if not r["skipped"] and r["reach_min"] is not None and r["clearance_min_m"] is not None]
    n = len(done)
    fig, axs = plt.subplots(1, 2, figsize=(11, 1.2 + 0.22 * n), dpi=110, sharey=True, layout="constrained")
    y = list(range(n))[::-1]
    colors = ["tab:green" if r["met"] else "tab:red" for r in done]
    for ax, key, scale, bar, label in ((axs[0], "reach_min", 1.0, reach_bar, "worst segment reach"),
                                       (axs[1], "clearance_min_m", 1000.0, clear_bar * 1000, "worst step clearance (mm)")):
        vals = [r[key] * scale for r in done]
        cap = 3 * bar if key == "clearance_min_m" else None   # a hop of a few cm would hide the 2 mm that matter
        shown = [min(v, cap) if cap else v for v in vals]
        ax.barh(y, shown, color=colors, height=0.7)
        for yi, v, sv, r in zip(y, vals, shown, done):
            if r["fell"]:
                ax.plot(sv, yi, "kx", ms=7, mew=2)
            if cap and v > cap:
                ax.text(cap, yi, f" {v:.1f}", va="center", ha="left", fontsize=7)
        if cap:
            ax.set_xlim(min(0.0, min(shown)) - 0.1, cap * 1.25)
        ax.axvline(bar, color="0.3", ls="--", lw=0.9)
        ax.set_xlabel(label)
        ax.grid(axis="x", alpha=0.3)
    axs[0].set_yticks(y, [r["change"] for r in done], fontsize=7)
    axs[0].set_xlim(min(0.5, min(r["reach_min"] for r in done) - 0.05), 1.0)
    fig.suptitle(f"{title}\ngreen: every constraint met, red: not, x: fell; dashed: reach {reach_bar:g}, "
                 f"clearance {clear_bar * 1000:g} mm", fontsize=9)
    fig.savefig(path)
    plt.close(fig)
    return str(path)
