"""skinlod.pipeline.allocation: a file's budget split over its meshes by their collapse costs (issue 28).

Split in proportion to their triangles, a flat shield and a detailed head got the same ratio. On the
KayKit Knight at 10 % the split by cost lowered the whole file's held-out RMS from 0.568 % to 0.436 %
(bench/defaults.py scoring, 60 of its held-out poses; meshoptimizer with weight transfer: 0.554 %).
"""
from __future__ import annotations

import numpy as np
from synthetic_gltf import Builder, add_two_bone_rig

from skinlod.io import read_gltf
from skinlod.pipeline import simplify_asset
from skinlod.pipeline.allocation import balanced_targets, error_curve


def test_an_error_curve_reads_counts_between_the_probed_levels():
    curve = error_curve([800, 400, 100], [1.0, 4.0, 16.0], 1000, unit=0.5)
    assert curve.count_at(0.0) == 1000 and curve.count_at(100.0) == 100
    assert curve.count_at(0.5) == 800 and curve.count_at(2.0) == 400
    # log-linear between 400 (cost 2) and 100 (cost 8): halfway in log cost is halfway in log count
    assert np.isclose(curve.count_at(4.0), 200.0)


def test_the_cheaper_mesh_gives_up_more_and_the_counts_add_up():
    cheap = error_curve([500, 250, 100], [1e-6, 1e-5, 1e-4], 1000, 1.0)
    dear = error_curve([500, 250, 100], [1e-3, 1e-2, 1e-1], 1000, 1.0)
    targets = balanced_targets([cheap, dear], np.array([1000, 1000]), [2000, 1000, 600, 300])
    assert targets[:, 0].tolist() == [1000, 1000]  # the input itself: every face
    assert targets.sum(axis=0).tolist()[1:] == [1000, 600, 300]
    assert (targets[0, 1:] < targets[1, 1:]).all()
    assert (np.diff(targets, axis=1) <= 0).all()  # each mesh: one run, levels finest first


def test_smaller_budgets_never_give_a_mesh_more_faces():
    rng = np.random.default_rng(3)
    curves = []
    for _ in range(5):
        counts = np.sort(rng.integers(10, 900, 8))[::-1]
        curves.append(error_curve(counts, np.sort(rng.uniform(0, 1, 8)) ** 3, 1000, rng.uniform(0.1, 10)))
    totals = list(range(4900, 50, -97))
    targets = balanced_targets(curves, np.full(5, 1000), totals)
    assert (np.diff(targets, axis=1) <= 0).all()
    for each, total in zip(targets.T, totals):
        assert abs(int(each.sum()) - total) <= 5 or each.sum() > total  # above: the curves stop there


def two_plates(path, n: int = 16):
    """Two meshes on the two-bone rig: a flat grid (every collapse free) and a bumpy one of the same size
    and triangle count."""
    b = Builder()
    xs = np.linspace(0.0, 2.0, n + 1)
    faces = []
    for r in range(n):
        for c in range(n):
            a = r * (n + 1) + c
            faces += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    faces = np.array(faces, np.uint16).ravel()
    meshes = []
    for bump in (0.0, 0.15):
        pts = np.array([(x, y, bump * np.sin(5 * x) * np.cos(5 * y)) for y in xs for x in xs], np.float32)
        t = np.clip(pts[:, 0] - 0.5, 0.0, 1.0)
        weights = np.stack([1 - t, t, 0 * t, 0 * t], axis=1).astype(np.float32)
        joints = np.tile(np.array([0, 1, 0, 0], np.uint8), (len(pts), 1))
        meshes.append({"primitives": [{"attributes": {"POSITION": b.accessor(pts, bounds=True),
                                                      "JOINTS_0": b.accessor(joints), "WEIGHTS_0": b.accessor(weights)},
                                       "indices": b.accessor(faces)}]})
    b.gltf["meshes"] = meshes
    add_two_bone_rig(b, 0)
    b.gltf["nodes"].append({"name": "bumpy", "mesh": 1, "skin": 0})
    b.gltf["scenes"][0]["nodes"].append(3)
    return b.finish_glb(path)


def test_a_flat_mesh_pays_for_a_curved_one(tmp_path):
    asset = read_gltf(two_plates(tmp_path / "plates.glb"))
    run = simplify_asset(asset, [0.25])
    flat, bumpy = (next(m for m in run.meshes if m.mesh.mesh_index == i) for i in (0, 1))
    assert flat.reached[0] < 0.6 * bumpy.reached[0], (flat.reached, bumpy.reached)
    assert abs(sum(run.triangle_counts()) - run.budgets[0]) <= 4
