"""skinlod.report without a browser: finding three.js, packing its modules, what the page measures and
embeds, and the view command's handling of bad input (tests/test_report_browser.py opens the page)."""
from __future__ import annotations

import base64
import gzip
import json
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import data_file
from skinlod import characters
from skinlod.cli import main
from skinlod.errors import InputError
from skinlod.io import read_gltf
from skinlod.io.character_export import write_character_glb
from skinlod import npm
from skinlod.npm import PackageUnavailable
from skinlod.report import three_source, write_report
from skinlod.io.posing import bone_matrices, skin_matrices_with_joint_rotations
from skinlod.report.measure import (MAX_FRAMES, clip_frames, file_diagonal, frame_errors, frame_matrices, level_row,
                                    random_pose_clip)

REPO = Path(__file__).resolve().parents[1]
THREE = REPO / "tools" / "node_modules" / "three"


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """The procedural creature (6,944 triangles, one clip) and an LOD chain made by `skinlod lod`."""
    folder = tmp_path_factory.mktemp("report")
    source = write_character_glb(characters.creature(), folder / "creature.glb")
    assert main(["lod", str(source), "-o", str(folder / "lod" / "c.glb"), "--ratios", "0.25,0.05",
                 "-q"]) == 0
    levels = [folder / "lod" / f"c_LOD{i}.glb" for i in range(3)]
    return source, levels


def page_data(text: str) -> dict:
    return json.loads(re.search(r'<script type="application/json" id="skinlod-data">(.*?)</script>', text, re.S)
                      .group(1).replace("<\\/", "</"))


def blob(text: str, ident: str) -> bytes:
    body = re.search(rf'<script type="application/octet-stream" id="blob-{ident}">(.*?)</script>', text, re.S).group(1)
    return gzip.decompress(base64.b64decode("".join(body.split())))


def test_three_modules_resolve_every_relative_import():
    modules = three_source.three_modules(THREE)
    assert modules.version == "0.187.0"
    assert {"three", "three/build/three.core.js", "three/examples/jsm/loaders/GLTFLoader.js",
            "three/examples/jsm/controls/OrbitControls.js",
            "three/examples/jsm/utils/BufferGeometryUtils.js"} <= set(modules.sources)
    for name, source in modules.sources.items():
        # no module keeps an import the page could not resolve (a relative path next to a blob URL)
        assert not re.search(r"""\b(?:from|import)\s*['"]\.\.?/""", source), name
    assert "from 'three/build/three.core.js'" in modules.sources["three"]


def test_find_three_lookup_and_missing_hint(monkeypatch, tmp_path):
    # a variable takes three's folder, the node_modules holding it, or the folder above that node_modules
    for value in (THREE, THREE.parent, THREE.parent.parent):
        monkeypatch.setenv("SKINLOD_THREE", str(value))
        assert three_source.find_three() == THREE
    monkeypatch.setenv("SKINLOD_THREE", str(tmp_path))
    with pytest.raises(PackageUnavailable, match="SKINLOD_THREE=.* holds no three package"):
        three_source.find_three()  # a variable that names nothing is an error, never passed over
    monkeypatch.delenv("SKINLOD_THREE")
    monkeypatch.setenv("SKINLOD_TOOLS", str(THREE.parent.parent))  # one folder for all of skinlod's npm tools
    assert three_source.find_three() == THREE
    monkeypatch.delenv("SKINLOD_TOOLS")
    monkeypatch.setattr(npm, "VENDORED", tmp_path / "none")
    monkeypatch.setattr(npm, "_checkout_candidates", lambda name: [])
    monkeypatch.setattr(npm, "_project_candidates", lambda name: [])
    monkeypatch.setattr(npm, "_global_candidates", lambda name: [])
    with pytest.raises(PackageUnavailable, match="npm install -g three"):
        three_source.find_three()


