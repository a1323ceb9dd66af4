"""--targets lands within 2 % of each triangle count; --max-error levels stay under E on held-out poses."""
from __future__ import annotations

import json

import pytest

from skinlod.characters import bent_cylinder, creature
from skinlod.cli import main
from skinlod.error_budget import held_out_errors, simplify_within_error
from skinlod.io import read_gltf
from skinlod.io.character_export import write_character_glb


@pytest.fixture(scope="module")
def creature_file(tmp_path_factory):
    return write_character_glb(creature(), tmp_path_factory.mktemp("creature") / "creature.glb")


def test_targets_within_two_percent(creature_file, tmp_path):
    timings = tmp_path / "t.json"
    assert main(["lod", str(creature_file), "-o", str(tmp_path / "c.glb"), "--targets", "3000,1000,300",
                 "--timings-json", str(timings), "-q"]) == 0
    triangles = json.loads(timings.read_text())["triangles"]
    assert triangles[0] == len(read_gltf(creature_file).meshes[0].faces)
    for got, want in zip(triangles[1:], [3000, 1000, 300]):
        assert abs(got - want) <= 0.02 * want, (got, want)


def test_targets_must_decrease(creature_file, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["lod", str(creature_file), "-o", str(tmp_path / "c.glb"), "--targets", "300,1000"])
    assert info.value.code == 2


def test_max_error_levels_stay_under_the_bound_on_held_out_poses(tmp_path):
    path = write_character_glb(bent_cylinder(bones=4, rings_per_bone=10), tmp_path / "cylinder.glb")
    asset = read_gltf(path)
    free = simplify_within_error(asset, [1.0, 0.2, 0.05], 1e9)  # no bound: the ratios as asked
    bound = 0.5 * held_out_errors(asset, free)[-1]  # a bound the coarse levels exceed
    run = simplify_within_error(asset, [1.0, 0.2, 0.05], bound)
    errors = held_out_errors(asset, run)
    assert all(e <= bound for e in errors), (errors, bound)
    counts, free_counts = run.file_triangle_counts(), free.file_triangle_counts()
    assert counts[-1] > free_counts[-1]  # the last level stopped early ...
    assert counts == sorted(counts, reverse=True)  # ... and the levels still decrease
    assert any("stopped at" in line for line in run.report)
    assert set(run.error_stops) == {i for i, (a, b) in enumerate(zip(counts, free_counts)) if a > b}
    assert all(run.error_stops[i] == free_counts[i] for i in run.error_stops)  # the triangles asked for


def test_the_level_line_says_when_max_error_stopped_it(tmp_path, capsys):
    path = write_character_glb(bent_cylinder(bones=4, rings_per_bone=10), tmp_path / "cylinder.glb")
    assert main(["lod", str(path), "-o", str(tmp_path / "c.glb"), "--ratios", "0.5,0.02,0.01",
                 "--max-error", "0.05"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith(str(tmp_path / "c_LOD"))]
    assert len(lines) == 4
    assert "stopped" not in lines[0] + lines[1]  # LOD1 at 50 % is under the bound
    # The two coarsest stop at the same level (the bound allows one): each says so on its line.
    assert "--max-error stopped it above the" in lines[2] and "the same as the level above" not in lines[2]
    assert "--max-error stopped it above the" in lines[3] and "the same as the level above" in lines[3]


def test_max_error_on_a_real_file_holds_by_an_independent_measure(tmp_path, capsys):
    """`lod Fox.glb --max-error E` on the real file, checked from the written files alone: each level read
    back, posed at held-out frames by the tests' own skinning and scored by the tests' own point-triangle
    distance (not error_budget's evaluator); the coarsest level stopped early."""
    import numpy as np

    from conftest import data_file
    from mesh_checks import posed, two_sided_rms
    from skinlod.poses import held_out_split

    source = data_file("khronos/Fox.glb")
    bound = 1.0  # % of the diagonal: the 5 % level (29 triangles) is about 2.3 % off without a bound
    free, bounded = tmp_path / "free" / "fox.glb", tmp_path / "bounded" / "fox.glb"
    assert main(["lod", str(source), "-o", str(free), "--ratios", "0.25,0.05", "-q"]) == 0
    assert main(["lod", str(source), "-o", str(bounded), "--ratios", "0.25,0.05", "--max-error", str(bound), "-q"]) == 0
    asset = read_gltf(source)
    mesh = asset.meshes[0]
    _, held_out = held_out_split(asset, mesh.skin_index, 16, 32)
    poses = held_out.matrices[::4]
    diagonal = float(np.linalg.norm(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)))
    reference = posed(mesh.vertices, mesh.joints, mesh.weights, poses)

    def worst(path):
        level = read_gltf(path).meshes[0]
        moved = posed(level.vertices, level.joints, level.weights, poses)
        return len(level.faces), max(100 * two_sided_rms(reference[k][mesh.faces], moved[k][level.faces], 800, seed=k)
                                     / diagonal for k in range(len(poses)))

    for i in (1, 2):
        faces, error = worst(bounded.with_name(f"fox_LOD{i}.glb"))
        free_faces, free_error = worst(free.with_name(f"fox_LOD{i}.glb"))
        print(f"LOD{i}: {faces} triangles {error:.3f} % (without the bound {free_faces}, {free_error:.3f} %)")
        assert error <= 1.1 * bound, (i, error)  # 10 %: 800 samples per surface estimate the RMS
    assert free_error > bound and faces > free_faces  # the bound bit on the coarsest level
