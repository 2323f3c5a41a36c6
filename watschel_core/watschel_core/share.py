"""The one share-directory finder: where installed data (config/, urdf/) lives.

Order, the same for every kind of data: the environment variable, the source tree (editable
installs and the repository), the ament index (colcon), then <prefix>/share (pip).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]  # the source tree of an editable install


def candidates(folder: str, package: str, env: str | None = None) -> list[Path]:
    """Where `folder` (e.g. 'config') of `package` may be, in search order."""
    out = [Path(os.environ[env])] if env and os.environ.get(env) else []
    out.append(REPO_ROOT / folder)
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            out.append(Path(get_package_share_directory(package)) / folder)
        except (PackageNotFoundError, OSError, ValueError):  # no ament index (a pip install)
            pass
    except ImportError:  # ament_index_python is optional for pip users
        pass
    out.append(Path(sys.prefix) / "share" / package / folder)
    return out


def find_share(folder: str, package: str, marker: str, env: str | None = None, error=FileNotFoundError) -> Path:
    """The first candidate folder that holds `marker`; `error` lists every place looked in."""
    looked = candidates(folder, package, env)
    for c in looked:
        if (c / marker).is_file():
            return c
    hint = f" (set {env})" if env else ""
    raise error(f"cannot find {folder}/{marker}; looked in: " + ", ".join(map(str, looked)) + hint)
