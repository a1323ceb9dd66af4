"""Where the command line may read and write: the input exists, outputs never overwrite it, folders can be made,
and every file a command writes is checked against every file it read (:func:`guard_for`)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from skinlod.chain import level_paths
from skinlod.errors import InputError
from skinlod.files import FileGuard
from skinlod.io.buffers import written_files


def same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


def check_io_paths(input_path: Path, outputs: Sequence[Path]) -> None:
    if not input_path.exists():
        raise InputError(f"{input_path}: no such file")
    if not input_path.is_file():
        raise InputError(f"{input_path}: not a file")
    for output in outputs:
        if output.suffix.lower() not in (".glb", ".gltf"):
            raise InputError(f"{output}: the output must end in .glb or .gltf")
        if same_file(output, input_path) or output.resolve() == input_path.resolve():
            raise InputError(f"{output}: refusing to overwrite the input file")
        check_folder(output)


def check_folder(path: Path) -> None:
    """The folder ``path`` goes in can be made: no part of it is an existing file."""
    for parent in path.resolve().parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{path}: {parent} is a file, not a folder")
            break


def lod_paths(output: Path, count: int) -> list[Path]:
    return level_paths(output, count)


def guard_for(reads: Sequence[Path], outputs: Sequence[Path]) -> FileGuard:
    """The command's :class:`FileGuard`: ``outputs`` (a .gltf with its .bin) checked against every file read
    and each other before the work starts; every write of the command then goes through it."""
    guard = FileGuard(reads)
    guard.plan([f for output in outputs for f in written_files(output)])
    return guard
