"""Replacing a config or gait file safely: the new text is checked as the file it will become, then swapped in.

    replace_checked(path, text, check=lambda tmp: load_servos(tmp), error=CalibrationError, checked=(ConfigError,))

The text goes to a temporary file beside the target (same folder, so the final rename is atomic), `check(tmp)`
loads and validates it there, and only then does it replace the target, keeping the target's permissions. A
failed check raises `error("not saved, <target> unchanged: <why>")` with the temporary name replaced by the
target's; a file system error raises `error("not saved: <target>: <why>")`. The temporary file never stays.
write_table(path, columns, rows) writes a table of dict rows (the sweeps' results).
"""
from __future__ import annotations

import csv
import os
import tempfile
from pathlib import Path


def replace_checked(path: str | os.PathLike, text: str, check, error: type[Exception], checked: tuple) -> None:
    """Write `text` to `path` only if check(temporary path) raises none of `checked` (see the module doc)."""
    target = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=target.suffix or ".tmp", dir=target.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        try:
            check(tmp)
        except checked as e:
            raise error(f"not saved, {target} unchanged: " + str(e).replace(str(tmp), str(target))) from None
        if target.exists():
            os.chmod(tmp, target.stat().st_mode & 0o7777)
        os.replace(tmp, target)
    except OSError as e:
        raise error(f"not saved: {target}: {e.strerror or e}") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def write_table(path: str | os.PathLike, columns, rows) -> Path:
    """A CSV of dict rows in `columns` order: a header line, then per row booleans as 0/1, None as an empty
    cell, every other value as Python writes it (floats as their repr, so they read back exactly)."""
    path = Path(path)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow(["" if r[k] is None else (int(r[k]) if isinstance(r[k], bool) else r[k]) for k in columns])
    return path
