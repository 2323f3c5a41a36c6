"""The one checked number reader: every YAML value, parameter and option passes through here.

`number()` accepts ints and floats (never bools, strings or None), refuses NaN and ±inf, and checks
an optional range; the error class and the name in the message are the caller's, so each boundary
keeps its own exception type and says which key, parameter or option is wrong.
"""
from __future__ import annotations

import math


def range_text(low=None, high=None, low_open=False, high_open=False) -> str:
    """'> 0', '>= 1', '<= 65.535', 'in [0, 1]' or '' for no bound."""
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}"
    return ""


def number(value, name: str, *, low=None, high=None, low_open=False, high_open=False, integer=False,
           error=ValueError):
    """`value` as float (int with integer=True) if it is a finite number inside the range, else `error`.

    Messages name `name` and the value: "'t_sup' must be a finite number, got nan",
    "'t_sup' must be > 0, got -0.8", "'cycles' must be an integer, got 1.5".
    """
    if integer:
        if isinstance(value, bool) or not isinstance(value, int):
            raise error(f"{name} must be an integer, got {value!r}")
    elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise error(f"{name} must be a finite number, got {value!r}")
    v = int(value) if integer else float(value)
    if (low is not None and (v <= low if low_open else v < low)) or \
            (high is not None and (v >= high if high_open else v > high)):
        raise error(f"{name} must be {range_text(low, high, low_open, high_open)}, got {value!r}")
    return v


def positive(value, name: str, error=ValueError, integer=False):
    """A finite number > 0 (number(..., low=0, low_open=True))."""
    return number(value, name, low=0, low_open=True, integer=integer, error=error)
