"""The campaign store: one SQLite file per campaign, one durable record per finished run.

A campaign output directory ``DIR`` holds

- ``campaign.sqlite``: SQLite in WAL mode. Each finished run (or small batch of runs) is
  committed in its own transaction, so a SIGKILL of the driver or of a worker loses only the
  runs in flight; ``--resume`` reads which run ids are already stored and runs the rest;
- ``spec.toml``: the campaign file, copied as given;
- ``histories/``: ``run_<id>.npz`` time histories, kept for the worst runs or on request.

Why SQLite in WAL mode (and not Parquet shards behind a manifest): a commit is atomic and
durable on its own (no manifest to rewrite, no shard to rename), readers never block the
writer, a half-written transaction is rolled back by SQLite itself on the next open, and
``PRAGMA integrity_check`` tells a damaged file from a good one. The whole store is one file
that the standard library reads; Parquet is an *export* of the run table (h-campreport).

Tables (schema version 1, agreed with the campaign report)::

    meta(key TEXT PRIMARY KEY, value TEXT)
        spec_json, spec_hash, fahvctl_version, provenance_json, created_utc, schema_version
        and, added to the agreed schema: runs_planned (the number of run ids the spec
        defines) and completed_utc (set when every planned run is stored).
    runs(run_id INTEGER PRIMARY KEY, spec_hash TEXT, controller TEXT, scenario TEXT,
         condition_json TEXT, seed INTEGER, inputs_json TEXT, status TEXT, reason TEXT,
         t_fail REAL, metrics_json TEXT, wall_s REAL, finished_utc TEXT)

``status`` is ``ok``, ``diverged`` or ``error``. ``inputs_json`` maps each dispersed input's
name to its sampled value, plus the flight condition ``V_ft_s`` and ``h_ft``. The sampled
value is the distribution's draw ``x`` as the spec states it: the fractional change for a
``relative`` coefficient dispersion, the offset for ``absolute``, the value for ``value``,
and the index into ``values`` for a ``choice`` (whose chosen value is in ``condition_json``
as ``choice.<name>``). ``condition_json`` holds ``controller``, ``condition_index``,
``sample`` (the dispersion sample, shared by every controller and condition), ``V_ft_s`` and
``h_ft``.
``metrics_json`` maps each metric name to a float; NaN is stored as ``null`` and infinities
as ``"inf"``/``"-inf"`` (strict JSON has neither), read back as floats.

:func:`load_table` gives the analysis a :class:`RunTable`: flat numpy columns ``run_id``,
``controller``, ``scenario``, ``seed``, ``status``, ``reason``, ``t_fail``, ``wall_s``, then
``input.<name>`` and ``metric.<name>`` (NaN where a run lacks the value). A store that is
truncated, corrupt, of another schema version, or holds a run of another spec is refused with
a :class:`StoreError` (an :class:`~fahvctl.errors.InputError`, CLI exit 2), never read in
part.

Examples
--------
>>> table = RunTable.from_records(
...     [{"run_id": 0, "controller": "lqr", "scenario": "seed-fault", "seed": 1,
...       "status": "ok", "inputs": {"V_ft_s": 7710.0}, "metrics": {"miss_V": -21.0}}],
...     meta={"spec_hash": "abc"})
>>> table.n_runs, table.metric_names, float(table.columns["metric.miss_V"][0])
(1, ('miss_V',), -21.0)
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import sqlite3
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fahvctl.errors import InputError
from fahvctl.provenance import jsonable

__all__ = [
    "DB_NAME",
    "HISTORIES",
    "SCHEMA_VERSION",
    "SPEC_NAME",
    "STATUSES",
    "RunRecord",
    "RunTable",
    "Store",
    "StoreError",
    "load_table",
    "spec_hash",
]

SCHEMA_VERSION = "1"
DB_NAME = "campaign.sqlite"
SPEC_NAME = "spec.toml"
HISTORIES = "histories"
STATUSES = ("ok", "diverged", "error")
META_KEYS = (
    "spec_json",
    "spec_hash",
    "fahvctl_version",
    "provenance_json",
    "created_utc",
    "schema_version",
    "runs_planned",
)
BASE_COLUMNS = ("run_id", "controller", "scenario", "seed", "status", "reason", "t_fail", "wall_s")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS runs (
    run_id INTEGER PRIMARY KEY,
    spec_hash TEXT NOT NULL,
    controller TEXT NOT NULL,
    scenario TEXT NOT NULL,
    condition_json TEXT NOT NULL,
    seed INTEGER NOT NULL,
    inputs_json TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'diverged', 'error')),
    reason TEXT,
    t_fail REAL,
    metrics_json TEXT NOT NULL,
    wall_s REAL,
    finished_utc TEXT
);
"""


class StoreError(InputError):
    """A campaign store that cannot be used (missing, truncated, corrupt, another spec)."""


