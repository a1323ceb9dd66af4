"""Plots of evaluation tables (matplotlib, an optional extra: ``pip install 'skinlod[plot]'``).

    from skinlod.plots import require_matplotlib, plot_evaluation
    require_matplotlib()                      # before any work: one clear error naming the extra
    plot_evaluation(table, "fox.png")         # table from skinlod.file_errors.evaluate_files

The figure has the error per test pose of every level (x: the pose's label) and, when the table has
more than one level, the chain's error against its triangle count: the curve to pick a ratio from.
"""
from __future__ import annotations

import io
from pathlib import Path

from skinlod.errors import InputError
from skinlod.files import FileGuard

MATPLOTLIB_HINT = "--plot needs matplotlib: pip install 'skinlod[plot]'"


def require_matplotlib():
    """matplotlib's pyplot on the non-interactive Agg backend, or InputError naming the extra to install."""
    try:  # an optional dependency: imported where it is needed, checked before the work starts
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError(MATPLOTLIB_HINT) from None
    return plt


def chain_rows(table: dict) -> list[dict]:
    """The whole-file rows of every file and level in ``table``, most triangles first (the LOD chain)."""
    rows = [{"file": entry["file"], "in_chain": len(entry.get("levels", [])) > 1, **row}
            for entry in table["files"] for row in entry.get("levels", []) if "mean_rms_percent" in row]
    return sorted(rows, key=lambda r: -r["triangles"])


def plot_evaluation(table: dict, out_path, guard: FileGuard | None = None) -> None:
    """Write the error per pose (and, over a chain, error against triangles) of ``table`` to ``out_path``
    (format from the suffix), through ``guard`` (by default one protecting the table's ``read_files``)."""
    plt = require_matplotlib()
    chain = chain_rows(table)
    several = len(chain) > 1
    fig, axes = plt.subplots(1, 2 if several else 1, figsize=(13 if several else 8, 4.2), squeeze=False)
    ax = axes[0][0]
    labels = next(iter(table["pose_labels"].values()), [])
    for row in chain:
        level = f" level {row['level']}" if row["in_chain"] else ""
        ax.plot(row["rms_percent"], marker=".", label=f"{_name(row['file'])}{level} ({row['triangles']} tris)")
    if not chain:  # no whole-file rows (meshes without a counterpart): each mesh on its own
        for entry in table["files"]:
            for mesh in entry["meshes"]:
                ax.plot(mesh["rms_percent"], marker=".", label=f"{_name(entry['file'])}: {mesh['name']} "
                                                               f"({mesh['simplified_faces']} tris)")
    if labels and len(labels) <= 40:
        ax.set_xticks(range(len(labels)))
        ax.set_xticklabels(labels, rotation=75, fontsize=6)
    ax.set_xlabel("test pose")
    ax.set_ylabel("RMS surface error (%% of the %s rest diagonal)" % ("file's" if chain else "mesh's"))
    ax.set_title(f"against {_name(table['original'])}: {table['poses']} poses")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    if several:
        ax = axes[0][1]
        chain = [r for r in chain if r["mean_rms_percent"] > 1e-9]  # a full-detail level has no place on a log axis
        tris = [r["triangles"] for r in chain]
        ax.plot(tris, [r["mean_rms_percent"] for r in chain], marker="o", label="RMS, mean over poses")
        ax.plot(tris, [r["worst_rms_percent"] for r in chain], marker="v", ls="--", label="RMS, worst pose")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("triangles (whole file)")
        ax.set_ylabel("error (% of the file's rest diagonal)")
        ax.set_title("the chain: error against triangle count")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.tight_layout()
    image = io.BytesIO()  # rendered in memory: the file itself is written by the guard, never through a link
    try:
        fig.savefig(image, dpi=110, format=Path(out_path).suffix.lower().lstrip(".") or "png")
    except ValueError as exc:
        raise InputError(f"{out_path}: cannot write a plot in this format ({exc})") from None
    finally:
        plt.close(fig)
    (guard if guard is not None else FileGuard(table.get("read_files", []))).write_bytes(out_path, image.getvalue())


def _name(path) -> str:
    return Path(path).name
