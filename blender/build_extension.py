"""Package the Blender add-on as a Blender 4.2+ extension zip, with skinlod bundled as a wheel.

    python blender/build_extension.py --wheel dist/skinlod-0.1.0-cp311-cp311-manylinux_2_34_x86_64.whl
    python blender/build_extension.py                 # builds the wheel first (pip wheel ., minutes)
    python blender/build_extension.py --no-wheel      # for a Blender whose Python already has skinlod

Blender installs the zip with Edit > Preferences > Get Extensions > Install from Disk (or
``blender --command extension install-file -r user_default skinlod_lod-0.1.0.zip``). The wheel must
be CPython 3.11 (Blender 4.2-5.0's Python); a repaired manylinux wheel (``auditwheel``) carries
OpenMesh inside, a plain ``linux_x86_64`` one needs the system's libopenmesh.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ADDON = Path(__file__).resolve().parent / "skinlod_lod"
REPO = ADDON.parents[1]
# Wheel platform tag -> Blender's platform name.
PLATFORMS = (("manylinux", "x86_64", "linux-x64"), ("linux", "x86_64", "linux-x64"),
             ("manylinux", "aarch64", "linux-arm64"), ("macosx", "arm64", "macos-arm64"),
             ("macosx", "x86_64", "macos-x64"), ("win", "amd64", "windows-x64"))


def platform_of(wheel: Path) -> str:
    tag = wheel.stem.split("-")[-1]
    for prefix, arch, name in PLATFORMS:
        if tag.startswith(prefix) and tag.endswith(arch):
            return name
    raise SystemExit(f"build_extension: {wheel.name}: no Blender platform for the wheel tag {tag!r}")


def manifest_text(wheel: Path | None) -> str:
    """The source manifest, with the bundled wheel and its platform filled in."""
    text = (ADDON / "blender_manifest.toml").read_text()
    if wheel is None:
        return text
    text = re.sub(r"^platforms = .*$", f'platforms = ["{platform_of(wheel)}"]', text, flags=re.M)
    return re.sub(r"^wheels = .*$", f'wheels = ["./wheels/{wheel.name}"]', text, flags=re.M)


def build_wheel(folder: Path) -> Path:
    print("build_extension: building the skinlod wheel (pip wheel ., compiles the C++ core)", file=sys.stderr)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(folder), str(REPO)], check=True)
    return next(folder.glob("skinlod-*.whl"))


def build(output: Path, wheel: Path | None) -> Path:
    version = re.search(r'^version = "([^"]+)"', (ADDON / "blender_manifest.toml").read_text(), re.M).group(1)
    if wheel is not None and not re.search(r"-cp311-", wheel.name):
        raise SystemExit(f"build_extension: {wheel.name} is not a CPython 3.11 wheel (Blender's Python)")
    output = output if output.suffix == ".zip" else output / f"skinlod_lod-{version}.zip"
    output.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(output, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("blender_manifest.toml", manifest_text(wheel))
        for path in sorted(ADDON.glob("*.py")):
            archive.write(path, path.name)
        if wheel is not None:
            archive.write(wheel, f"wheels/{wheel.name}")
    return output


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", type=Path, default=REPO / "dist", help="zip file or folder (default dist/)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--wheel", type=Path, help="the skinlod wheel to bundle (cp311)")
    which.add_argument("--no-wheel", action="store_true", help="bundle no wheel (skinlod already in Blender's Python)")
    args = parser.parse_args(argv)
    if args.wheel is not None and not args.wheel.is_file():
        parser.error(f"{args.wheel}: no such wheel")
    with tempfile.TemporaryDirectory() as folder:
        wheel = None if args.no_wheel else (args.wheel or build_wheel(Path(folder)))
        print(build(args.output, wheel))
    return 0


if __name__ == "__main__":
    sys.exit(main())