def test_the_installed_package_prefers_its_own_copy(monkeypatch, tmp_path):
    """The wheel's skinlod/_vendor/three comes before a checkout's or npm's copy."""
    copy = tmp_path / "_vendor" / "three"
    for relative in ("build/three.module.js", *three_source.ADDONS):
        (copy / relative).parent.mkdir(parents=True, exist_ok=True)
        (copy / relative).write_text("")
    monkeypatch.setattr(npm, "VENDORED", tmp_path / "_vendor")
    assert three_source.find_three() == copy


def test_measured_frames_and_rows(chain):
    source, levels = chain
    original, lod0, coarse = read_gltf(source), read_gltf(levels[0]), read_gltf(levels[2])
    clips = clip_frames(original)
    assert len(clips) == 1 and 2 <= len(clips[0].times) <= MAX_FRAMES
    assert clips[0].times[0] == clips[0].start and clips[0].times[-1] == clips[0].end
    same, far = (level[0] for level in frame_errors(original, [lod0, coarse], clips))
    assert same.vertex_percent.shape == (len(clips[0].times), len(lod0.meshes[0].vertices))
    assert float(same.vertex_percent.max()) < 1e-3  # level 0 is the original (same surface)
    assert float(far.vertex_percent.mean()) > 10 * float(same.vertex_percent.mean()) + 1e-3
    assert len(far.rms) == len(clips[0].plot) >= 6 and clips[0].plot[-1] == len(clips[0].times) - 1
    assert np.all(far.rms > same.rms) and np.all(far.max >= far.rms)
    assert sum(c for _, c in far.primitives.values()) == len(far.wedge_vertex)
    row = level_row("LOD2", str(levels[2]), coarse)
    assert row.triangles == len(coarse.meshes[0].faces) and row.influences <= 4 and 0 < row.joints <= 20


def test_page_embeds_exactly_the_levels_asked_for(chain, tmp_path):
    source, levels = chain
    out = tmp_path / "page.html"
    info = write_report(source, levels[1:], out, three_folder=THREE, heldout_poses="anim:4")
    text = out.read_text()
    data = page_data(text)
    assert info.bytes == out.stat().st_size and f"{info.bytes / 1e6:.2f} MB" in text
    assert [m["label"] for m in data["models"]] == ["original", "LOD1", "LOD2"]
    assert blob(text, data["models"][0]["blob"]) == source.read_bytes()
    assert blob(text, data["models"][2]["blob"]) == levels[2].read_bytes()
    assert len(re.findall(r'type="application/octet-stream"', text)) == 3 + 2 * 2  # 3 models, 2 arrays per level
    errors = data["errors"]["2"][0]
    values = np.frombuffer(blob(text, errors["blob"]), np.uint8).reshape(errors["frames"], errors["vertices"])
    assert values.max() > 0  # the coarse level has visible error somewhere
    assert [r.label for r in info.rows] == ["original", "LOD1", "LOD2"]
    assert info.rows[2].heldout_rms > info.rows[1].heldout_rms > 0
    series = data["series"][0]
    assert [s["model"] for s in series] == [1, 2] and len(series[0]["rms"]) == len(data["clips"][0]["plot"])


def test_large_original_is_drawn_decimated_and_says_so(chain, tmp_path):
    source, levels = chain
    out = tmp_path / "big.html"
    info = write_report(source, levels[2:], out, three_folder=THREE, display_max_triangles=2000,
                        heldout_poses="anim:4")
    text = out.read_text()
    data = page_data(text)
    shown = read_gltf_bytes(blob(text, data["models"][0]["blob"]), tmp_path)
    assert 1500 <= shown <= 2100 and data["models"][0]["triangles"] == shown
    assert "drawn decimated" in text and any("drawn decimated" in n for n in info.notes)
    assert info.rows[0].triangles == 6944  # the table and the errors use the full original


def read_gltf_bytes(data: bytes, folder: Path) -> int:
    path = folder / "shown.glb"
    path.write_bytes(data)
    return sum(len(m.faces) for m in read_gltf(path).all_meshes)


