"""Build hook only: every piece of metadata lives in ``pyproject.toml``.

``build_py`` also writes ``fahvctl/_build_info.json`` into the build, with the commit of the
checkout the package is built from (or ``"unknown"`` and the reason), so that a non-editable
install records its source commit (:mod:`fahvctl.provenance`). ``sdist`` writes the same file
into the source archive, so a wheel built from it (``python -m build``) keeps the commit. The
file is generated, never committed (``.gitignore``). Editable installs read git directly and
skip it.
"""

import importlib.util
import json
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

HERE = Path(__file__).resolve().parent


def _provenance_module():
    # fahvctl/provenance.py uses the standard library only; load it by path so the build
    # does not import fahvctl (and numpy) and the git rules live in one place
    spec = importlib.util.spec_from_file_location(
        "_fahvctl_provenance", HERE / "fahvctl" / "provenance.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _build_info() -> tuple[str, str]:
    """The file's text: the checkout's commit, else the one an sdist carried, else unknown."""
    prov = _provenance_module()
    commit, reason = prov.git_commit_of(HERE)
    if commit is None:
        carried = HERE / "fahvctl" / prov.BUILD_INFO_FILE  # present only in an sdist
        if carried.is_file():
            return prov.BUILD_INFO_FILE, carried.read_text()
    info = {"git_commit": commit or "unknown", "reason": reason}
    return prov.BUILD_INFO_FILE, json.dumps(info, indent=1) + "\n"


class build_py_with_commit(build_py):
    """``build_py`` that also writes the build-time commit file."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False) or self.dry_run:
            return
        name, text = _build_info()
        target = Path(self.build_lib) / "fahvctl" / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text)


class sdist_with_commit(sdist):
    """``sdist`` whose archive carries the build-time commit file."""

    def make_release_tree(self, base_dir, files):
        super().make_release_tree(base_dir, files)
        name, text = _build_info()
        target = Path(base_dir) / "fahvctl" / name
        target.unlink(missing_ok=True)  # may be a hard link into the checkout
        target.write_text(text)


setup(cmdclass={"build_py": build_py_with_commit, "sdist": sdist_with_commit})