def spec_hash(spec_json: str) -> str:
    """sha256 (hex) of a canonical spec JSON text."""
    return hashlib.sha256(spec_json.encode("utf-8")).hexdigest()


def _utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _float(value) -> float:
    """A stored JSON number back to a float (``None`` -> NaN, ``"inf"`` -> inf)."""
    if value is None:
        return math.nan
    if isinstance(value, str):
        return float(value)  # "inf", "-inf"
    return float(value)


@dataclass(frozen=True, kw_only=True)
class RunRecord:
    """One finished run, as stored.

    Attributes
    ----------
    run_id : int
        Index of the run in the campaign (its inputs depend on it and the seed only).
    controller, scenario : str
        Controller name (registry name or ``module:function``) and base scenario name.
    seed : int
        The run's own seed (derived from the campaign seed and ``run_id``).
    status : str
        ``ok``, ``diverged`` or ``error``.
    reason : str
        Why a run diverged or failed (``""`` when ok).
    t_fail : float
        Time of the divergence [s] (NaN when none).
    inputs : Mapping[str, float]
        Sampled value of each dispersed input, plus ``V_ft_s`` and ``h_ft``.
    metrics : Mapping[str, float]
        Every metric of the run.
    condition : Mapping
        The flight condition and any grid coordinates of the run.
    wall_s : float
        Wall time of the run [s] (not part of the reproducible result).
    spec_hash : str
        Hash of the campaign spec that made the run.
    finished_utc : str
        When it was committed.
    """

    run_id: int
    controller: str
    scenario: str
    seed: int
    status: str
    reason: str = ""
    t_fail: float = math.nan
    inputs: Mapping[str, float] = field(default_factory=dict)
    metrics: Mapping[str, float] = field(default_factory=dict)
    condition: Mapping = field(default_factory=dict)
    wall_s: float = math.nan
    spec_hash: str = ""
    finished_utc: str = ""

    @classmethod
    def coerce(cls, record) -> RunRecord:
        """A :class:`RunRecord` from itself or a mapping of its fields."""
        if isinstance(record, RunRecord):
            return record
        return cls(**dict(record))

    def row(self) -> tuple:
        """The ``runs`` table row (in column order)."""
        if self.status not in STATUSES:
            raise ValueError(f"run {self.run_id}: status must be one of {STATUSES}")
        t_fail = float(self.t_fail)
        return (
            int(self.run_id),
            self.spec_hash,
            self.controller,
            self.scenario,
            json.dumps(jsonable(dict(self.condition)), sort_keys=True),
            int(self.seed),
            json.dumps(jsonable(dict(self.inputs)), sort_keys=True),
            self.status,
            self.reason or "",
            t_fail if math.isfinite(t_fail) else None,
            json.dumps(jsonable(dict(self.metrics)), sort_keys=True),
            None if not math.isfinite(float(self.wall_s)) else float(self.wall_s),
            self.finished_utc or _utc_now(),
        )

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> RunRecord:
        """The record of one ``runs`` row."""
        return cls(
            run_id=int(row["run_id"]),
            spec_hash=row["spec_hash"],
            controller=row["controller"],
            scenario=row["scenario"],
            condition=json.loads(row["condition_json"]),
            seed=int(row["seed"]),
            inputs={k: _float(v) for k, v in json.loads(row["inputs_json"]).items()},
            status=row["status"],
            reason=row["reason"] or "",
            t_fail=_float(row["t_fail"]),
            metrics={k: _float(v) for k, v in json.loads(row["metrics_json"]).items()},
            wall_s=_float(row["wall_s"]),
            finished_utc=row["finished_utc"] or "",
        )

    def result_key(self) -> tuple:
        """Everything reproducible about the run (wall time and commit time left out).

        Two stores of the same spec and seed hold equal keys run for run; NaN compares equal
        to NaN here (it is stored as ``null``).
        """
        row = self.row()
        return row[:11]


