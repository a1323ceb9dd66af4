"""``skinlod lod / simplify`` with bone LOD options (cli.options, cli.simplify): --max-joints,
--remove-joints [LOD:]PATTERN, --keep-joints, --joint-removal; usage errors exit 2, a joint pattern
that names nothing exits 1, both with one line."""
from __future__ import annotations

import json

import pytest

from cli_helpers import run_cli
from conftest import data_file

MALE = "rocketbox/Male_Adult_08.glb"



@pytest.mark.parametrize("args, message", [
    (["--max-joints", "40,20,10"], "one value or one per level (2)"),
    (["--max-joints", "0"], "joint budget is a count >= 1"),
    (["--max-joints", "x"], "counts or fractions"),
    (["--keep-joints", "Bip01 Head"], "--keep-joints protects"),
    (["--remove-joints", "5:*Finger*"], "no LOD5"),
    (["--remove-joints", "0:*Finger*"], "LOD >= 1"),
    (["--max-joints", "20", "--joint-removal", "drop"], "invalid choice"),
])
def test_joint_usage_errors_exit_2_with_one_line(tmp_path, capsys, args, message):
    code, _, err = run_cli(capsys, "lod", data_file(MALE), "-o", tmp_path / "m.glb", "--ratios", "0.25,0.1", *args)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 2  # the line + the --help pointer
    assert not list(tmp_path.iterdir())


def test_a_joint_pattern_that_names_nothing_exits_1(tmp_path, capsys):
    code, _, err = run_cli(capsys, "lod", data_file(MALE), "-o", tmp_path / "m.glb", "--ratios", "0.25",
                           "--remove-joints", "*Fingr*")
    assert code == 1 and "no joint matches '*Fingr*'" in err and len(err.strip().splitlines()) == 1


def test_lod_removes_named_joints_from_their_level_on_and_keeps_protected_ones(tmp_path, capsys):
    from skinlod.io import read_gltf

    timings = tmp_path / "t.json"
    code, out, _ = run_cli(capsys, "lod", data_file(MALE), "-o", tmp_path / "m.glb", "--ratios", "0.25,0.1",
                           "--poses", "anim:8", "--max-joints", "0.5,12", "--remove-joints", "2:*Finger*",
                           "--keep-joints", "Bip01 R Finger1", "--joint-removal", "reparent",
                           "--timings-json", timings)
    assert code == 0 and "joints kept per level: 80/40/" in out
    skins = []
    for i in range(3):
        lod = read_gltf(tmp_path / f"m_LOD{i}.glb")
        skins.append(lod.skeletons[lod.meshes[0].skin_index].joint_names)
    assert len(skins[0]) == 80 and len(skins[1]) == 40
    # LOD1 kept fingers under its budget of 40; LOD2 names them all but the protected one.
    assert any("Finger" in n for n in skins[1] if n != "Bip01 R Finger1")
    assert [n for n in skins[2] if "Finger" in n] == ["Bip01 R Finger1"]
    assert set(skins[2]) <= set(skins[1])
    table = json.loads(timings.read_text())["meshes"][0]["kept_joints"]
    assert [len(k) for k in table] == [len(s) for s in skins]


def test_removing_a_whole_tree_names_the_joint_and_exits_1(tmp_path, capsys):
    code, _, err = run_cli(capsys, "lod", data_file("khronos/Fox.glb"), "-o", tmp_path / "f.glb", "--ratios", "0.5",
                           "--remove-joints", "*")
    assert code == 1 and "would remove joint" in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_no_weight_comes_back_on_a_removed_joint_with_priced_uv_seams(tmp_path, capsys):
    """The case that found the core's stale cache (joint_reduction.cc): Male_Adult_08 with its UV seams
    priced, LOD2's budget after LOD1's; one seam vertex got weight on a joint removed earlier in the same
    budget loop and the safety net (JointPlan.on_kept_joints) had to move it. Now it moves nothing."""
    code, out, err = run_cli(capsys, "lod", data_file(MALE), "-o", tmp_path / "m.glb", "--ratios", "0.25,0.1",
                             "--max-joints", "0.5,0.25", "--keep-seams", "TEXCOORD_0", "--verbose")
    assert code == 0 and "TEXCOORD_0 (priced)" in out + err and "joints kept per level: 80/40/20" in out + err
    assert "removed joint" not in out + err


def test_links_between_kept_joints_go_and_keep_joints_holds_the_chain_above_it(tmp_path, capsys):
    """The procedural creature (legs upper -> lower -> foot, spine between hips and chest): budgets
    remove joints that are not leaves, their child staying in the level's skin; --keep-joints keeps the
    named joint and every joint above it. The skins with such gaps validate."""
    from skinlod.characters import creature
    from skinlod.io import read_gltf
    from skinlod.io.character_export import write_character_glb
    from skinlod.skeleton import joint_parents

    source = write_character_glb(creature(0.6), tmp_path / "creature.glb")
    parents: dict[str, str | None] = {}
    skins = {}
    for keep in ([], ["--keep-joints", "front_lower_L"]):
        out = tmp_path / ("kept" if keep else "free")
        code, _, err = run_cli(capsys, "lod", source, "-o", out / "c.glb", "--ratios", "0.5,0.25", "--max-joints",
                               "12,8", "--validate", *keep)
        assert code == 0, err
        levels = [read_gltf(out / f"c_LOD{i}.glb") for i in range(3)]
        skins[bool(keep)] = [set(a.skeletons[a.meshes[0].skin_index].joint_names) for a in levels]
        if not parents:
            a = levels[0]
            names = a.skeletons[a.meshes[0].skin_index].joint_names
            parents = {n: (names[p] if p >= 0 else None) for n, p in zip(names, joint_parents(a, a.meshes[0].skin_index))}
    assert [len(s) for s in skins[False]] == [20, 12, 8] == [len(s) for s in skins[True]]

    def gaps(skin: set[str]) -> set[str]:
        """Joints missing from the skin while a joint below them is in it."""
        out = set()
        for name in skin:
            p = parents[name]
            while p is not None:
                if p not in skin:
                    out.add(p)
                p = parents[p]
        return out

    assert gaps(skins[False][2])  # a link went, the joint below it stayed
    chain = {"front_lower_L", "front_upper_L", "chest", "spine", "hips"}
    assert all(chain <= s for s in skins[True])
    assert gaps(skins[True][2]) - chain  # links elsewhere still go
