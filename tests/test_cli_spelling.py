"""One spelling across simplify and lod, --validate on both, what a command needs checked before any
work, and FBX refused in one line where it is not read (issue 29)."""
from __future__ import annotations

import hashlib

import pytest

from cli_helpers import run_cli
from synthetic_gltf import skinned_strip

from skinlod.cli import simplify as simplify_command


def digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def strip(tmp_path):
    return skinned_strip(tmp_path / "strip.glb")


@pytest.mark.parametrize("old,new", [
    (["simplify", "--ratio", "0.5"], ["simplify", "--ratios", "0.5"]),
    (["simplify", "--target-faces", "10"], ["simplify", "--target", "10"]),
    (["simplify", "--target-faces", "10"], ["simplify", "--targets", "10"]),
    (["lod", "--ratios", "0.5,0.25"], ["lod", "--ratio", "0.5,0.25"]),
    (["lod", "--targets", "12,6"], ["lod", "--target", "12,6"]),
    (["lod", "--ratios", "0.5", "--normals", "recompute"], ["lod", "--ratios", "0.5", "--normals", "smooth"]),
])
def test_both_spellings_make_the_same_files(strip, tmp_path, capsys, old, new):
    outputs = []
    for i, argv in enumerate((old, new)):
        out = tmp_path / f"run{i}" / "out.glb"
        code, _, err = run_cli(capsys, argv[0], strip, "-o", out, "-q", *argv[1:])
        assert code == 0, err
        outputs.append({p.name: digest(p) for p in sorted(out.parent.iterdir())})
    assert outputs[0] == outputs[1] and outputs[0]


def test_simplify_takes_one_value_and_says_so(strip, tmp_path, capsys):
    code, _, err = run_cli(capsys, "simplify", strip, "-o", tmp_path / "o.glb", "--ratios", "0.5,0.25")
    assert code == 2 and "simplify writes one level" in err and "'skinlod lod' writes a chain" in err


def test_recompute_is_shown_as_the_old_spelling_of_smooth(capsys):
    code, out, _ = run_cli(capsys, "lod", "--help")
    assert code == 0 and "{auto,smooth,copy}" in out and "'recompute' is its old spelling" in " ".join(out.split())


@pytest.mark.parametrize("command", ["simplify", "lod"])
def test_validate_reports_and_exits_0_on_clean_files(strip, tmp_path, capsys, command):
    level = ["--ratio", "0.5"] if command == "simplify" else ["--ratios", "0.5"]
    code, out, err = run_cli(capsys, command, strip, "-o", tmp_path / "o.glb", "--validate", *level)
    assert code == 0, err
    assert out.count("validator: 0 errors") == (1 if command == "simplify" else 2), out


def test_validate_exits_1_when_the_validator_reports_an_error(strip, tmp_path, capsys, monkeypatch):
    def failing(path):
        return {"errors": 1, "warnings": 0, "messages": ["error ACCESSOR_MIN_MISMATCH /accessors/0: stale"]}
    monkeypatch.setattr(simplify_command, "validate", failing)
    code, out, _ = run_cli(capsys, "lod", strip, "-o", tmp_path / "o.glb", "--ratios", "0.5", "--validate", "-q")
    assert code == 1 and "validator: 1 errors" in out and "ACCESSOR_MIN_MISMATCH" in out


def test_validate_without_node_fails_before_any_work(strip, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    code, _, err = run_cli(capsys, "lod", strip, "-o", tmp_path / "out" / "o.glb", "--validate")
    assert code == 1 and len(err.strip().splitlines()) == 1 and "Node.js" in err
    assert not (tmp_path / "out").exists()


def test_report_needs_are_checked_before_any_work(strip, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SKINLOD_THREE", str(tmp_path / "no-three"))
    code, _, err = run_cli(capsys, "lod", strip, "-o", tmp_path / "out" / "o.glb", "--report", tmp_path / "r.html")
    assert code == 1 and "SKINLOD_THREE=" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists() and not (tmp_path / "r.html").exists()
    monkeypatch.delenv("SKINLOD_THREE")
    code, _, err = run_cli(capsys, "lod", strip, "-o", tmp_path / "out" / "o.glb", "--report", strip)
    assert code == 1 and not (tmp_path / "out").exists()
    code, _, err = run_cli(capsys, "view", strip, "-o", tmp_path / "v.txt")
    assert code == 1 and "must end in .html" in err


@pytest.mark.parametrize("argv", [
    ["inspect", "{fbx}"],
    ["evaluate", "{fbx}", "{glb}"],
    ["view", "{fbx}", "-o", "{out}.html"],
])
def test_commands_that_read_gltf_refuse_fbx_in_one_line(tmp_path, capsys, argv):
    fbx = tmp_path / "hero.fbx"
    fbx.write_bytes(b"Kaydara FBX Binary  \x00")
    args = [a.format(fbx=fbx, glb=tmp_path / "x.glb", out=tmp_path / "v") for a in argv]
    code, _, err = run_cli(capsys, *args)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "reads glTF files" in err and "not FBX" in err


@pytest.mark.parametrize("option", [["--report", "r.html"], ["--validate"], ["--naming", "unity"],
                                    ["--max-error", "0.5"], ["--strict"], ["--max-joints", "10"]])
def test_gltf_only_options_on_fbx_are_usage_errors(tmp_path, capsys, option):
    code, _, err = run_cli(capsys, "lod", tmp_path / "hero.fbx", "-o", tmp_path / "out" / "hero.fbx", *option)
    assert code == 2 and f"{option[0]} not available for FBX files" in err, err
    assert not (tmp_path / "out").exists()
