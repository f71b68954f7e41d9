"""Subcommands of the ``auvplan`` console script."""
