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


class ArgumentError(InputError, TypeError):
    """A function of skinlod's Python API was called with an argument of the wrong type or value, or with
    a keyword it does not take: the message names the argument and what it takes. It is a ``TypeError``
    and a ``ValueError`` too, so code that catches either keeps working."""
