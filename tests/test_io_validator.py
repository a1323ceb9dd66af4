"""skinlod.io.validator: the Khronos validator through the bundled validate.mjs, found wherever npm
installed it, or one line saying how to get it."""
from __future__ import annotations

import pytest

from conftest import REPO, data_file, require_validator
from skinlod.errors import InputError
from skinlod.io import validator
from skinlod.io.validator import ValidatorUnavailable, find_validator, validate


def test_the_runner_ships_inside_the_package():
    assert validator.RUNNER.is_file() and validator.RUNNER.parent.name == "io"
    assert not (REPO / "tools" / "validate.mjs").exists()  # one copy, the one the wheel carries


def test_a_checkout_finds_its_tools_folder():
    require_validator()
    assert find_validator() == REPO / "tools" / "node_modules" / "gltf-validator"


def test_validates_a_real_file():
    require_validator()
    result = validate(data_file("khronos/Fox.glb"))
    assert result["errors"] == 0 and isinstance(result["report"], dict)


def test_the_variables_take_the_same_forms_as_skinlod_three(monkeypatch, tmp_path):
    """SKINLOD_VALIDATOR / SKINLOD_TOOLS: the package folder, a node_modules holding it, or its parent."""
    require_validator()
    fake = tmp_path / "elsewhere" / "node_modules" / "gltf-validator"
    fake.mkdir(parents=True)
    (fake / "package.json").write_text("{}")
    (fake / "index.js").write_text("")
    for variable in ("SKINLOD_VALIDATOR", "SKINLOD_TOOLS"):
        for value in (fake, fake.parent, fake.parent.parent):
            monkeypatch.setenv(variable, str(value))
            assert find_validator() == fake
        monkeypatch.delenv(variable)
    monkeypatch.setenv("SKINLOD_TOOLS", str(tmp_path))
    with pytest.raises(ValidatorUnavailable, match="SKINLOD_TOOLS=.* holds no gltf-validator"):
        find_validator()
    monkeypatch.delenv("SKINLOD_TOOLS")
    monkeypatch.setenv("NODE_PATH", str(fake.parent))
    assert find_validator() == REPO / "tools" / "node_modules" / "gltf-validator"  # the checkout comes first


def test_without_node_one_line_says_how_to_get_it(monkeypatch, tmp_path):
    glb = tmp_path / "some.glb"
    glb.write_bytes(b"glTF")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ValidatorUnavailable) as info:
        validate(glb)
    message = str(info.value)
    assert "\n" not in message and "Node.js" in message and "apt-get install nodejs" in message


def test_a_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        validate(tmp_path / "absent.glb")
