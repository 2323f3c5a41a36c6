"""Command-line helpers every Watschel CLI shares: one-line argparse errors, checked number options.

    ap = Parser(prog="watschel-ik")
    ap.add_argument("--hip-z", type=option(low=0, low_open=True, high=0.135, unit="m"))

A bad option is one line on stderr, "watschel-ik: error: argument --hip-z: must be in (0, 0.135] m,
got 1e+300", and exit status 2: no usage block, never a traceback.
"""
from __future__ import annotations

import argparse
import functools
import os
import sys

from .numbers import number, range_text


class Parser(argparse.ArgumentParser):
    """argparse.ArgumentParser whose errors are one line, '<prog>: error: <message>', exit status 2.

    Subcommand parsers (add_subparsers) are of the same class, so theirs are one line too.
    """

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {' '.join(str(message).split())}\n")


def option(integer=False, **bounds):
    """An argparse `type=` converter: text -> watschel_core.numbers.number(...); argparse adds the option.

    `option(low=0, low_open=True, unit="m")` turns '1e400' into "argument --hip-z: must be a finite
    number > 0 m, got inf" and 'abc' into "argument --hip-z: must be a number > 0 m, got 'abc'".
    """
    def convert(text: str):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            rng = range_text(bounds.get("low"), bounds.get("high"), bounds.get("low_open", False),
                             bounds.get("high_open", False), bounds.get("unit", ""))
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(f"must be {kind}{' ' + rng if rng else ''}, got {text!r}") from None
        return number(value, "", integer=integer, error=argparse.ArgumentTypeError, **bounds)

    convert.__name__ = "number"  # argparse names the type in some messages
    return convert


def pipe_safe(main):
    """Decorate a CLI's main(): output into a pipe that closes early (`watschel-lip ... | head -3`) ends the
    program quietly with status 141 (as a process killed by SIGPIPE), not with a BrokenPipeError traceback."""
    @functools.wraps(main)
    def wrapper(*args, **kwargs):
        try:
            return main(*args, **kwargs)
        except BrokenPipeError:
            # Python flushes stdout again at exit, which would raise once more: point it at /dev/null.
            fd = os.open(os.devnull, os.O_WRONLY)
            os.dup2(fd, sys.stdout.fileno())
            os.close(fd)
            return 141
    return wrapper
