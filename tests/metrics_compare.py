"""Compare nested metric records within floating-point noise (used by the equivalence test)."""

from __future__ import annotations

import math

__all__ = ["differences"]


def differences(expected, actual, *, rtol: float = 1e-9, atol: float = 1e-12, path: str = ""):
    """Every place where ``actual`` differs from ``expected``: numbers beyond
    ``atol + rtol |expected|``, any other value not equal, keys missing on either side."""
    out = []
    if isinstance(expected, dict) and isinstance(actual, dict):
        for key in sorted(set(expected) | set(actual), key=str):
            where = f"{path}.{key}" if path else str(key)
            if key not in actual:
                out.append(f"{where}: missing")
            elif key not in expected:
                out.append(f"{where}: unexpected")
            else:
                out += differences(expected[key], actual[key], rtol=rtol, atol=atol, path=where)
        return out
    if isinstance(expected, list) and isinstance(actual, list):
        if len(expected) != len(actual):
            return [f"{path}: length {len(actual)} != {len(expected)}"]
        for i, (e, a) in enumerate(zip(expected, actual, strict=True)):
            out += differences(e, a, rtol=rtol, atol=atol, path=f"{path}[{i}]")
        return out
    numeric = (int, float)
    if (
        isinstance(expected, numeric)
        and isinstance(actual, numeric)
        and not isinstance(expected, bool)
        and not isinstance(actual, bool)
    ):
        if math.isnan(expected) and math.isnan(actual):
            return []
        if not abs(actual - expected) <= atol + rtol * abs(expected):
            return [f"{path}: {actual!r} != {expected!r}"]
        return []
    if expected != actual:
        return [f"{path}: {actual!r} != {expected!r}"]
    return []
