"""`scripts/dev wheel`: the sdist, a wheel built from it, repaired by auditwheel into a self-contained
manylinux wheel that installs into a fresh venv outside the source tree and runs on real files.

The wheel is built once for this module (a full compile from the unpacked sdist: minutes on a busy
machine); the fresh venv takes numpy from PyPI, so it gets the newest 2.x while .venv has 1.26.
"""
from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from elftools.elf.elffile import ELFFile

import skinlod._core

from conftest import KEPT_SCREENSHOTS, REPO, data_file, require_chromium, require_node_package, require_validator
from skinlod import __version__
from skinlod.io import read_gltf

VENV_BIN = Path(sys.executable).parent


def run(cmd, **kw) -> subprocess.CompletedProcess:
    kw.setdefault("timeout", 1800)
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)


def code_sections(data: bytes) -> dict[str, bytes]:
    """The machine code and constant data of a shared library (what auditwheel's patchelf leaves alone)."""
    elf = ELFFile(io.BytesIO(data))
    return {s.name: s.data() for s in elf.iter_sections() if s.name in (".text", ".rodata", ".data", ".eh_frame")}


def clean_env(**extra) -> dict:
    """The environment of a user who has nothing of this checkout: no PYTHONPATH, no SKINLOD_TOOLS."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "SKINLOD_TOOLS", "NODE_PATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("dist")
    proc = run(["bash", REPO / "scripts" / "dev", "wheel", out])
    assert proc.returncode == 0, proc.stderr[-4000:]
    wheels = list(out.glob("*manylinux*.whl"))
    sdists = list(out.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, list(out.iterdir())
    # scripts/dev wheel reports "<wheel>\t<bytes> bytes\ttag <tag>"
    line = next(l for l in proc.stdout.splitlines() if l.startswith(str(wheels[0])))
    return {"wheel": wheels[0], "sdist": sdists[0], "report": line, "stderr": proc.stderr}


@pytest.fixture(scope="module")
def installed(built, tmp_path_factory) -> Path:
    """A fresh venv, in a temporary folder, with only the wheel (and its dependencies from PyPI)."""
    venv = tmp_path_factory.mktemp("user") / "venv"
    assert run([sys.executable, "-m", "venv", venv]).returncode == 0
    proc = run([venv / "bin" / "python", "-m", "pip", "install", "-q", "--disable-pip-version-check", built["wheel"]],
               env=clean_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    return venv


def test_the_wheel_is_manylinux_and_consistent_with_its_tag(built):
    wheel = built["wheel"]
    tag = wheel.stem.split("-")[-1]
    assert re.fullmatch(r"manylinux_2_\d+_x86_64", tag), wheel.name
    assert f"tag {tag}" in built["report"] and f"{wheel.stat().st_size} bytes" in built["report"]
    shown = run([VENV_BIN / "auditwheel", "show", wheel], env={**os.environ, "PATH": f"{VENV_BIN}:{os.environ['PATH']}"})
    assert shown.returncode == 0, shown.stderr
    text = " ".join(shown.stdout.split())
    assert f'is consistent with the following platform tag: "{tag}"' in text, shown.stdout
    names = zipfile.ZipFile(wheel).namelist()
    bundled = [n for n in names if n.startswith("skinlod.libs/")]
    assert any("libOpenMeshCore" in n for n in bundled) and any("libOpenMeshTools" in n for n in bundled), bundled
    assert any(re.fullmatch(r"skinlod/_core\.cpython-\d+-x86_64-linux-gnu\.so", n) for n in names)
    assert 200_000 < wheel.stat().st_size < 5_000_000  # the core + two OpenMesh libraries, nothing else big


def test_twine_accepts_the_sdist_and_the_wheel(built):
    proc = run([VENV_BIN / "twine", "check", "--strict", built["sdist"], built["wheel"]])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("PASSED") == 2, proc.stdout


def test_the_wheel_is_built_from_the_sdist_and_holds_the_tree_package(built):
    """The sdist carries everything the build needs (scripts/dev wheel compiled the wheel from it), and
    the wheel is the tree's: the same package files byte for byte, the same machine code as .venv's."""
    with tarfile.open(built["sdist"]) as sdist:
        members = {m.name.split("/", 1)[1] for m in sdist.getmembers() if "/" in m.name}
    for needed in ("CMakeLists.txt", "pyproject.toml", "README.md", "LICENSE", "CHANGELOG.md",
                   "cpp/bindings.cpp", "cpp/skinlod/simplify.cc", "python/skinlod/_version.py"):
        assert needed in members, needed
    assert not any(m.startswith((".venv/", "build/", "bench/results/")) for m in members)  # node_modules: below
    assert "python -m build (sdist, then the wheel from it)" in built["stderr"]

    tree = {p.relative_to(REPO / "python").as_posix(): p.read_bytes()
            for p in (REPO / "python" / "skinlod").rglob("*") if p.is_file() and "__pycache__" not in p.parts}
    with zipfile.ZipFile(built["wheel"]) as wheel:
        package = {n: wheel.read(n) for n in wheel.namelist()
                   if n.startswith("skinlod/") and not n.endswith("/") and not re.search(r"/_core\.[^/]*\.so$", n)
                   and not n.startswith("skinlod/_vendor/")}  # the npm files: test_the_wheel_carries_...
        metadata = wheel.read(next(n for n in wheel.namelist() if n.endswith(".dist-info/METADATA"))).decode()
        extension = wheel.read(next(n for n in wheel.namelist() if re.search(r"^skinlod/_core\.[^/]*\.so$", n)))
        licenses = [n for n in wheel.namelist() if ".dist-info/licenses/" in n]
    assert package.keys() == tree.keys()
    assert all(package[name] == tree[name] for name in tree), [n for n in tree if package[n] != tree[n]]
    assert f"\nVersion: {__version__}\n" in metadata
    assert "Requires-Dist: numpy>=1.26" in metadata and "Requires-Dist: pygltflib<2,>=1.16" in metadata
    assert any(n.endswith("licenses/OpenMesh.txt") for n in licenses), licenses  # the bundled library's license
    # the same compiled code as the tree's own build (the .venv's editable install, current by its stamp)
    here = code_sections(Path(skinlod._core.__file__).read_bytes())
    assert len(here) == 4 and code_sections(extension) == here


def test_the_installed_extension_loads_no_system_openmesh(installed):
    found = run([installed / "bin" / "python", "-c", "import skinlod._core as c; print(c.__file__)"],
                env=clean_env(), cwd=installed.parent)
    assert found.returncode == 0, found.stderr
    extension = Path(found.stdout.strip())
    assert installed in extension.parents
    ldd = run(["ldd", extension])
    assert ldd.returncode == 0, ldd.stderr
    openmesh = [l.strip() for l in ldd.stdout.splitlines() if "OpenMesh" in l]
    assert len(openmesh) == 2, ldd.stdout
    for line in openmesh:
        target = line.split("=>")[1].split("(")[0].strip()
        assert Path(target).parent.name == "skinlod.libs" and installed in Path(target).parents, line
    assert "not found" not in ldd.stdout, ldd.stdout


def test_the_installed_wheel_simplifies_real_files(installed, tmp_path):
    fox, cesium = data_file("khronos/Fox.glb"), data_file("khronos/CesiumMan.glb")
    skinlod = installed / "bin" / "skinlod"
    env = clean_env()
    version = run([skinlod, "--version"], env=env, cwd=tmp_path)
    assert version.returncode == 0 and version.stdout.strip() == f"skinlod {__version__}", version
    numpy = run([installed / "bin" / "python", "-c", "import numpy, skinlod; print(numpy.__version__, skinlod.__file__)"],
                env=env, cwd=tmp_path)
    numpy_version, package_file = numpy.stdout.split()
    assert int(numpy_version.split(".")[0]) >= 2, numpy_version  # the newest numpy: 2.x
    assert REPO not in Path(package_file).parents and installed in Path(package_file).parents

    simplified = run([skinlod, "simplify", fox, "-o", tmp_path / "fox_25.glb", "--ratio", "0.25", "-q"], env=env, cwd=tmp_path)
    assert simplified.returncode == 0, simplified.stderr
    lods = run([skinlod, "lod", cesium, "-o", tmp_path / "lods" / "CesiumMan.glb", "--ratios", "0.5,0.1", "-q"],
               env=env, cwd=tmp_path)
    assert lods.returncode == 0, lods.stderr
    assert sorted(p.name for p in (tmp_path / "lods").iterdir()) == [f"CesiumMan_LOD{i}.glb" for i in range(3)]

    # the same answer as the development build (.venv, numpy 1.26) gives
    reference = run([VENV_BIN / "skinlod", "simplify", fox, "-o", tmp_path / "fox_dev.glb", "--ratio", "0.25", "-q"])
    assert reference.returncode == 0, reference.stderr
    mine, theirs = read_gltf(tmp_path / "fox_25.glb").meshes[0], read_gltf(tmp_path / "fox_dev.glb").meshes[0]
    assert mine.faces.shape == theirs.faces.shape and len(mine.faces) < 0.3 * 576
    assert abs(mine.vertices - theirs.vertices).max() < 1e-5 * abs(theirs.vertices).max()


def test_the_wheel_carries_three_and_the_validator_with_their_licences(built):
    """tools/vendored.txt's files, byte for byte those of tools/node_modules, in the wheel and the sdist."""
    listed = [l for l in (REPO / "tools" / "vendored.txt").read_text().splitlines() if l and not l.startswith("#")]
    with zipfile.ZipFile(built["wheel"]) as wheel:
        names = set(wheel.namelist())
        for entry in listed:
            assert f"skinlod/_vendor/{entry}" in names, entry
            assert wheel.read(f"skinlod/_vendor/{entry}") == (REPO / "tools" / "node_modules" / entry).read_bytes()
        assert "skinlod/py.typed" in names
        assert "MIT" in wheel.read("skinlod/_vendor/three/LICENSE").decode()
        assert "Apache" in wheel.read("skinlod/_vendor/gltf-validator/LICENSE").decode()
    with tarfile.open(built["sdist"]) as sdist:
        members = {m.name.split("/", 1)[1] for m in sdist.getmembers() if "/" in m.name}
    assert {f"tools/node_modules/{entry}" for entry in listed} <= members
    assert not any(m.startswith("tools/node_modules/") and m[len("tools/node_modules/"):] not in listed
                   for m in members if not m.endswith("/"))


