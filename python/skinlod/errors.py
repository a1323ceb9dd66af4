"""Exceptions raised by skinlod. ``InputError`` is a ``ValueError`` so callers can catch either."""


class SkinlodError(Exception):
    """Base class of every error skinlod raises on purpose."""


class InputError(SkinlodError, ValueError):
    """The input (arrays or a file) is malformed; the message names what and where."""


class ResourceLimitError(InputError):
    """The work asked for exceeds a documented limit (:mod:`skinlod.limits`) or the memory there is:
    the message says which limit, and how much would be needed."""


class UnsafePathError(InputError):
    """A file named by the input or the command line lies where skinlod must not read or write
    (outside the allowed folders, a device, a link to a file that was read): the message names it."""
