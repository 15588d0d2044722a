"""Exports of a campaign's run table: CSV (standard library) and Parquet (pyarrow).

Both hold one row per run with the table's columns in order (``run_id``, ``controller``,
``scenario``, ``seed``, ``status``, ``reason``, ``t_fail``, ``wall_s``, ``input.<name>``,
``metric.<name>``). The Parquet file also carries the campaign's ``meta`` (spec hash, version,
provenance) as key-value metadata under ``fahvctl.<key>``, so the export stays traceable on its
own. NaN is written as an empty CSV field and as a Parquet null.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

__all__ = ["write_csv", "write_parquet", "to_arrow"]


def _cell(v):
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and math.isnan(v):
        return ""
    return "" if v is None else v


def write_csv(table, path) -> Path:
    """Write the run table as CSV (header = column names); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(table.columns)
    cols = [np.asarray(table.columns[n]) for n in names]
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(len(cols[0]) if cols else 0):
            w.writerow([_cell(c[i]) for c in cols])
    return path


def to_arrow(table):
    """The run table as a ``pyarrow.Table`` (float NaN as null, meta as schema metadata)."""
    import pyarrow as pa

    arrays = {}
    for name, col in table.columns.items():
        a = np.asarray(col)
        if a.dtype.kind == "f":
            arrays[name] = pa.array(a, mask=np.isnan(a))
        elif a.dtype.kind in "iub":
            arrays[name] = pa.array(a)
        else:
            arrays[name] = pa.array([None if v is None else str(v) for v in a], pa.string())
    meta = {f"fahvctl.{k}": str(v) for k, v in (table.meta or {}).items()}
    return pa.table(arrays).replace_schema_metadata(meta)


def write_parquet(table, path) -> Path:
    """Write the run table as Parquet; return the path."""
    import pyarrow.parquet as pq

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(to_arrow(table), path)
    return path