def user_env(tmp_path: Path) -> dict:
    """A user with nothing but the wheel: no checkout variables, an empty npm prefix (npm's global folder
    has nothing, whatever this machine has installed), node on PATH as Debian's nodejs puts it."""
    return clean_env(npm_config_prefix=str(tmp_path / "npm"), SKINLOD_THREE="", SKINLOD_VALIDATOR="")


# The plain screenshot command (as root Chromium needs --no-sandbox), at a fixed window size.
PLAIN_SCREENSHOT = ["chromium", "--headless", "--no-sandbox", "--window-size=1400,1000", "--virtual-time-budget=8000"]
DRIVER = REPO / "tools" / "report_browser.mjs"  # playwright-core on Debian's chromium, in real time


def coloured_pixels(png: Path, box: tuple[int, int, int, int] | None = None) -> int:
    """Pixels of clear colour (not the page's greys, whites and black text) in ``box`` of the screenshot."""
    from PIL import Image
    picture = Image.open(png).convert("RGB")
    image = np.asarray(picture.crop(box) if box else picture).astype(int)
    return int(((image.max(axis=2) - image.min(axis=2)) > 60).sum())


def test_view_and_report_work_from_the_wheel_alone(installed, tmp_path):
    """view and lod --report from the wheel alone (no npm, no variable: three.js is the wheel's) write pages
    whose figures a plain headless screenshot shows, and whose models Chromium draws."""
    import json
    require_chromium()
    require_node_package("playwright-core")
    fox = data_file("khronos/Fox.glb")
    skinlod = installed / "bin" / "skinlod"
    env = user_env(tmp_path)
    report = run([skinlod, "lod", fox, "-o", tmp_path / "out" / "fox.glb", "--ratios", "0.5,0.25", "--report",
                  tmp_path / "fox.html", "-q"], env=env, cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    view = run([skinlod, "view", fox, tmp_path / "out" / "fox_LOD1.glb", "-o", tmp_path / "view.html", "-q"],
               env=env, cwd=tmp_path)
    assert view.returncode == 0, view.stderr
    for page in ("fox.html", "view.html"):
        text = (tmp_path / page).read_text()
        assert "three.js not found" not in text and len(text) > 600_000  # three's modules are inside (gzipped)
        shot = tmp_path / f"{page}.png"
        done = run([*PLAIN_SCREENSHOT, f"--screenshot={shot}", tmp_path / page], cwd=tmp_path, timeout=300)
        assert shot.is_file(), done.stderr[-2000:]
        KEPT_SCREENSHOTS.append(shot)
        # the table and the figures are drawn before any model is decoded: in the first frame, whatever
        # the machine's load (their curves and markers are the coloured pixels below the views)
        assert coloured_pixels(shot, (0, 520, 1400, 1000)) > 200, page
        frames = tmp_path / f"{page}-frames"
        driven = run(["node", DRIVER, tmp_path / page, frames, "300"], cwd=tmp_path, timeout=600)
        assert driven.returncode == 0, driven.stderr[-2000:]
        result = json.loads(driven.stdout)
        assert not result["consoleErrors"] and not result["requests"], result
        assert coloured_pixels(frames / "playing_a.png") > 2000, page  # the models (an orange fox) drawn


def test_lod_validate_passes_on_every_data_file_from_the_wheel(installed, shared_data, tmp_path):
    """lod --validate from the wheel alone (its own validator; node from PATH) exits 0 on every glTF file
    (but MakeHuman's two subdivisions of the base mesh, 107k and 428k triangles: minutes on a shared machine;
    the report of issue 29 has them by hand)."""
    files = sorted(p for p in shared_data.rglob("*.glb") if "subdiv" not in p.name)
    assert len(files) >= 10
    skinlod = installed / "bin" / "skinlod"
    for path in files:
        out = tmp_path / path.stem / f"{path.stem}.glb"
        done = run([skinlod, "lod", path, "-o", out, "--ratios", "0.5,0.1", "--validate"], env=user_env(tmp_path),
                   cwd=tmp_path)
        assert done.returncode == 0, (path.name, done.stdout[-2000:], done.stderr[-2000:])
        assert done.stdout.count("validator: 0 errors") == 3, (path.name, done.stdout[-2000:])


def test_without_node_validate_says_so_before_any_work(installed, tmp_path):
    fox = data_file("khronos/Fox.glb")
    env = {**user_env(tmp_path), "PATH": str(installed / "bin")}  # no node
    done = run([installed / "bin" / "skinlod", "lod", fox, "-o", tmp_path / "out" / "fox.glb", "--validate"],
               env=env, cwd=tmp_path)
    assert done.returncode == 1 and not (tmp_path / "out").exists()
    assert len(done.stderr.strip().splitlines()) == 1 and "Node.js" in done.stderr, done.stderr
    demo = run([installed / "bin" / "skinlod", "demo", "-o", tmp_path / "demo"], env=env, cwd=tmp_path)
    assert demo.returncode == 0, demo.stderr
    lines = [l for l in (demo.stdout + demo.stderr).splitlines() if "Node.js" in l]
    assert len(lines) == 1 and "files not validated" in lines[0], demo.stdout
    assert "Files (not validated):" in demo.stdout
