"""Writing files safely: every file skinlod writes goes through :class:`FileGuard` (or :func:`write_bytes`).

A write

1. refuses a target that is, or links to, a file the command READ (the input, its ``.bin`` and images,
   the other inputs of ``evaluate``), compared by inode and by resolved path, hard links included;
2. refuses a target that the same command already wrote (``--timings-json`` equal to an output);
3. creates a temporary file EXCLUSIVELY (``O_CREAT | O_EXCL | O_NOFOLLOW``, a random unique name in the
   target's own folder), so a file or link planted at a predictable name is never opened or followed;
4. renames it over the target (``os.replace``: atomic; a link standing at the target is replaced, not
   followed), so a failure never leaves half a file and no existing file is written through.

Other writers (batch manifests, HTML reports, plots) use it like this::

    from skinlod.files import FileGuard
    guard = FileGuard(reads=[input_path, *asset.source.resources])
    guard.plan([report_path, manifest_path])       # before the work: clashes fail early (exit 1)
    guard.write_text(report_path, html)            # after it
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

from skinlod.errors import InputError, UnsafePathError

_TEMPORARY_ATTEMPTS = 16


def _identity(path: Path) -> tuple[int, int] | None:
    """(device, inode) of the file ``path`` names, following links; None when there is none."""
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return None
    return info.st_dev, info.st_ino


def _absolute(path: Path) -> Path:
    """``path`` made absolute with its folder's links resolved, its own last component kept."""
    path = Path(os.path.abspath(path))
    return Path(os.path.realpath(path.parent)) / path.name


class FileGuard:
    """The files one command reads and writes: no write may touch a read file or a file written before.

    ``reads``: paths read (the input and every resource it named). Writes go through :meth:`write_bytes`
    / :meth:`write_text`; :meth:`plan` checks targets up front without writing.
    """

    def __init__(self, reads: Iterable[str | Path] = ()):
        self._read_paths: set[Path] = set()
        self._read_ids: set[tuple[int, int]] = set()
        self._written: set[Path] = set()
        self.add_reads(reads)

    def add_reads(self, paths: Iterable[str | Path]) -> None:
        for path in paths:
            path = Path(path)
            self._read_paths.add(Path(os.path.realpath(path)))
            identity = _identity(path)
            if identity is not None:
                self._read_ids.add(identity)

    def check(self, target: str | Path) -> Path:
        """``target`` as an absolute path, or UnsafePathError when writing it would touch a read file."""
        target = Path(target)
        absolute = _absolute(target)
        identity = _identity(absolute)
        if absolute in self._read_paths or Path(os.path.realpath(absolute)) in self._read_paths or (
                identity is not None and identity in self._read_ids):
            raise UnsafePathError(f"{target}: refusing to overwrite a file this command reads "
                                  "(the input or one of its resources, or a link to one)")
        if absolute.is_dir():
            raise InputError(f"{target}: is a folder, not a file")
        return absolute

    def plan(self, targets: Iterable[str | Path]) -> None:
        """Check every planned target against the reads, the writes so far and each other."""
        seen: set[Path] = set()
        for target in targets:
            absolute = self.check(target)
            if absolute in seen or absolute in self._written:
                raise UnsafePathError(f"{target}: named twice among the files to write")
            seen.add(absolute)

    def write_bytes(self, target: str | Path, data: bytes) -> Path:
        """Write ``data`` to ``target`` safely (see the module docstring); returns the absolute path."""
        absolute = self.check(target)
        if absolute in self._written:
            raise UnsafePathError(f"{target}: this command already wrote that file")
        _replace_with(absolute, data, shown=Path(target))
        self._written.add(absolute)
        return absolute

    def write_text(self, target: str | Path, text: str) -> Path:
        return self.write_bytes(target, text.encode("utf-8"))

    @property
    def written(self) -> list[Path]:
        return sorted(self._written)


def write_bytes(target: str | Path, data: bytes, protected: Iterable[str | Path] = ()) -> Path:
    """One safe write of ``data`` to ``target``, refusing it over any of the ``protected`` files."""
    return FileGuard(protected).write_bytes(target, data)


def _replace_with(path: Path, data: bytes, shown: Path) -> None:
    """Exclusive temporary file in ``path``'s folder, written, then renamed over ``path``."""
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{shown}: cannot make its folder ({exc.strerror})") from None
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    temporary = None
    for _ in range(_TEMPORARY_ATTEMPTS):
        candidate = folder / f".{path.name[:64]}.{os.urandom(8).hex()}.tmp"  # os.urandom: no OpenSSL to load
        try:
            fd = os.open(candidate, flags, 0o666)  # the umask applies, as for any new file
        except FileExistsError:
            continue
        except OSError as exc:
            raise InputError(f"{shown}: cannot write ({exc.strerror})") from None
        temporary = candidate
        break
    if temporary is None:
        raise InputError(f"{shown}: cannot create a unique temporary file in {folder}")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.replace(temporary, path)
    except OSError as exc:
        try:
            os.unlink(temporary)
        except OSError:
            pass
        raise InputError(f"{shown}: cannot write ({exc.strerror})") from None
