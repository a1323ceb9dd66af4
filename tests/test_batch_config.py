"""The batch config (TOML) and source discovery: errors name the line and the key; globs, folders and
files give relative paths; the output folder is never an input."""
from __future__ import annotations

import pytest

from skinlod.batch.config import load_config
from skinlod.batch.discovery import discover, fingerprint
from skinlod.cli import main
from skinlod.errors import InputError


def _config(tmp_path, text):
    path = tmp_path / "lods.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text,where", [
    ('[defaults]\nposes = "anim:16"\nratios = [0.5, 2.0]\n', ":3: [defaults]: key 'ratios'"),
    ('[defaults]\nmax_influences = 40\n', ":2: [defaults]: key 'max_influences'"),
    ('[defaults]\nratio = 0.5\n', ":2: [defaults]: key 'ratio': unknown setting"),
    ('[[assets]]\nmatch = "a*"\n\n[[assets]]\nmatch = "b*"\ntargets = [100, 500]\n', ":6: [[assets]] #2: key 'targets'"),
    ('[[assets]]\ntargets = [100]\n', "[[assets]] #1: key 'match'"),
    ('[defaults]\nratios = [0.5\n', "not valid TOML"),
    ('[output]\nfolder = "x"\n', ":1: unknown key 'output'"),
])
def test_config_errors_name_the_line_and_key(tmp_path, text, where):
    with pytest.raises(InputError) as info:
        load_config(_config(tmp_path, text))
    assert where in str(info.value)


def test_precedence_defaults_command_line_overrides(tmp_path):
    config = load_config(_config(tmp_path, '[defaults]\nratios = [0.5]\nposes = "rest"\nmax_influences = 2\n\n'
                                           '[[assets]]\nmatch = "heroes/*"\ntargets = [300, 100]\n'
                                           'importance = { head = 4 }\n'))
    plain = config.effective("props/box.glb", {"max_influences": 3})
    assert plain["ratios"] == [0.5] and plain["poses"] == "rest" and plain["max_influences"] == 3
    hero = config.effective("heroes/deep/knight.glb", {"ratios": [0.25]})
    assert hero["targets"] == [300, 100] and hero["ratios"] is None and hero["importance"] == {"head": 4.0}


def test_discovery_files_folders_globs(tmp_path):
    for name in ("lib/a.glb", "lib/x/b.gltf", "lib/x/y/c.GLB", "lib/readme.txt", "other/d.glb", "lib/out/old.glb"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(b"glTF")
    found = discover([tmp_path / "lib"], exclude=tmp_path / "lib" / "out")
    assert [a.relative for a in found] == ["a.glb", "x/b.gltf", "x/y/c.GLB"]
    found = discover([str(tmp_path / "lib" / "**" / "*.gltf"), tmp_path / "other" / "d.glb"])
    assert [a.relative for a in found] == ["d.glb", "x/b.gltf"]
    with pytest.raises(InputError, match="matches no"):
        discover([str(tmp_path / "*.fbx")])
    with pytest.raises(InputError, match="no such file"):
        discover([tmp_path / "missing"])
    (tmp_path / "other" / "a.glb").write_bytes(b"glTF")
    with pytest.raises(InputError, match="both be written"):
        discover([tmp_path / "lib" / "a.glb", tmp_path / "other" / "a.glb"])


def test_fingerprint_covers_external_resources(tmp_path):
    gltf = tmp_path / "m.gltf"
    gltf.write_text('{"asset": {"version": "2.0"}, "buffers": [{"uri": "m.bin", "byteLength": 4}]}')
    (tmp_path / "m.bin").write_bytes(b"1234")
    before = fingerprint(gltf)
    (tmp_path / "m.bin").write_bytes(b"1235")
    assert fingerprint(gltf) != before


def test_batch_usage_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["batch", str(tmp_path), "-o", str(tmp_path / "o"), "--ratios", "0.5", "--targets", "100"])
    assert info.value.code == 2
    with pytest.raises(SystemExit) as info:
        main(["batch", str(tmp_path), "-o", str(tmp_path / "o"), "--jobs", "-1"])
    assert info.value.code == 2
    capsys.readouterr()
    assert main(["batch", str(tmp_path / "none"), "-o", str(tmp_path / "o")]) == 1
    assert "no such file or folder" in capsys.readouterr().err
