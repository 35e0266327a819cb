"""Subcommands of the ``hydroarm`` CLI, one module each (see :mod:`hydroarm.cli`)."""
