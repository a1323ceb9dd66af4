"""skinlod.io.resources: external URIs resolve inside the input's folder or allowed roots only."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from skinlod.errors import ResourceLimitError, UnsafePathError
from skinlod.io import read_gltf
from skinlod.io.resources import ResourcePolicy, decode_data_uri, encode_uri

from synthetic_gltf import skinned_strip


@pytest.fixture
def layout(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    (tmp_path / "secret").mkdir()
    (tmp_path / "secret" / "s.bin").write_bytes(b"secret")
    (folder / "ok.bin").write_bytes(b"fine")
    (folder / "sub").mkdir()
    return folder


@pytest.mark.parametrize("uri", ["../secret/s.bin", "%2e%2e/secret/s.bin", "..%2Fsecret%2Fs.bin",
                                 "sub/../../secret/s.bin", "/etc/passwd", "/proc/self/environ", "/dev/zero",
                                 "file:///etc/passwd", "https://example.com/x.bin", "C:/x.bin", "%00x", "%FF.bin",
                                 "out.bin"])
def test_refused_uris_name_the_uri(layout, uri):
    if uri == "out.bin":
        (layout / "out.bin").symlink_to(layout.parent / "secret" / "s.bin")  # a link leading out
    with pytest.raises(UnsafePathError) as info:
        ResourcePolicy(layout).resolve(uri, "buffer 0")
    assert repr(uri) in str(info.value) and "\n" not in str(info.value)


def test_inside_and_allowed_roots(layout):
    policy = ResourcePolicy(layout)
    assert policy.resolve("ok.bin", "b") == (layout / "ok.bin").resolve()
    assert policy.resolve("sub/%2E%2E/ok.bin", "b") == (layout / "ok.bin").resolve()
    secret = layout.parent / "secret" / "s.bin"
    allowed = ResourcePolicy(layout, [layout.parent / "secret"])
    assert allowed.resolve(str(secret), "b") == secret.resolve()
    assert allowed.resolve("../secret/s.bin", "b") == secret.resolve()
    with pytest.raises(UnsafePathError):
        ResourcePolicy(layout, ["/"]).resolve("/proc/self/environ", "b")  # never, whatever is allowed


def test_read_gltf_refuses_a_buffer_outside_and_reads_it_when_allowed(tmp_path):
    (tmp_path / "a").mkdir()
    path = skinned_strip(tmp_path / "a" / "strip.gltf")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    document = json.loads(path.read_text())
    bin_file = path.parent / "strip data.bin"
    os.replace(bin_file, outside / "data.bin")
    document["buffers"][0]["uri"] = "../elsewhere/data.bin"
    path.write_text(json.dumps(document))
    with pytest.raises(UnsafePathError, match="../elsewhere/data.bin"):
        read_gltf(path)
    assert len(read_gltf(path, allowed_roots=[outside]).meshes) == 1


def test_data_uris_are_bounded_and_names_encoded():
    assert decode_data_uri("data:application/octet-stream;base64,AAEC", "b") == (b"\0\1\2", "application/octet-stream")
    with pytest.raises(ResourceLimitError, match="limit"):
        decode_data_uri("data:;base64," + "A" * 4000, "b", limit=1000)
    assert encode_uri("a #%?.bin") == "a%20%23%25%3F.bin"


@pytest.mark.parametrize("which", ["buffer", "image", "input"])
def test_a_fifo_is_refused_in_one_line_without_blocking(tmp_path, which):
    """README: FIFOs are refused with a line naming the URI. Opening one to read would block until a
    writer comes (none does here): the command runs in a subprocess with a timeout, so a hang fails."""
    path = skinned_strip(tmp_path / "strip.gltf")
    document = json.loads(path.read_text())
    if which == "buffer":
        (tmp_path / "strip data.bin").unlink()
        os.mkfifo(tmp_path / "strip data.bin")
        named = "strip%20data.bin"
    elif which == "image":
        document["images"] = [{"uri": "skin.png", "mimeType": "image/png"}]
        document["textures"] = [{"source": 0}]
        document["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
        path.write_text(json.dumps(document))
        os.mkfifo(tmp_path / "skin.png")
        named = "skin.png"
    else:
        path = tmp_path / "pipe.glb"
        os.mkfifo(path)
        named = "pipe.glb"
    out = tmp_path / "out" / "lod.glb"
    done = subprocess.run([sys.executable, "-m", "skinlod.cli", "simplify", str(path), "-o", str(out), "--ratio", "0.5"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("skinlod: error:") and named in lines[0], done.stderr
    assert "not a regular file" in lines[0] or (which == "input" and "not a file" in lines[0]), lines[0]
    assert not out.parent.exists() or not any(out.parent.iterdir())
