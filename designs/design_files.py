"""Small TOML design-file reader shared by the comparison designs (LQR, LMI, SLC).

A design file is a TOML table of sections; each design names the sections and keys it
reads. Errors are :class:`fahvctl.errors.InputError` naming the file, the key and the
problem, on one line.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from pathlib import Path

from fahvctl.errors import InputError

__all__ = ["DESIGN_DIR", "DesignFile", "read_design_file"]

DESIGN_DIR = Path(__file__).resolve().parent
"""Folder of the built-in design files."""


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


class DesignFile:
    """A parsed design file with checked accessors.

    Attributes
    ----------
    path : Path
        File read.
    data : dict
        Parsed TOML.
    sha256 : str
        Digest of the file's bytes (provenance).
    """

    def __init__(self, path: Path, data: dict, sha256: str):
        self.path = path
        self.data = data
        self.sha256 = sha256

    def error(self, key: str, problem: str) -> InputError:
        """An :class:`InputError` naming this file and ``key``."""
        return InputError(_one_line(f"{self.path}: {key}: {problem}"))

    def section(self, name: str) -> dict:
        """A required table."""
        value = self.data.get(name)
        if not isinstance(value, dict):
            raise self.error(f"[{name}]", "missing section" if value is None else "not a table")
        return value

    def number(self, section: str, key: str, *, positive: bool = False, default=None) -> float:
        """A finite number ``[section] key`` (``positive``: > 0; ``inf`` allowed as a string)."""
        table = self.section(section)
        if key not in table:
            if default is not None:
                return float(default)
            raise self.error(f"{section}.{key}", "missing key")
        raw = table[key]
        if raw == "inf":
            value = math.inf
        elif isinstance(raw, bool) or not isinstance(raw, int | float):
            raise self.error(f"{section}.{key}", f"expected a number, got {raw!r}")
        else:
            value = float(raw)
        if math.isnan(value) or (math.isinf(value) and raw != "inf"):
            raise self.error(f"{section}.{key}", "must be finite")
        if positive and not value > 0:
            raise self.error(f"{section}.{key}", f"must be positive, got {raw!r}")
        return value

    def numbers(self, section: str, keys, *, positive: bool = False) -> dict:
        """Several numbers of one section, as a dict; unknown keys in it are an error."""
        table = self.section(section)
        unknown = sorted(set(table) - set(keys))
        if unknown:
            raise self.error(f"{section}.{unknown[0]}", f"unknown key (expected {sorted(keys)})")
        return {k: self.number(section, k, positive=positive) for k in keys}

    def string(self, section: str, key: str, default: str | None = None) -> str:
        """A string ``[section] key``."""
        table = self.section(section)
        raw = table.get(key, default)
        if not isinstance(raw, str):
            raise self.error(
                f"{section}.{key}", "missing string" if raw is None else "not a string"
            )
        return raw

    def provenance(self) -> dict:
        """JSON-ready description of the file."""
        return {"path": str(self.path), "sha256": self.sha256}


def read_design_file(source: str | Path, *, kind: str) -> DesignFile:
    """Read a design file by built-in name (``"lqr"`` -> ``designs/lqr.toml``) or path.

    Parameters
    ----------
    source : str or Path
        Built-in name or path to a ``.toml`` file.
    kind : str
        The design kind, checked against ``[meta] kind``.

    Returns
    -------
    DesignFile

    Raises
    ------
    InputError
        Missing file, malformed TOML, or a file of another kind.
    """
    path = Path(source)
    if path.suffix != ".toml" and not path.exists():
        path = DESIGN_DIR / f"{source}.toml"
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(_one_line(f"{path}: cannot read design file: {exc.strerror}")) from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(_one_line(f"{path}: not valid TOML: {exc}")) from None
    df = DesignFile(path, data, hashlib.sha256(raw).hexdigest())
    found = df.string("meta", "kind")
    if found != kind:
        raise df.error("meta.kind", f"expected {kind!r}, got {found!r}")
    return df
