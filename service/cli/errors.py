"""What every command of ``scalewatch`` shares: the usage error and its exit code.

A module of its own so that the command modules and :func:`service.cli.main` both import it and
none of them imports another.
"""

from __future__ import annotations

EXIT_USAGE = 2
"""The exit code of a bad option, parameter file or argument."""


class UsageError(Exception):
    """A problem with what the user asked for (exit code 2)."""
