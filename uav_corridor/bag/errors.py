"""Typed errors of the MCAP bag layer (nodes and the CLI catch them; nothing here exits)."""

from __future__ import annotations


class BagError(Exception):
    """Base of every error raised by `uav_corridor.bag`."""


class BagConfigError(BagError, ValueError):
    """Invalid recorder/player/writer options (bad regex, remapping, split on a single file)."""


class BagWriteError(BagError):
    """The bag cannot be written (output exists, disk error, writer already closed)."""


class BagFormatError(BagError):
    """The input is not a readable MCAP bag at all (missing, wrong magic, no mcap files)."""


class UnknownMessageTypeError(BagError, LookupError):
    """A message type name that no installed interface package provides."""


class DefinitionNotFoundError(BagError, LookupError):
    """The .msg definition of a type (or of one of its dependencies) is not installed."""
