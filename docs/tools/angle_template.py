"""Write the printable angle template docs/img/angle_template.svg and .pdf (A4, 1:1 scale).

One protractor per servo of config/servos.yaml (joint name and δ symbol from config/watschel.yaml):
the servo axle (a cross), the link at the zero pose (0°: hanging straight down from the axle, as long
as the link of config/watschel.yaml, 5 cm), the marks at -45°, 0° and +45° from the vertical, and the
joint's own range shaded. A 50 mm bar checks the print scale. Used to set each servo horn at the zero
pose and to check the end of its travel (docs/robot.md, "Assembly").

    python docs/tools/angle_template.py [--out docs/img]

Reproducible: the same matplotlib gives the same bytes (no dates, fixed SVG ids); tests/test_angle_template.py
writes it again and compares, and reads the SVG's marks and scale bar back.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Wedge  # noqa: E402

from watschel_core.config import ConfigError, config_dir, load_geometry, load_servos  # noqa: E402

PAGE_MM = (210.0, 297.0)   # A4 portrait
MARKS_DEG = (-45.0, 0.0, 45.0)
MARK_MM = 56.0             # length of the mark lines from the axle
SCALE_BAR_MM = 50.0
MM_PER_INCH = 25.4
# Protractor axles (mm from the page's lower left corner), JOINT_NAMES order: right leg on the left column.
AXLES = ((52.0, 262.0), (158.0, 262.0), (52.0, 150.0), (158.0, 150.0))


def symbols() -> dict:
    """joint name -> its paper symbol (config/watschel.yaml joints.<name>.symbol, 'delta11' -> 'δ11')."""
    import yaml
    joints = yaml.safe_load((config_dir() / "watschel.yaml").read_text())["joints"]
    return {n: str(j["symbol"]).replace("delta", "δ") for n, j in joints.items()}


def ray(axle, deg: float, length: float):
    """End of a line from the axle at `deg` from the downward vertical; + to the right of the page."""
    a = math.radians(deg)
    return axle[0] + length * math.sin(a), axle[1] - length * math.cos(a)


def draw(out: Path) -> list[Path]:
    geometry, servos = load_geometry(), load_servos()
    links = (geometry.l11, geometry.l12, geometry.l21, geometry.l22)
    sym = symbols()
    plt.rcParams.update({"svg.hashsalt": "watschel-angle-template", "svg.fonttype": "none",
                         "font.family": "DejaVu Sans", "font.size": 8})
    fig = plt.figure(figsize=(PAGE_MM[0] / MM_PER_INCH, PAGE_MM[1] / MM_PER_INCH))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, PAGE_MM[0])
    ax.set_ylim(0, PAGE_MM[1])
    ax.set_aspect("equal")
    ax.axis("off")
    ax.text(PAGE_MM[0] / 2, 287, "Watschel servo angle template (1:1, A4)", ha="center", fontsize=12,
            weight="bold")
    ax.text(PAGE_MM[0] / 2, 281, "Lay each leg on its protractor, servo axle on the cross, the side a positive δ "
            "moves the foot to (README, Conventions) on the + side.", ha="center", fontsize=7)
    for k, (name, axle) in enumerate(zip(servos.joint_names, AXLES)):
        lo, hi = math.degrees(geometry.lower[k]), math.degrees(geometry.upper[k])
        link_mm = 1000 * links[k]
        wedge = Wedge(axle, MARK_MM, -90 + lo, -90 + hi, color="0.88", lw=0)
        wedge.set_gid(f"range_{name}")
        ax.add_patch(wedge)
        for deg in MARKS_DEG:
            x, y = ray(axle, deg, MARK_MM)
            (line,) = ax.plot([axle[0], x], [axle[1], y], color="k", lw=0.8 if deg else 1.2,
                              ls="-" if deg else "--")
            line.set_gid(f"mark_{name}_{deg:+.0f}")
            tx, ty = ray(axle, deg, MARK_MM + 4.5)
            ax.text(tx, ty, f"{deg:+.0f}°" if deg else "0°", ha="center", va="center", fontsize=9)
        x, y = ray(axle, 0.0, link_mm)
        (link,) = ax.plot([axle[0], x], [axle[1], y], color="tab:blue", lw=3, solid_capstyle="butt")
        link.set_gid(f"link_{name}")
        ax.plot([x], [y], "o", color="tab:blue", ms=5)
        ax.text(x + 3, y + 8, f"link {link_mm:.0f} mm\n(next axle or foot)", fontsize=6, color="tab:blue")
        for dx, dy in ((6, 0), (0, 6)):
            ax.plot([axle[0] - dx, axle[0] + dx], [axle[1] - dy, axle[1] + dy], color="tab:red", lw=0.6)
        ax.text(axle[0], axle[1] + 11, f"{name} ({sym.get(name, '')})", ha="center", fontsize=9, weight="bold")
        ax.text(axle[0], axle[1] + 6.5, f"moves in [{lo:+.0f}°, {hi:+.0f}°] (shaded); zero pose: 0°", ha="center",
                fontsize=6.5)
    x0, y0 = (PAGE_MM[0] - SCALE_BAR_MM) / 2, 40.0
    (bar,) = ax.plot([x0, x0 + SCALE_BAR_MM], [y0, y0], color="k", lw=1.5, solid_capstyle="butt")
    bar.set_gid("scale_bar")
    for i in range(6):
        ax.plot([x0 + 10 * i] * 2, [y0, y0 + (3 if i % 5 else 5)], color="k", lw=0.6)
    ax.text(PAGE_MM[0] / 2, y0 - 6, f"scale check: this bar is {SCALE_BAR_MM:.0f} mm; if not, print again at "
            "100 % (actual size, no fit to page)", ha="center", fontsize=8)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "angle_template.svg", out / "angle_template.pdf"]
    fig.savefig(paths[0], metadata={"Date": None})
    fig.savefig(paths[1], metadata={"CreationDate": None, "ModDate": None})
    plt.close(fig)
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "img")
    args = ap.parse_args(argv)
    try:
        for p in draw(args.out):
            print(p)
    except (ConfigError, OSError) as e:
        print(f"angle_template: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
