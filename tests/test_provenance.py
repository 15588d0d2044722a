"""Provenance: the commit of fahvctl's own source, never an enclosing repository's; versions,
platform, timestamp, argv and overrides; compare's provenance.json."""

import datetime as dt
import json
import subprocess
import sys
from pathlib import Path

import pytest

from fahvctl import provenance as prov

KEYS = {"fahvctl", "git_commit", "git_commit_source", "versions", "platform", "timestamp_utc",
        "argv", "overrides"}  # fmt: skip


def _git(cwd, *args):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True)


def _repo(path: Path, name: str) -> Path:
    path.mkdir(parents=True)
    (path / "pyproject.toml").write_text(f'[project]\nname = "{name}"\nversion = "1"\n')
    _git(path, "init", "-q")
    _git(path, "-c", "user.email=t@t", "-c", "user.name=t", "add", "pyproject.toml")
    _git(path, "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "init")
    return path


def _head(path: Path) -> str:
    return subprocess.run(["git", "-C", str(path), "rev-parse", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()  # fmt: skip


def test_block_has_every_entry():
    p = prov.provenance({"t_final": 20.0, "out": Path("x")})
    assert set(p) == KEYS
    assert set(p["versions"]) == set(prov.PACKAGES) | {"python"}
    assert p["argv"] == sys.argv
    assert p["overrides"] == {"t_final": 20.0, "out": "x"}
    # ISO 8601 in UTC: parses, and is within a minute of now
    stamp = dt.datetime.fromisoformat(p["timestamp_utc"].replace("Z", "+00:00"))
    assert stamp.utcoffset() == dt.timedelta(0)
    assert abs((dt.datetime.now(dt.UTC) - stamp).total_seconds()) < 60
    assert p["git_commit"] and p["git_commit"] is not None
    json.dumps(p)  # JSON-ready


def test_versions_do_not_import_python_control():
    code = ("import sys; from fahvctl.provenance import provenance; p = provenance(); "
            "assert p['versions']['control'] not in ('', None); "
            "print('control' in sys.modules)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=Path(__file__).parent, check=True).stdout  # fmt: skip
    assert out.strip() == "False"


def test_commit_of_a_fahvctl_checkout(tmp_path):
    top = _repo(tmp_path / "fahv", "fahvctl")
    commit, reason = prov.git_commit_of(top)
    assert commit == _head(top) and "git work tree" in reason
    (top / "pyproject.toml").write_text('[project]\nname = "fahvctl"\nversion = "2"\n')
    assert prov.git_commit_of(top)[0] == _head(top) + "-dirty"


def test_enclosing_or_foreign_repository_is_not_used(tmp_path):
    # a venv inside another project's repository: its commit must not be recorded
    other = _repo(tmp_path / "project", "someone-else")
    site = other / ".venv" / "lib" / "site-packages"
    site.mkdir(parents=True)
    commit, reason = prov.git_commit_of(site)
    assert commit is None and "not the top of a git work tree" in reason
    commit, reason = prov.git_commit_of(other)
    assert commit is None and "not fahvctl's pyproject.toml" in reason
    # a folder that has a fahvctl pyproject.toml and a .git file but is not the work
    # tree's top (git would answer for the enclosing repository)
    inner = other / "vendored"
    inner.mkdir()
    (inner / "pyproject.toml").write_text('[project]\nname = "fahvctl"\n')
    (inner / ".git").write_text("gitdir: nowhere\n")
    assert prov.git_commit_of(inner)[0] is None


@pytest.fixture
def fake_install(tmp_path, monkeypatch):
    """The package as a non-editable install would lay it out, outside any repository."""
    pkg = tmp_path / "site-packages" / "fahvctl"
    pkg.mkdir(parents=True)
    monkeypatch.setattr(prov, "_PACKAGE_DIR", pkg)
    prov.source_commit.cache_clear()
    yield pkg
    prov.source_commit.cache_clear()


def test_built_install_reads_the_build_file(fake_install):
    (fake_install / prov.BUILD_INFO_FILE).write_text(json.dumps({"git_commit": "abc123"}))
    commit, source = prov.source_commit()
    assert commit == "abc123" and prov.BUILD_INFO_FILE in source
    assert prov.provenance()["git_commit"] == "abc123"


def test_no_source_says_unknown_with_a_reason(fake_install):
    commit, source = prov.source_commit()
    assert commit == "unknown" and "no _build_info.json" in source
    p = prov.provenance()
    assert p["git_commit"] == "unknown" and p["git_commit_source"] == source
    (fake_install / prov.BUILD_INFO_FILE).write_text("{not json")
    prov.source_commit.cache_clear()
    assert prov.source_commit()[0] == "unknown"


def test_build_hook_writes_the_commit(tmp_path):
    # setup.py's build_py hook, run on a copy of the build step into a scratch folder
    root = Path(__file__).resolve().parents[1]
    if not (root / "setup.py").is_file():
        pytest.skip("not run from a source checkout")
    build = tmp_path / "build"
    code = ("import sys, runpy; sys.argv = ['setup.py', 'build_py', '--build-lib', "
            f"{str(build)!r}]; runpy.run_path('setup.py', run_name='__main__')")  # fmt: skip
    subprocess.run([sys.executable, "-c", code], cwd=root, check=True, capture_output=True)
    info = json.loads((build / "fahvctl" / prov.BUILD_INFO_FILE).read_text())
    expected, _ = prov.git_commit_of(root)
    assert info["git_commit"] == (expected or "unknown")
    ignored = subprocess.run(["git", "-C", str(root), "check-ignore", "-q",
                              "fahvctl/_build_info.json"])  # fmt: skip
    assert ignored.returncode == 0, "the build-time file must be ignored by git"


def test_engine_result_carries_the_block(flexible):
    from fahvctl import designs
    from fahvctl.model.trim import trim
    from fahvctl.sim.engine import simulate
    from fahvctl.sim.references import prefilter_reference

    tp = trim(7846.4, 85000.0, 0.0, flexible)
    ref = prefilter_reference(tp.velocity, tp.altitude, delta_velocity=10.0, delta_altitude=0.0)
    res = simulate(flexible, designs.create("lqr", tp), ref, x0=tp, t_final=0.05)
    assert KEYS <= set(res.provenance)
    assert res.provenance["git_commit"] == prov.source_commit()[0]
