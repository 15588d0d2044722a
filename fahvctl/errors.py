"""Exceptions shared across fahvctl."""

__all__ = ["FahvctlError", "InputError", "ResultFailure"]


class FahvctlError(Exception):
    """Base class for errors the command line reports as one line.

    Attributes
    ----------
    exit_code : int
        Exit status the CLI uses for it.
    """

    exit_code = 3


class InputError(FahvctlError, ValueError):
    """Bad input: a malformed file, an invalid argument (CLI exit 2)."""

    exit_code = 2


class ResultFailure(FahvctlError):
    """The computation ran and failed (a trim with no solution, a failed check; exit 1)."""

    exit_code = 1
