#!/usr/bin/env python3
"""Regenerate urdf/watschel.urdf, urdf/meshes/*.stl and the MJCF (watschel.xml, scene.xml, feet/).

One geometry source: config/watschel.yaml, config/feet.yaml, config/twin.yaml and urdf/parts.yaml.
Usage: .venv/bin/python urdf/generate.py [--out DIR]   (default: this folder)
"""
import argparse
import sys
from pathlib import Path

from watschel_sim.description import generate
from watschel_sim.mjcf import write_mjcf


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent), help="output folder")
    ap.add_argument("--no-mjcf", action="store_true", help="write only the URDF and meshes")
    args = ap.parse_args(argv)
    files = generate(args.out)
    if not args.no_mjcf:
        files += write_mjcf(args.out)
    for f in files:
        print(f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
