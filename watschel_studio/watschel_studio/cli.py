"""watschel-studio: open the keyframe studio (a local web page) on a gait file.

    watschel-studio [--gait FILE] [--port N] [--no-browser]

Runs until Ctrl-C or SIGTERM. Without a ROS 2 middleware (rclpy) everything but "Publish" works.
"""
from __future__ import annotations

import argparse
import os
import signal
import socket
import sys
import threading
import webbrowser

from watschel_core.cli import Parser, pipe_safe
from watschel_core.config import ConfigError
from watschel_keyframes.gait import DEFAULT_GAIT

from .app import Studio
from .editing import StudioError


def _port(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--port must be an integer, got {text!r}") from None
    if not 1 <= n <= 65535:
        raise argparse.ArgumentTypeError(f"--port must be in 1..65535, got {n}")
    return n


def _host(text: str) -> str:
    """An address this machine can listen on: resolved and bound once (port 0) before the server starts, because
    the web server binds in a thread of its own and a bad address there left the program waiting forever."""
    try:
        infos = socket.getaddrinfo(text, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError, ValueError) as e:
        raise argparse.ArgumentTypeError(f"cannot resolve {text!r} ({e})") from None
    errors = []
    for family, kind, proto, _, addr in infos:
        try:
            with socket.socket(family, kind, proto) as s:
                s.bind(addr)
            return text
        except OSError as e:
            errors.append(e.strerror or str(e))
    raise argparse.ArgumentTypeError(f"cannot listen on {text!r} ({'; '.join(dict.fromkeys(errors))}): "
                                     f"use an address of this machine, e.g. 127.0.0.1 or 0.0.0.0")


def parser() -> argparse.ArgumentParser:
    ap = Parser(prog="watschel-studio", description=__doc__.splitlines()[0])
    ap.add_argument("--gait", default=DEFAULT_GAIT,
                    help=f"gait file to edit, or a name in config/gaits/ (default: {DEFAULT_GAIT})")
    ap.add_argument("--port", type=_port, default=8080, help="HTTP port (default 8080; the next free one if taken)")
    ap.add_argument("--host", type=_host, default="127.0.0.1", help="address to listen on (default 127.0.0.1, this machine only)")
    ap.add_argument("--no-browser", action="store_true", help="do not open a browser window")
    ap.add_argument("--urdf", default=None, help="robot description (default: urdf/watschel.urdf)")
    ap.add_argument("--foot", default=None, help="foot design of the physics preview (default: config/feet.yaml's)")
    return ap


@pipe_safe
def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.urdf is not None and (os.path.isdir(args.urdf) or not os.access(args.urdf, os.R_OK)):
        print(f"watschel-studio: error: argument --urdf: cannot read {args.urdf!r}", file=sys.stderr)
        return 2
    try:
        studio = Studio(args.gait, host=args.host, port=args.port, urdf=args.urdf, foot=args.foot)
    except (StudioError, ConfigError) as e:
        print(f"watschel-studio: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"watschel-studio: cannot serve on {args.host}:{args.port}: {e}", file=sys.stderr)
        return 2
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    print(f"watschel-studio: editing {studio.doc.path} at {studio.url}", flush=True)
    if not args.no_browser:
        webbrowser.open(studio.url)
    try:
        done.wait()
    finally:
        studio.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
