"""Provenance of a result: which source made it, with what, where, when and how.

Every layer records the same block, from :func:`provenance`:

- ``git_commit``: the commit of fahvctl's *own* source, with ``-dirty`` when tracked files
  differ from it, or ``"unknown"``; ``git_commit_source`` says where it came from or why it
  is unknown. git is asked only when the package's parent folder is the top of a git work
  tree whose ``pyproject.toml`` is this project's, so an install inside another repository
  (a project's ``.venv``) never records that repository's commit. A built (non-editable)
  install reads the commit that ``setup.py`` wrote at build time into
  ``fahvctl/_build_info.json``.
- ``versions``: the packages that shape a result (fahvctl, python, numpy, scipy, numba,
  control, cvxpy, matplotlib), read from their metadata without importing them
  (python-control costs about 1 s to import).
- ``platform``, ``timestamp_utc`` (ISO 8601), ``argv`` and the caller's ``overrides``.

Examples
--------
>>> from fahvctl.provenance import provenance
>>> p = provenance(overrides={"t_final": 20.0})
>>> p["overrides"], sorted(p["versions"])[:3]
({'t_final': 20.0}, ['control', 'cvxpy', 'fahvctl'])
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import json
import math
import platform
import subprocess
import sys
import tomllib
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path

__all__ = [
    "BUILD_INFO_FILE",
    "PACKAGES",
    "jsonable",
    "provenance",
    "source_commit",
    "versions",
]

PACKAGES = ("fahvctl", "numpy", "scipy", "numba", "control", "cvxpy", "matplotlib")
"""Distributions whose versions shape a result (python is recorded beside them)."""

BUILD_INFO_FILE = "_build_info.json"
"""Name of the file, inside the installed package, that ``setup.py`` writes at build time."""

PROJECT_NAME = "fahvctl"

_PACKAGE_DIR = Path(__file__).resolve().parent


def _git(top: Path, *args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(top), *args], capture_output=True, text=True, timeout=10, check=True
    ).stdout.strip()


def _project_name(pyproject: Path) -> str | None:
    try:
        return tomllib.loads(pyproject.read_text()).get("project", {}).get("name")
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return None


def git_commit_of(top: Path) -> tuple[str | None, str]:
    """The commit of the fahvctl checkout at ``top``, or None with the reason.

    Parameters
    ----------
    top : Path
        A folder that should be the top of a fahvctl git work tree.

    Returns
    -------
    tuple
        ``(commit, reason)``: ``commit`` is the hash (with ``-dirty`` when tracked files
        differ from it) or None; ``reason`` says where it came from or why there is none.
    """
    top = Path(top).resolve()
    pyproject = top / "pyproject.toml"
    if not (top / ".git").exists():
        return None, f"{top} is not the top of a git work tree"
    if _project_name(pyproject) != PROJECT_NAME:
        return None, f"{pyproject} is not fahvctl's pyproject.toml"
    try:
        toplevel = Path(_git(top, "rev-parse", "--show-toplevel")).resolve()
        if toplevel != top:
            return None, f"{top} is inside the git work tree {toplevel}, not its top"
        commit = _git(top, "rev-parse", "HEAD")
        dirty = _git(top, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError) as exc:
        return None, f"git failed in {top}: {type(exc).__name__}"
    if not commit:
        return None, f"git gave no commit in {top}"
    return commit + ("-dirty" if dirty else ""), f"git work tree {top}"


@lru_cache(maxsize=1)
def source_commit() -> tuple[str, str]:
    """The commit of fahvctl's own source, and where it came from.

    Returns
    -------
    tuple of str
        ``(commit, source)``; ``commit`` is ``"unknown"`` when neither a fahvctl checkout
        nor the build-time file gives one, and ``source`` then gives the reason.
    """
    commit, git_reason = git_commit_of(_PACKAGE_DIR.parent)
    if commit:
        return commit, git_reason
    info_path = _PACKAGE_DIR / BUILD_INFO_FILE
    try:
        info = json.loads(info_path.read_text())
    except FileNotFoundError:
        return "unknown", f"not a fahvctl checkout ({git_reason}) and no {BUILD_INFO_FILE}"
    except (OSError, ValueError) as exc:
        return "unknown", f"{info_path} unreadable ({type(exc).__name__})"
    built = info.get("git_commit") if isinstance(info, dict) else None
    if not built or built == "unknown":
        why = info.get("reason", "no commit recorded") if isinstance(info, dict) else "malformed"
        return "unknown", f"built without a commit: {why}"
    return str(built), f"build info {info_path}"


@lru_cache(maxsize=1)
def versions() -> dict:
    """Versions of python and of :data:`PACKAGES`, from metadata (no imports).

    Returns
    -------
    dict
        ``{name: version}``; a distribution that is not installed reads ``"not installed"``.
    """
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return dict(sorted(out.items()))


def jsonable(value):
    """``value`` made JSON-ready, recursively: mappings become dicts with string keys, lists
    and tuples lists, numpy arrays and scalars plain Python values, NaN ``None`` and infinities
    ``"inf"``/``"-inf"`` (strict JSON has neither), anything else its ``str``. Standard
    library only, so ``setup.py`` can load this module without numpy.

    Examples
    --------
    >>> jsonable({"a": (1.0, float("inf")), 2: float("nan")})
    {'a': [1.0, 'inf'], '2': None}
    """
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, str):  # numpy array or scalar
        return jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)


def provenance(overrides: Mapping | None = None) -> dict:
    """The provenance block of a result.

    Parameters
    ----------
    overrides : Mapping, optional
        Every value the caller set instead of a default (a horizon override, the CLI's
        options); recorded as given, made JSON-ready.

    Returns
    -------
    dict
        ``fahvctl``, ``git_commit``, ``git_commit_source``, ``versions``, ``platform``,
        ``timestamp_utc``, ``argv`` and ``overrides``.
    """
    commit, source = source_commit()
    now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds").replace("+00:00", "Z")
    vers = versions()
    return {
        "fahvctl": vers["fahvctl"],
        "git_commit": commit,
        "git_commit_source": source,
        "versions": dict(vers),
        "platform": platform.platform(),
        "timestamp_utc": now,
        "argv": list(sys.argv),
        "overrides": jsonable(dict(overrides or {})),
    }
