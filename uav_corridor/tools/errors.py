"""The error every command-line tool raises for a user's mistake."""

from __future__ import annotations


class UsageError(Exception):
    """A bad argument or an unusable input: `uav-corridor` prints it as one line, exits 2."""
