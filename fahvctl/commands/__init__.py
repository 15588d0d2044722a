"""Subcommands of the ``fahvctl`` command line, one module each (see :mod:`fahvctl.cli`)."""
