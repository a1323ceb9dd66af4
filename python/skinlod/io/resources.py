"""Where a glTF file's external resources (buffer and image URIs) may be read from.

A URI is a relative reference inside the input's folder (spec 2.0, "URIs"). It is percent-decoded,
joined to that folder, and every link on the way resolved; the file it names must then lie inside
the folder (or inside a root the user allowed: ``read_gltf(path, allowed_roots=[...])``, CLI
``--allow-path DIR``) and be a regular file. Refused, with one line naming the URI: absolute paths,
``..`` that climbs out, links pointing out, ``/proc``, ``/sys`` and ``/dev`` (even inside an allowed
root), devices, FIFOs and sockets, NUL bytes, and every scheme (``http:``, ``file:``...). ``data:``
URIs are decoded here too, at most :data:`skinlod.limits.MAX_DATA_URI_BYTES` each.
"""
from __future__ import annotations

import base64
import binascii
import os
import re
import stat
import urllib.parse
from pathlib import Path
from typing import Iterable

from skinlod.errors import InputError, ResourceLimitError, UnsafePathError
from skinlod.limits import MAX_DATA_URI_BYTES, MAX_INPUT_BYTES, format_bytes

_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
# Kernel interfaces: never a glTF resource, and reading them can leak secrets or block.
_SYSTEM_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


class ResourcePolicy:
    """Resolves the URIs of one input file: ``base_dir`` (the input's folder) plus ``allowed_roots``."""

    def __init__(self, base_dir: Path, allowed_roots: Iterable[str | Path] = ()):
        if isinstance(allowed_roots, (str, Path)):
            allowed_roots = [allowed_roots]
        self.base_dir = Path(base_dir)
        self.roots = [Path(os.path.realpath(self.base_dir))]
        for root in allowed_roots:
            if not isinstance(root, (str, Path)):
                raise InputError(f"allowed_roots must be folders (str or Path), got {root!r}")
            real = Path(os.path.realpath(root))
            if not real.is_dir():
                raise InputError(f"allowed root {root}: not a folder")
            self.roots.append(real)

    def resolve(self, uri: str, what: str) -> Path:
        """The real path of a resource URI, or UnsafePathError naming the URI and why."""
        shown = uri if len(uri) <= 120 else uri[:117] + "..."
        if _SCHEME.match(uri):
            raise UnsafePathError(f"{what}: URI {shown!r} is not a relative path (schemes such as http: or file: "
                                  "are not read; put the file next to the input)")
        try:
            decoded = urllib.parse.unquote(uri, errors="strict") if "%" in uri else uri
        except UnicodeDecodeError:
            raise UnsafePathError(f"{what}: URI {shown!r} does not percent-decode to UTF-8") from None
        if "\0" in decoded or not decoded:
            raise UnsafePathError(f"{what}: URI {shown!r} is empty or holds a NUL byte")
        if os.path.isabs(decoded):
            candidate = Path(decoded)
            why = "is an absolute path"
        else:
            candidate = self.base_dir / decoded
            why = "resolves outside the input's folder"
        real = Path(os.path.realpath(candidate))
        if any(_inside(real, system) for system in _SYSTEM_ROOTS):
            raise UnsafePathError(f"{what}: URI {shown!r} names a system file ({real}); refused")
        if not any(_inside(real, root) for root in self.roots):
            raise UnsafePathError(f"{what}: URI {shown!r} {why} ({real}); refused (allow its folder with "
                                  "--allow-path DIR / allowed_roots=)")
        return real

    def read(self, path: Path, what: str, uri: str) -> bytes:
        """The bytes of a resolved resource: a regular file (FIFOs would block, devices never end), at
        most MAX_INPUT_BYTES; opened without following a link swapped in since :meth:`resolve`."""
        return read_regular_file(path, f"{what}: external file {uri!r}")


def read_regular_file(path: Path, what: str) -> bytes:
    """Bytes of a regular file, refusing devices, FIFOs, sockets and files over MAX_INPUT_BYTES."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise InputError(f"{what} cannot be read ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise UnsafePathError(f"{what} is not a regular file (a device, FIFO or socket); refused")
        if info.st_size > MAX_INPUT_BYTES:
            raise ResourceLimitError(f"{what} has {format_bytes(info.st_size)}, more than the limit of "
                                     f"{format_bytes(MAX_INPUT_BYTES)}")
        chunks = []
        remaining = info.st_size
        while remaining > 0:
            chunk = os.read(fd, min(remaining, 1 << 24))
            if not chunk:
                break
            chunks.append(chunk)
            remaining -= len(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise InputError(f"{what} cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)


def decode_data_uri(uri: str, what: str, limit: int = MAX_DATA_URI_BYTES) -> tuple[bytes, str | None]:
    """Bytes and MIME type of a ``data:`` URI (base64 or percent-encoded), at most ``limit`` bytes."""
    header, sep, payload = uri.partition(",")
    if not sep:
        raise InputError(f"{what}: malformed data URI (no comma)")
    mime = header[5:].split(";")[0] or None
    is_base64 = header.endswith(";base64")
    decoded_size = len(payload) * 3 // 4 if is_base64 else len(payload)
    if decoded_size > limit:
        raise ResourceLimitError(f"{what}: data URI of about {format_bytes(decoded_size)}, more than the limit "
                                 f"of {format_bytes(limit)}")
    try:
        if is_base64:
            return base64.b64decode(payload, validate=False), mime
        return urllib.parse.unquote_to_bytes(payload), mime
    except (ValueError, binascii.Error) as exc:
        raise InputError(f"{what}: undecodable data URI ({exc})") from None


def encode_uri(file_name: str) -> str:
    """A file name as a relative URI reference: percent-encoded (``#``, ``%``, ``?``, spaces...)."""
    return urllib.parse.quote(file_name, safe="")
