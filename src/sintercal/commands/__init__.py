"""Subcommands of the ``sintercal`` CLI, one module each (see :mod:`sintercal.cli`)."""
