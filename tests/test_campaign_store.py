"""The campaign store: durable records, refusal of damaged or mixed stores."""

import json
import math
import sqlite3

import numpy as np
import pytest

from fahvctl.campaigns.store import (
    DB_NAME,
    RunTable,
    Store,
    StoreError,
    load_table,
    spec_hash,
)
from fahvctl.errors import InputError


def _meta(text='{"campaign": "t"}'):
    return {"spec_json": text, "spec_hash": spec_hash(text), "runs_planned": "4"}


def _record(i, status="ok"):
    return {
        "run_id": i,
        "controller": "lqr",
        "scenario": "seed-fault",
        "seed": 100 + i,
        "status": status,
        "reason": "" if status == "ok" else "state left the trusted range",
        "t_fail": math.nan if status == "ok" else 1.25,
        "inputs": {"V_ft_s": 7710.0 + i, "h_ft": 85000.0},
        "metrics": {"rms_V": 0.5 * i, "miss_V": math.nan if status != "ok" else -1.0},
    }


def _store(tmp_path, n=4):
    store = Store.create(tmp_path, _meta())
    for i in range(n):
        store.commit([_record(i, "diverged" if i == 2 else "ok")])
    store.close()
    return tmp_path


def test_round_trip_keeps_every_field(tmp_path):
    table = load_table(_store(tmp_path))
    assert table.n_runs == 4
    assert list(table.columns["run_id"]) == [0, 1, 2, 3]
    assert table.columns["status"][2] == "diverged"
    assert table.columns["reason"][2] == "state left the trusted range"
    assert table.columns["t_fail"][2] == 1.25
    assert math.isnan(table.columns["metric.miss_V"][2])  # NaN stored as null, read as NaN
    assert table.columns["input.V_ft_s"][3] == 7713.0
    assert set(table.metric_names) == {"rms_V", "miss_V"}
    assert table.meta["schema_version"] == "1"


def test_commit_of_a_stored_run_id_is_ignored(tmp_path):
    store = Store.create(tmp_path, _meta())
    assert store.commit([_record(0)]) == 1
    changed = dict(_record(0), metrics={"rms_V": 99.0})
    assert store.commit([changed]) == 0  # a retried task finishing twice: first record kept
    assert store.record(0).metrics["rms_V"] == 0.0
    store.close()


def test_from_records_matches_load_table(tmp_path):
    folder = _store(tmp_path)
    loaded = load_table(folder)
    built = RunTable.from_records(
        [_record(i, "diverged" if i == 2 else "ok") for i in range(4)], loaded.meta
    )
    for name, column in built.columns.items():
        if name != "wall_s":
            np.testing.assert_array_equal(column, loaded.columns[name])


def test_truncated_store_is_refused(tmp_path):
    folder = _store(tmp_path)
    path = folder / DB_NAME
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(StoreError, match="truncated or corrupt|corrupt") as info:
        load_table(folder)
    assert isinstance(info.value, InputError)
    assert DB_NAME in str(info.value)


def test_garbage_store_is_refused(tmp_path):
    (tmp_path / DB_NAME).write_bytes(b"not a database at all" * 100)
    with pytest.raises(StoreError, match="truncated or corrupt"):
        load_table(tmp_path)


def test_overwritten_page_is_refused(tmp_path):
    folder = _store(tmp_path)
    path = folder / DB_NAME
    data = bytearray(path.read_bytes())
    page = 4096
    data[-page:] = b"\xff" * page  # scribble over the last page (the run records)
    path.write_bytes(bytes(data))
    with pytest.raises(StoreError):
        load_table(folder)


def test_run_of_another_spec_is_refused(tmp_path):
    folder = _store(tmp_path)
    with sqlite3.connect(folder / DB_NAME) as db:
        db.execute("UPDATE runs SET spec_hash = 'other' WHERE run_id = 1")
    with pytest.raises(StoreError, match="another spec"):
        load_table(folder)


def test_edited_spec_is_refused(tmp_path):
    folder = _store(tmp_path)
    with sqlite3.connect(folder / DB_NAME) as db:
        db.execute("UPDATE meta SET value = ? WHERE key = 'spec_json'", (json.dumps({}),))
    with pytest.raises(StoreError, match="spec_hash does not match"):
        load_table(folder)


def test_missing_store_is_refused(tmp_path):
    with pytest.raises(StoreError, match="not a campaign folder"):
        load_table(tmp_path)
