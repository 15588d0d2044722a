"""The docstring examples of every installed fahvctl module, run as tests.

Why a test module and not ``--doctest-modules``: ``designs/`` and ``analysis/`` are installed as
``fahvctl.designs`` and ``fahvctl.analysis`` (``package-dir`` in ``pyproject.toml``). pytest's
doctest collector imports a file by its *path*, so ``designs/smc.py`` becomes a second module
``designs.smc`` beside ``fahvctl.designs.smc``: measured with pytest 9 in the default
(prepend) and the importlib import modes, and with ``--pyargs`` in an editable install (18
duplicate modules). Collecting ``fahvctl/`` by path from a clean, non-editable install (CI)
would also put the source tree ahead of the installed package on ``sys.path``. Here every
module is imported once, by its installed name, from wherever it is installed, and each
docstring with examples is one test item (its id is the object's dotted name). Option flags
come from ``doctest_optionflags`` in ``pyproject.toml``; ``+SKIP`` examples are reported as
skipped.
"""

import copy
import doctest
import importlib
import pkgutil

import pytest

# In an editable install fahvctl.__path__ does not contain designs/ and analysis/, so the
# three installed roots are walked separately (the set removes the overlap of a normal install).
PACKAGES = ("fahvctl", "fahvctl.designs", "fahvctl.analysis")


def _module_names():
    names = set(PACKAGES)
    for package_name in PACKAGES:
        package = importlib.import_module(package_name)
        for info in pkgutil.walk_packages(package.__path__, prefix=package_name + "."):
            names.add(info.name)
    return sorted(names)


def _docstring_tests():
    finder = doctest.DocTestFinder()
    for name in _module_names():
        module = importlib.import_module(name)
        for test in finder.find(module, name):
            if test.examples:
                yield pytest.param(test, id=test.name)


DOCSTRING_TESTS = list(_docstring_tests())


def test_examples_were_found():
    # Oracle: the packages are known to carry examples; an empty list would mean the walk
    # above silently missed them (and every parametrized test below would vanish).
    modules = {test.values[0].name.rsplit(".", 1)[0] for test in DOCSTRING_TESTS}
    assert any(name.startswith("fahvctl.designs.") for name in modules)
    assert any(name.startswith("fahvctl.analysis.") for name in modules)
    assert any(name.startswith("fahvctl.model.") for name in modules)


@pytest.mark.parametrize("test", DOCSTRING_TESTS)
def test_docstring_example(test, request, mplcleanup):
    flags = 0
    for flag_name in request.config.getini("doctest_optionflags"):
        flags |= doctest.OPTIONFLAGS_BY_NAME[flag_name]
    test = copy.copy(test)
    test.globs = dict(test.globs)  # the runner clears globs; keep the collected copy intact
    runner = doctest.DocTestRunner(optionflags=flags)
    report = []
    result = runner.run(test, out=report.append)
    if result.failed:
        pytest.fail(f"{test.filename}:{test.lineno}\n" + "".join(report), pytrace=False)
    if result.attempted == 0:
        pytest.skip("every example is marked +SKIP")
