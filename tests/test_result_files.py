"""SimulationResult.load: one documented error, ResultFileError, for every damaged or foreign
file; never numpy's, zipfile's or zlib's own, never a hint at pickles."""

import io
import json
import os
import pickle
import zipfile

import numpy as np
import pytest

from fahvctl.errors import InputError
from fahvctl.sim.results import ResultFileError, SimulationResult


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    from fahvctl import designs, load_parameters
    from fahvctl.model.trim import trim
    from fahvctl.sim.engine import simulate
    from fahvctl.sim.references import prefilter_reference

    p = load_parameters("flexible")
    tp = trim(7846.4, 85000.0, 0.0, p)
    ref = prefilter_reference(tp.velocity, tp.altitude, delta_velocity=10.0, delta_altitude=0.0)
    res = simulate(p, designs.create("lqr", tp), ref, x0=tp, t_final=0.5)
    return res.save(tmp_path_factory.mktemp("res") / "run.npz")


def _members(path):
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _rewrite(path, members):
    np.savez_compressed(path, **members)
    return path


def _flip_in_member(src, dst, where=0.5):
    """Flip one byte inside the compressed data of the largest member (the zip directory
    stays valid, so the damage shows only when that member is read): in the middle, a
    CRC mismatch (BadZipFile); at the start, an invalid deflate block (zlib.error)."""
    raw = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as z:
        info = max(z.infolist(), key=lambda i: i.compress_size)
    # local header: 30 bytes + name + extra, then the data
    name_len = int.from_bytes(raw[info.header_offset + 26 : info.header_offset + 28], "little")
    extra_len = int.from_bytes(raw[info.header_offset + 28 : info.header_offset + 30], "little")
    start = info.header_offset + 30 + name_len + extra_len
    raw[start + int(where * info.compress_size)] ^= 0xFF
    dst.write_bytes(bytes(raw))
    return dst


CASES = {
    "truncated": lambda src, dst: dst.write_bytes(src.read_bytes()[: src.stat().st_size // 2])
    and dst,
    "truncated to a few bytes": lambda src, dst: dst.write_bytes(src.read_bytes()[:10]) and dst,
    "empty": lambda src, dst: dst.write_bytes(b"") or dst,
    "random bytes": lambda src, dst: dst.write_bytes(os.urandom(4096)) and dst,
    "a pickle": lambda src, dst: dst.write_bytes(pickle.dumps({"time": [0.0]})) and dst,
    "a bare .npy": lambda src, dst: (np.save(io_ := io.BytesIO(), np.arange(3)),
                                     dst.write_bytes(io_.getvalue()), dst)[-1],
    "damaged member": _flip_in_member,
    "damaged deflate stream": lambda src, dst: _flip_in_member(src, dst, where=0.0),
    "foreign .npz": lambda src, dst: _rewrite(dst, {"a": np.arange(3)}),
    "missing array": lambda src, dst: _rewrite(
        dst, {k: v for k, v in _members(src).items() if k != "states"}),
    "missing metadata key": lambda src, dst: _rewrite(dst, {
        **_members(src),
        "metadata": np.array(json.dumps({k: v for k, v in json.loads(
            str(_members(src)["metadata"])).items() if k != "success"})),
    }),
    "foreign metadata": lambda src, dst: _rewrite(
        dst, {**_members(src), "metadata": np.array('{"format": "other/1"}')}),
    "metadata not JSON": lambda src, dst: _rewrite(
        dst, {**_members(src), "metadata": np.array("{not json")}),
    "object array": lambda src, dst: (np.savez(dst, metadata=np.array([{"a": 1}], dtype=object)),
                                      dst)[-1],
    "wrong shape": lambda src, dst: _rewrite(
        dst, {**_members(src), "states": np.zeros((2, 3))}),
}  # fmt: skip


def test_round_trip(saved):
    res = SimulationResult.load(saved)
    assert res.success and res.final_time == pytest.approx(0.5)


@pytest.mark.parametrize("case", list(CASES))
def test_damaged_or_foreign_file_raises_result_file_error(saved, tmp_path, case):
    bad = CASES[case](saved, tmp_path / "bad.npz")
    with pytest.raises(ResultFileError) as info:
        SimulationResult.load(bad)
    message = str(info.value)
    assert str(bad) in message
    assert "pickle" not in message.lower()
    assert isinstance(info.value, InputError) and info.value.exit_code == 2


def test_missing_file(tmp_path):
    with pytest.raises(ResultFileError, match="cannot read"):
        SimulationResult.load(tmp_path / "nowhere.npz")