@dataclass(frozen=True)
class RunTable:
    """The run table of a campaign: flat numpy columns, one entry per stored run.

    Attributes
    ----------
    columns : Mapping[str, numpy.ndarray]
        ``run_id`` (int64), ``controller``, ``scenario``, ``status``, ``reason`` (object
        arrays of str), ``seed`` (int64), ``t_fail`` [s], ``wall_s`` [s] (float64, NaN when
        none), then ``input.<name>`` and ``metric.<name>`` (float64, NaN where a run lacks the
        value), sorted by ``run_id``.
    meta : Mapping[str, str]
        The store's ``meta`` table.
    """

    columns: Mapping[str, np.ndarray]
    meta: Mapping[str, str]

    @classmethod
    def from_records(cls, records: Iterable, meta: Mapping[str, str] | None = None) -> RunTable:
        """Build a table from :class:`RunRecord` objects or mappings of their fields."""
        recs = sorted((RunRecord.coerce(r) for r in records), key=lambda r: r.run_id)
        input_names = sorted({k for r in recs for k in r.inputs})
        metric_names = sorted({k for r in recs for k in r.metrics})
        cols: dict[str, np.ndarray] = {
            "run_id": np.array([r.run_id for r in recs], dtype=np.int64),
            "controller": np.array([r.controller for r in recs], dtype=object),
            "scenario": np.array([r.scenario for r in recs], dtype=object),
            "seed": np.array([r.seed for r in recs], dtype=np.int64),
            "status": np.array([r.status for r in recs], dtype=object),
            "reason": np.array([r.reason for r in recs], dtype=object),
            "t_fail": np.array([_float(r.t_fail) for r in recs], dtype=float),
            "wall_s": np.array([_float(r.wall_s) for r in recs], dtype=float),
        }
        for name in input_names:
            cols[f"input.{name}"] = np.array(
                [_float(r.inputs.get(name)) for r in recs], dtype=float
            )
        for name in metric_names:
            cols[f"metric.{name}"] = np.array(
                [_float(r.metrics.get(name)) for r in recs], dtype=float
            )
        for array in cols.values():
            array.flags.writeable = False
        return cls(columns=cols, meta=dict(meta or {}))

    @property
    def n_runs(self) -> int:
        """Number of stored runs."""
        return int(len(self.columns["run_id"]))

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the ``input.<name>`` columns."""
        return tuple(k[6:] for k in self.columns if k.startswith("input."))

    @property
    def metric_names(self) -> tuple[str, ...]:
        """Names of the ``metric.<name>`` columns."""
        return tuple(k[7:] for k in self.columns if k.startswith("metric."))

    def to_pandas(self):
        """The table as a :class:`pandas.DataFrame` (pandas imported on call)."""
        import pandas as pd

        return pd.DataFrame({k: np.asarray(v) for k, v in self.columns.items()})


class Store:
    """Read and write access to a campaign's ``campaign.sqlite``.

    Open with :meth:`create` (a new campaign), :meth:`open` (resume or read). The driver is
    the only writer; every :meth:`commit` is one transaction.
    """

    def __init__(self, folder: Path, connection: sqlite3.Connection):
        self.folder = Path(folder)
        self.path = self.folder / DB_NAME
        self._db = connection

    # --- opening ------------------------------------------------------------------------
    @staticmethod
    def _connect(path: Path, *, readonly: bool = False) -> sqlite3.Connection:
        if readonly:
            db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30.0)
        else:
            db = sqlite3.connect(path, timeout=30.0)
        db.row_factory = sqlite3.Row
        return db

    @classmethod
    def create(cls, folder: str | Path, meta: Mapping[str, str]) -> Store:
        """A new, empty store in ``folder`` with the given ``meta`` (schema version added)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / DB_NAME
        if path.exists():
            raise StoreError(f"{path}: a campaign store already exists (use --resume)")
        db = cls._connect(path)
        try:
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=FULL")
            db.executescript(_SCHEMA)
            values = {"schema_version": SCHEMA_VERSION, "created_utc": _utc_now(), **meta}
            with db:
                db.executemany(
                    "INSERT INTO meta(key, value) VALUES (?, ?)",
                    [(str(k), str(v)) for k, v in values.items()],
                )
        except BaseException:
            db.close()
            raise
        return cls(folder, db)

    @classmethod
    def open(cls, folder: str | Path, *, readonly: bool = False) -> Store:
        """An existing store, checked (see :func:`check`); :class:`StoreError` if unusable."""
        folder = Path(folder)
        path = folder / DB_NAME
        if not path.is_file():
            raise StoreError(f"{folder}: not a campaign folder (no {DB_NAME})")
        try:
            db = cls._connect(path, readonly=readonly)
        except sqlite3.Error as exc:
            raise StoreError(f"{path}: cannot open the campaign store ({exc})") from None
        store = cls(folder, db)
        try:
            store.check()
            if not readonly:
                db.execute("PRAGMA journal_mode=WAL")
                db.execute("PRAGMA synchronous=FULL")
        except BaseException:
            db.close()
            raise
        return store

    def close(self) -> None:
        """Close the connection (the WAL is checkpointed into the main file)."""
        self._db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- checks -------------------------------------------------------------------------
    def check(self) -> None:
        """Refuse a store that is truncated, corrupt, of another schema or of mixed specs.

        Raises
        ------
        StoreError
            Naming the file and the problem.
        """
        where = str(self.path)
        try:
            verdict = [r[0] for r in self._db.execute("PRAGMA integrity_check").fetchall()]
            if verdict != ["ok"]:
                raise StoreError(
                    f"{where}: the campaign store is corrupt ({'; '.join(verdict[:3])});"
                    " it is not read in part: start the campaign again in a new folder"
                )
            tables = {
                r[0] for r in self._db.execute("SELECT name FROM sqlite_master WHERE type='table'")
            }
            if not {"meta", "runs"} <= tables:
                raise StoreError(f"{where}: not a campaign store (tables meta and runs missing)")
            meta = self.meta()
        except sqlite3.DatabaseError as exc:
            raise StoreError(
                f"{where}: the campaign store is truncated or corrupt ({exc});"
                " it is not read in part: start the campaign again in a new folder"
            ) from None
        missing = [k for k in ("schema_version", "spec_hash", "spec_json") if k not in meta]
        if missing:
            raise StoreError(f"{where}: meta: missing key(s) {', '.join(missing)}")
        if meta["schema_version"] != SCHEMA_VERSION:
            raise StoreError(
                f"{where}: meta.schema_version: {meta['schema_version']!r} is not supported"
                f" (this fahvctl reads {SCHEMA_VERSION!r})"
            )
        if spec_hash(meta["spec_json"]) != meta["spec_hash"]:
            raise StoreError(f"{where}: meta.spec_hash does not match meta.spec_json")
        try:
            others = self._db.execute(
                "SELECT run_id, spec_hash FROM runs WHERE spec_hash != ? LIMIT 1",
                (meta["spec_hash"],),
            ).fetchone()
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{where}: the campaign store is corrupt ({exc})") from None
        if others is not None:
            raise StoreError(
                f"{where}: run {others['run_id']} was made by another spec"
                f" ({others['spec_hash'][:12]}, not {meta['spec_hash'][:12]}); stores are"
                " never mixed"
            )

    # --- reading ------------------------------------------------------------------------
    def meta(self) -> dict[str, str]:
        """The ``meta`` table as a dict."""
        return {r["key"]: r["value"] for r in self._db.execute("SELECT key, value FROM meta")}

    def done_ids(self) -> set[int]:
        """The run ids already stored."""
        return {int(r[0]) for r in self._db.execute("SELECT run_id FROM runs")}

    def records(self) -> list[RunRecord]:
        """Every stored run, by run id."""
        try:
            rows = self._db.execute("SELECT * FROM runs ORDER BY run_id").fetchall()
            return [RunRecord.from_row(r) for r in rows]
        except (sqlite3.DatabaseError, json.JSONDecodeError, KeyError, TypeError) as exc:
            raise StoreError(f"{self.path}: a run record is corrupt ({exc})") from None

    def record(self, run_id: int) -> RunRecord:
        """One stored run (:class:`StoreError` when it is not stored)."""
        row = self._db.execute("SELECT * FROM runs WHERE run_id = ?", (int(run_id),)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: run {run_id} is not stored")
        return RunRecord.from_row(row)

    def table(self) -> RunTable:
        """The :class:`RunTable` of every stored run."""
        return RunTable.from_records(self.records(), self.meta())

    # --- writing ------------------------------------------------------------------------
    def commit(self, records: Iterable) -> int:
        """Store finished runs in one transaction; returns how many were new.

        A run id that is already stored is not written again (a retried Dask task may finish
        twice); its stored record is kept.
        """
        meta_hash = self.meta_value("spec_hash")
        rows = []
        for r in records:
            rec = RunRecord.coerce(r)
            if not rec.spec_hash:
                rec = _replace(rec, spec_hash=meta_hash)
            elif rec.spec_hash != meta_hash:
                raise StoreError(f"{self.path}: run {rec.run_id} belongs to another spec")
            rows.append(rec.row())
        if not rows:
            return 0
        with self._db:
            before = self._db.total_changes
            self._db.executemany(
                "INSERT OR IGNORE INTO runs VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)", rows
            )
            return self._db.total_changes - before

    def meta_value(self, key: str) -> str:
        """One ``meta`` value."""
        if not hasattr(self, "_meta_cache"):
            self._meta_cache = self.meta()
        return self._meta_cache[key]

    def set_meta(self, key: str, value: str) -> None:
        """Set (insert or replace) one ``meta`` value."""
        with self._db:
            self._db.execute(
                "INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)", (key, str(value))
            )
        self.__dict__.pop("_meta_cache", None)


def _replace(record: RunRecord, **changes) -> RunRecord:
    import dataclasses

    return dataclasses.replace(record, **changes)


def load_table(folder: str | Path) -> RunTable:
    """The run table of the campaign in ``folder``.

    Parameters
    ----------
    folder : str or Path
        A campaign output directory (holding ``campaign.sqlite``).

    Returns
    -------
    RunTable

    Raises
    ------
    StoreError
        The folder holds no store, or a truncated, corrupt or mixed one.
    """
    with Store.open(folder, readonly=True) as store:
        return store.table()
