"""Shared fixtures. The suite runs against the installed package (``pytest``, not
``python -m pytest``, so the repository root is not put first on sys.path)."""

import os

import matplotlib
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")


@pytest.fixture(scope="session")
def rigid():
    from fahvctl import load_parameters

    return load_parameters("parker2007-rigid")


@pytest.fixture(scope="session")
def flexible():
    from fahvctl import load_parameters

    return load_parameters("flexible")


@pytest.fixture
def mplcleanup():
    import matplotlib.pyplot as plt

    yield
    plt.close("all")
