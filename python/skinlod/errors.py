"""Exceptions raised by skinlod. ``InputError`` is a ``ValueError`` so callers can catch either."""


class SkinlodError(Exception):
    """Base class of every error skinlod raises on purpose."""


class InputError(SkinlodError, ValueError):
    """The input (arrays or a file) is malformed; the message names what and where."""