def test_view_bad_input_is_one_line_and_exit_1(chain, tmp_path, capsys):
    source, levels = chain
    assert main(["view", str(source), str(tmp_path / "missing.glb"), "-o", str(tmp_path / "r.html")]) == 1
    assert main(["view", str(source), str(levels[1]), "-o", str(tmp_path / "r.png")]) == 1
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF not really")
    assert main(["view", str(source), str(bad), "-o", str(tmp_path / "r.html")]) == 1
    other = write_character_glb(characters.bent_cylinder(), tmp_path / "other.glb")  # another skeleton
    assert main(["view", str(source), str(other), "-o", str(tmp_path / "r.html")]) == 1
    assert main(["view", str(source), str(levels[1]), "-o", str(source.with_suffix(".html")), "-q"]) == 0
    assert main(["view", str(source), "-o", str(source)]) == 1  # never the input
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 5 and all(line.startswith("skinlod: error: ") for line in err), err
    assert "different skeleton" in err[3]
    assert not (tmp_path / "r.html").exists()
    with pytest.raises(SystemExit) as usage:
        main(["view", str(source)])  # no -o
    assert usage.value.code == 2


def test_view_writes_the_page_and_reports_its_size(chain, tmp_path, capsys):
    source, levels = chain
    out = tmp_path / "sub" / "view.html"
    assert main(["view", str(source), str(levels[2]), "-o", str(out)]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith(f"wrote {out}: ") and "MB" in line and out.is_file()


def test_file_without_animation_plays_seeded_test_poses(tmp_path):
    still = characters.creature()
    still.swing_amplitude = np.zeros_like(still.swing_amplitude)  # no channel moves: the file has no clip
    source = write_character_glb(still, tmp_path / "still.glb")
    original = read_gltf(source)
    assert not original.animations
    clip = random_pose_clip(original)
    assert clip.index == -1 and clip.times[0] == 0 and clip.times[-1] == clip.end == clip.key_times[-1]
    matrices = frame_matrices(original, 0, [clip])
    at_keys = np.searchsorted(clip.times, clip.key_times)
    assert np.allclose(clip.times[at_keys], clip.key_times)
    # at its keys the clip is the rest pose (ends) and the seeded rotations applied after the rest rotation
    assert np.allclose(matrices[at_keys[0]], bone_matrices(original, 0), atol=1e-9)
    assert np.allclose(matrices[at_keys], skin_matrices_with_joint_rotations(original, 0, clip.key_extra), atol=1e-9)
    assert not np.allclose(matrices[at_keys[1]], matrices[at_keys[0]])
    lod = tmp_path / "lod.glb"
    assert main(["lod", str(source), "-o", str(lod), "--ratios", "0.1", "-q", "--layout", "single",
                 "--report", str(tmp_path / "still.html")]) == 0
    text = (tmp_path / "still.html").read_text()
    data = page_data(text)
    assert [m["label"] for m in data["models"]] == ["original", "LOD1"]  # LOD1 out of the single file
    assert data["clips"][0]["keys"]["times"] == clip.key_times.tolist()
    assert data["models"][1]["joint_nodes"] == data["models"][0]["joint_nodes"] != {}
    assert "has no animation" in text and "One decimation run made every level" in text


def test_rigid_parts_are_measured_once_in_the_files_units():
    source = data_file("threejs/RobotExpressive.glb")  # 1 skinned mesh of 544 triangles, rigid parts on joints
    original = read_gltf(source)
    clips = clip_frames(original)
    assert len(clips) == 14 and sum(len(c.times) for c in clips) <= MAX_FRAMES
    [measured] = frame_errors(original, [original], clips)
    rigid = {m.mesh_index for m in original.rigid_meshes if len(m.faces)}
    assert {m.mesh_index for m in measured} == rigid | {m.mesh_index for m in original.meshes}
    for m in measured:
        frames = 1 if m.mesh_index in rigid else sum(len(c.times) for c in clips)
        assert m.vertex_percent.shape[0] == frames and float(m.vertex_percent.max()) < 1e-3  # itself
        assert (m.rms is None) == (m.mesh_index in rigid)
    assert file_diagonal(original) > 0
