"""The one checked number reader: every YAML value, parameter and option passes through here.

`number()` accepts ints and floats (never bools, strings or None), refuses NaN and ±inf, and checks
an optional range; the error class and the name in the message are the caller's, so each boundary
keeps its own exception type and says which key, parameter or option is wrong. An integer literal
is accepted where a float is meant (YAML `1`, ROS `-p t_sup:=1`); a float is never taken for an
integer. `one_of()` checks a choice of words; watschel_core.cli.option() wraps number() for argparse.
"""
from __future__ import annotations

import math


def range_text(low=None, high=None, low_open=False, high_open=False, unit="") -> str:
    """'> 0', '>= 1', '<= 65.535', 'in [0, 1]' or '' for no bound; `unit` follows the bounds."""
    u = f" {unit}" if unit else ""
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}{u}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}{u}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}{u}"
    return ""


def _short(value) -> str:
    """repr of a value, cut to 60 characters (a 400-digit integer stays one readable line)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:40] + f"... ({len(text)} characters)"


def number(value, name: str, *, low=None, high=None, low_open=False, high_open=False, integer=False,
           error=ValueError, unit=""):
    """`value` as float (int with integer=True) if it is a finite number inside the range, else `error`.

    Messages name `name` and the value: "'t_sup' must be a finite number, got nan",
    "'t_sup' must be > 0, got -0.8", "'cycles' must be an integer >= -1, got -2"; with a range, the
    type messages give it too: "'t_sup' must be a finite number > 0 s, got nan". An empty `name`
    starts the message at "must be" (argparse adds the option itself).
    """
    rng = range_text(low, high, low_open, high_open, unit)
    head = f"{name} must be" if name else "must be"
    if integer:
        if isinstance(value, bool) or not isinstance(value, int):
            raise error(f"{head} an integer{' ' + rng if rng else ''}, got {_short(value)}")
        v = int(value)
    else:
        finite = False
        if not isinstance(value, bool) and isinstance(value, (int, float)):
            try:
                finite = math.isfinite(value)  # OverflowError: an int beyond any float
            except OverflowError:
                finite = False
        if not finite:
            raise error(f"{head} a finite number{' ' + rng if rng else ''}, got {_short(value)}")
        v = float(value)
    if (low is not None and (v <= low if low_open else v < low)) or \
            (high is not None and (v >= high if high_open else v > high)):
        raise error(f"{head} {'an integer ' if integer else ''}{rng}, got {_short(value)}")
    return v


def positive(value, name: str, error=ValueError, integer=False):
    """A finite number > 0 (number(..., low=0, low_open=True))."""
    return number(value, name, low=0, low_open=True, integer=integer, error=error)


def one_of(value, name: str, choices, error=ValueError) -> str:
    """`value` if it is one of the strings `choices`, else `error` listing them."""
    if not isinstance(value, str) or value not in choices:
        raise error(f"{name} must be one of {', '.join(map(repr, choices))}, got {_short(value)}")
    return value


def flag(value, name: str, error=ValueError) -> bool:
    """A true/false value (YAML/ROS booleans only: not 0, 1 or "no"); "<name> must be true or false, got ..."."""
    if not isinstance(value, bool):
        raise error(f"{name} must be true or false, got {value!r}")
    return value
