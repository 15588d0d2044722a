"""Build hook only: every piece of metadata lives in ``pyproject.toml``.

``build_py`` also writes ``fahvctl/_build_info.json`` into the build, with the commit of the
checkout the package is built from (or ``"unknown"`` and the reason), so that a non-editable
install records its source commit (:mod:`fahvctl.provenance`). The file is generated, never
committed (``.gitignore``). Editable installs read git directly and skip it.
"""

import importlib.util
import json
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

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


class build_py_with_commit(build_py):
    """``build_py`` that also writes the build-time commit file."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False) or self.dry_run:
            return
        prov = _provenance_module()
        commit, reason = prov.git_commit_of(HERE)
        info = {"git_commit": commit or "unknown", "reason": reason}
        target = Path(self.build_lib) / "fahvctl" / prov.BUILD_INFO_FILE
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(json.dumps(info, indent=1) + "\n")


setup(cmdclass={"build_py": build_py_with_commit})
