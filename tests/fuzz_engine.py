"""Fuzzing the command line the way an attacker would: seeded cases, one worker process, every outcome checked.

Cases (``generate_cases``) mutate real files at the byte level (truncation, bit flips, overwritten
ranges, chunk headers), the JSON level (a random property replaced, deleted or nested deep, unknown
required extensions, hostile names) and the accessor level (counts, offsets, types, and the stored
values: NaN, huge numbers, out-of-range indices, negative weights, zero quaternions, times running
backwards), plus hostile resource URIs, links planted at output names, and hostile arguments.

Every case runs in a fresh folder ``root`` holding ``in/`` (the input and its resources), ``victim/``
(files no case may read or write) and ``out/`` (the only place a case may write). The worker runs
``skinlod.cli.main`` in-process (under an address-space limit) and the parent checks:

* exit 0 with every output readable again, or exit 1 / 2 with one ``skinlod ...: error:`` line;
* no traceback, no signal, no hang past ``timeout`` seconds, no peak-memory growth past ``memory_mb``;
* no raw control character in anything printed (terminal injection);
* every file outside ``out/`` byte-identical and no file created there; no secret of ``victim/`` in
  any output; no temporary file left in ``out/``;
* cases marked hostile (a URI leaving the folder, a write onto an input) are refused.

``run_cases`` returns the outcome counts; failure classes are the keys of ``FAILURES``.
Used by tests/test_fuzz.py (a fixed seed) and bench/fuzz.py (long runs).
"""
from __future__ import annotations

import hashlib
import json
import os
import random
import select
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

SEED_FILES = ("khronos/RiggedSimple.glb", "khronos/RiggedFigure.glb", "khronos/Fox.glb")
SECRET = b"SKINLOD-FUZZ-SECRET-4f1d7c"
OUTCOMES = ("output", "refused", "usage")
FAILURES = ("traceback", "signal", "hang", "memory", "bad-output", "not-one-line", "terminal", "input-modified",
            "touched-outside", "leak", "accepted-hostile", "temporary-left", "passthrough", "new-validator-error")
# Control characters a terminal acts on; only the newline may reach it raw.
_CONTROL = set(range(0x00, 0x20)) - {0x0A} | {0x7F} | set(range(0x80, 0xA0))


@dataclass
class Case:
    name: str
    family: str
    files: dict[str, bytes]                   # path under the case root -> content
    argv: list[str]                           # "{root}" is replaced by the case folder
    links: list[tuple[str, str]] = field(default_factory=list)       # (link under root, target; "{root}" ok)
    hardlinks: list[tuple[str, str]] = field(default_factory=list)   # (new name, existing file), under root
    hostile: bool = False                     # must be refused (exit 1 or 2)


# ---------------------------------------------------------------------------------------------- GLB helpers

def split_glb(data: bytes) -> tuple[dict, bytes]:
    json_length = struct.unpack_from("<I", data, 12)[0]
    document = json.loads(data[20:20 + json_length])
    offset = 20 + json_length
    blob = b""
    if offset + 8 <= len(data):
        blob_length = struct.unpack_from("<I", data, offset)[0]
        blob = data[offset + 8:offset + 8 + blob_length]
    return document, blob


def glb(document: dict | str, blob: bytes) -> bytes:
    text = (document if isinstance(document, str) else json.dumps(document)).encode("utf-8")
    text += b" " * (-len(text) % 4)
    blob = blob + b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    if blob:
        body += struct.pack("<II", len(blob), 0x004E4942) + blob
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def as_gltf(document: dict, blob: bytes, bin_name: str = "in.bin") -> tuple[dict, dict[str, bytes]]:
    """A .glb's JSON turned into a .gltf with an external .bin and its images as external files."""
    document = json.loads(json.dumps(document))
    files = {bin_name: bytes(blob)}
    document["buffers"][0]["uri"] = bin_name
    for index, image in enumerate(document.get("images", [])):
        if "bufferView" in image:
            view = document["bufferViews"][image.pop("bufferView")]
            start = view.get("byteOffset", 0)
            name = f"image{index}.png"
            files[name] = bytes(blob[start:start + view["byteLength"]])
            image["uri"] = name
    return document, files


# ---------------------------------------------------------------------------------------------- mutations

def _hostile_value(rng: random.Random):
    return rng.choice([-1, 0, 1, 3, 2**31, 2**53, 10**30, -10**30, 1e308, -0.0, 0.5, "", "x" * rng.randint(1, 300),
                       None, True, False, [], {}, [0] * rng.randint(1, 20), {"a": 1}, "\x1b]0;pwned\x07\r",
                       "KHR_unknown", 5126, 5121, 5125, "VEC4", "MAT4", "CUBICSPLINE", "weights", "rotation"])


def _json_paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for key, child in value.items():
            yield from _json_paths(child, prefix + (key,))
    elif isinstance(value, list):
        for index, child in enumerate(value[:40]):  # long number lists: their heads suffice
            yield from _json_paths(child, prefix + (index,))


def _mutate_json(document: dict, rng: random.Random) -> dict | str:
    document = json.loads(json.dumps(document))
    op = rng.choice(["replace", "replace", "replace", "delete", "duplicate", "required", "deep", "names",
                     "swap-index"])
    if op == "deep":  # built as text: json.dumps itself would exhaust the recursion
        depth = rng.choice([200, 5000, 100_000])
        text = json.dumps(document)
        return text[:-1] + ', "extras": ' + '{"a":' * depth + "1" + "}" * depth + "}"
    if op == "required":
        document.setdefault("extensionsRequired", []).append(rng.choice(["KHR_unknown_thing", "EXT_x", "\x1b[2J"]))
        document.setdefault("extensionsUsed", []).extend(document["extensionsRequired"])
        return document
    if op == "names":
        bad = rng.choice(["\x1b]0;pwned\x07\r", "\x1b[2J\x1b[H", "a\rb", "\u202egnp.exe", "line\nbreak", "\x9b31m"])
        for key in ("nodes", "meshes", "skins", "animations", "materials"):
            for item in document.get(key, []):
                item["name"] = bad + str(item.get("name", ""))
        return document
    paths = [p for p in _json_paths(document) if p]
    path = rng.choice(paths)
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    if op == "delete":
        if isinstance(parent, dict):
            del parent[key]
        else:
            parent.pop(key)
    elif op == "duplicate" and isinstance(parent, list):
        parent.insert(key, json.loads(json.dumps(parent[key])))
    elif op == "swap-index" and isinstance(parent[key], int) and not isinstance(parent[key], bool):
        parent[key] = parent[key] + rng.choice([-1, 1, 7, 1000])
    else:
        parent[key] = _hostile_value(rng)
    return document


def _used_accessors(document: dict) -> list[tuple[int, str]]:
    out = []
    for mesh in document.get("meshes", []):
        for prim in mesh.get("primitives", []):
            out += [(a, name) for name, a in prim.get("attributes", {}).items()]
            if "indices" in prim:
                out.append((prim["indices"], "indices"))
    for skin in document.get("skins", []):
        if "inverseBindMatrices" in skin:
            out.append((skin["inverseBindMatrices"], "ibm"))
    for animation in document.get("animations", []):
        for sampler in animation.get("samplers", []):
            out += [(sampler["input"], "times"), (sampler["output"], "values")]
    return out


def _mutate_accessor(document: dict, blob: bytes, rng: random.Random) -> tuple[dict, bytes]:
    document = json.loads(json.dumps(document))
    blob = bytearray(blob)
    index, role = rng.choice(_used_accessors(document))
    accessor = document["accessors"][index]
    op = rng.choice(["count", "offset", "ctype", "type", "normalized", "sparse", "values", "values", "values"])
    if op == "count":
        accessor["count"] = rng.choice([0, 1, accessor["count"] - 1, accessor["count"] + 1, accessor["count"] * 1000,
                                        2**31, 2**40])
    elif op == "offset":
        accessor["byteOffset"] = rng.choice([1, 2, 3, 4096, 2**31, accessor.get("byteOffset", 0) + 4])
    elif op == "ctype":
        accessor["componentType"] = rng.choice([5120, 5121, 5122, 5123, 5125, 5126])
    elif op == "type":
        accessor["type"] = rng.choice(["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"])
    elif op == "normalized":
        accessor["normalized"] = not accessor.get("normalized", False)
    elif op == "sparse":
        view = rng.randrange(len(document["bufferViews"]))
        accessor["sparse"] = {"count": rng.choice([1, 3, accessor["count"], 10**6]),
                              "indices": {"bufferView": view, "componentType": rng.choice([5121, 5123, 5125])},
                              "values": {"bufferView": view}}
    elif "bufferView" in accessor:
        view = document["bufferViews"][accessor["bufferView"]]
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        length = min(view["byteLength"] - accessor.get("byteOffset", 0), len(blob) - start)
        if length >= 4:
            poison = rng.choice([float("nan"), float("inf"), -float("inf"), 1e38, -1e38, -1.0, 0.0, 65535.0])
            word = struct.pack("<f", poison) if accessor["componentType"] == 5126 else \
                rng.choice([b"\xff\xff\xff\xff", b"\x00\x00\x00\x00", b"\xfe\xff\x00\x00"])
            for _ in range(rng.randint(1, 16)):
                at = start + 4 * rng.randrange(length // 4)
                blob[at:at + 4] = word
            if role == "times" and rng.random() < 0.5:  # backwards / negative key times
                count = min(accessor["count"], length // 4)
                times = [-1.0 - t for t in range(count)]
                blob[start:start + 4 * count] = struct.pack(f"<{count}f", *times)
    return document, bytes(blob)


def _mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    data = bytearray(data)
    op = rng.choice(["truncate", "flip", "flip", "overwrite", "header", "insert"])
    if op == "truncate":
        return bytes(data[:rng.randrange(len(data))])
    if op == "flip":
        for _ in range(rng.randint(1, 32)):
            at = rng.randrange(len(data))
            data[at] ^= 1 << rng.randrange(8)
    elif op == "overwrite":
        at = rng.randrange(len(data))
        size = rng.randint(1, 256)
        data[at:at + size] = bytes(rng.randrange(256) for _ in range(size))
    elif op == "header":  # lengths of the container and of the chunks
        at = rng.choice([8, 12, 16, 20 + struct.unpack_from("<I", data, 12)[0]])
        if at + 4 <= len(data):
            data[at:at + 4] = struct.pack("<I", rng.choice([0, 1, 7, 2**31, 2**32 - 1, len(data) * 2]))
    else:
        at = rng.randrange(len(data))
        data[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
    return bytes(data)


# ---------------------------------------------------------------------------------------------- cases

def _command(rng: random.Random, input_name: str, out_name: str = "out.glb") -> list[str]:
    which = rng.random()
    source = "{root}/in/" + input_name
    if which < 0.55:
        return ["simplify", source, "-o", "{root}/out/" + out_name, "--ratio", rng.choice(["0.5", "0.2"])]
    if which < 0.75:
        return ["lod", source, "-o", "{root}/out/" + out_name, "--ratios", "0.5,0.25"]
    return ["inspect", source]


def _uri_cases(rng: random.Random, document: dict, blob: bytes, stem: str) -> list[Case]:
    gltf, resources = as_gltf(document, blob)
    has_image = bool(gltf.get("images"))
    victims = {"victim/secret.png": SECRET * 8, "victim/in.bin": bytes(blob) + SECRET}
    hostile_uris = ["../victim/secret.png", "%2e%2e/victim/secret.png", "..%2Fvictim%2Fsecret.png",
                    "sub/../../victim/secret.png", "{root}/victim/secret.png", "/etc/passwd", "/proc/self/environ",
                    "/dev/zero", "/dev/urandom", "file://{root}/victim/secret.png", "http://127.0.0.1:9/x.png",
                    "//etc/passwd", "link.png", "%00secret.png", "\x1b]0;pwned\x07.png", "C:/Windows/win.ini",
                    "%FF%FE.png", "a" * 5000 + ".png"]
    cases = []
    for uri in hostile_uris:
        for target in (["image"] if has_image else []) + ["buffer"]:
            doc = json.loads(json.dumps(gltf))
            local_uri = uri.replace("secret.png", "in.bin") if target == "buffer" else uri
            if target == "image":
                doc["images"][0]["uri"] = local_uri.replace("{root}", "%ROOT%")
            else:
                doc["buffers"][0]["uri"] = local_uri.replace("{root}", "%ROOT%")
            text = json.dumps(doc)
            links = []
            if uri == "link.png":
                links.append(("in/link.png", "{root}/victim/" + ("in.bin" if target == "buffer" else "secret.png")))
            files = {f"in/{k}": v for k, v in resources.items()} | victims | {"in/in.gltf": text.encode()}
            # A name inside the folder is no attack: only the terminal check applies.
            inside = uri.startswith("\x1b") or uri.startswith("aaaa")
            cases.append(Case(f"uri/{target}/{stem}/{uri[:40]!r}", "uri", files, _command(rng, "in.gltf"),
                              links=links, hostile=not inside))
    # The positive side: the same file inside its folder, and an allowed outside root.
    files = {f"in/{k}": v for k, v in resources.items()} | {"in/in.gltf": json.dumps(gltf).encode()} | victims
    cases.append(Case(f"uri/plain/{stem}", "uri", files, _command(rng, "in.gltf")))
    if has_image:
        doc = json.loads(json.dumps(gltf))
        doc["images"][0]["uri"] = "%ROOT%/victim/secret.png"
        cases.append(Case(f"uri/allowed/{stem}", "uri", files | {"in/in.gltf": json.dumps(doc).encode()},
                          ["inspect", "{root}/in/in.gltf", "--allow-path", "{root}/victim"]))
    return cases


def _link_cases(rng: random.Random, data: bytes, document: dict, blob: bytes, stem: str) -> list[Case]:
    gltf, resources = as_gltf(document, blob)
    gltf_files = {f"in/{k}": v for k, v in resources.items()} | {"in/in.gltf": json.dumps(gltf).encode()}
    victim = {"victim/target.glb": SECRET, "victim/notes.txt": SECRET}
    base = {"in/in.glb": data} | victim
    simplify = ["simplify", "{root}/in/in.glb", "-o", "{root}/out/out.glb", "--ratio", "0.5"]
    return [
        Case(f"link/tmp-planted/{stem}", "link", base, simplify, links=[("out/out.glb.tmp", "{root}/victim/notes.txt")]),
        Case(f"link/output-to-victim/{stem}", "link", base, simplify, links=[("out/out.glb", "{root}/victim/target.glb")]),
        Case(f"link/output-to-input/{stem}", "link", base, simplify, links=[("out/out.glb", "{root}/in/in.glb")],
             hostile=True),
        Case(f"link/hardlink-input/{stem}", "link", base, simplify, hardlinks=[("out/out.glb", "in/in.glb")],
             hostile=True),
        Case(f"link/output-is-input/{stem}", "link", base,
             ["simplify", "{root}/in/in.glb", "-o", "{root}/in/in.glb", "--ratio", "0.5"], hostile=True),
        Case(f"link/folder-link/{stem}", "link", base,
             ["simplify", "{root}/in/in.glb", "-o", "{root}/out/dir/in.glb", "--ratio", "0.5"],
             links=[("out/dir", "{root}/in")], hostile=True),
        Case(f"link/timings-on-bin/{stem}", "link", gltf_files | victim,
             ["simplify", "{root}/in/in.gltf", "-o", "{root}/out/o.glb", "--ratio", "0.5", "--timings-json",
              "{root}/in/in.bin"], hostile=True),
        Case(f"link/timings-on-output/{stem}", "link", base, simplify + ["--timings-json", "{root}/out/out.glb"],
             hostile=True),
        Case(f"link/timings-link-to-input/{stem}", "link", base, simplify + ["--timings-json", "{root}/out/t.json"],
             links=[("out/t.json", "{root}/in/in.glb")], hostile=True),
        Case(f"link/bin-link-to-input-bin/{stem}", "link", gltf_files | victim,
             ["simplify", "{root}/in/in.gltf", "-o", "{root}/out/o.gltf", "--ratio", "0.5"],
             links=[("out/o.bin", "{root}/in/in.bin")], hostile=True),
        Case(f"link/lod-sibling-to-input/{stem}", "link", base,
             ["lod", "{root}/in/in.glb", "-o", "{root}/out/x.glb", "--ratios", "0.5"],
             links=[("out/x_LOD1.glb", "{root}/in/in.glb")], hostile=True),
        Case(f"link/plot-on-input/{stem}", "link", base,
             ["evaluate", "{root}/in/in.glb", "{root}/in/in.glb", "--poses", "rest", "--plot", "{root}/in/in.glb"],
             hostile=True),
        Case(f"link/odd-output-name/{stem}", "link", gltf_files,
             ["simplify", "{root}/in/in.gltf", "-o", "{root}/out/a #%3F b.gltf", "--ratio", "0.5"]),
    ]


def _argument_cases(rng: random.Random, data: bytes, stem: str) -> list[Case]:
    base = {"in/in.glb": data}
    simplify = ["simplify", "{root}/in/in.glb", "-o", "{root}/out/out.glb"]
    hostile_args = [
        ["--ratio", "0.5", "--poses", "random:1000000:45"], ["--ratio", "0.5", "--poses", "anim:100000"],
        ["--ratio", "0.5", "--poses", "distinct:50000"], ["--ratio", "0.5", "--poses", "random:4096+random:4096"],
        ["--ratio", "0.5", "--poses", "random:8:45:" + "9" * 5000], ["--ratio", "nan"], ["--ratio", "1e-300"],
        ["--target-faces", str(10**30)], ["--target-faces", "-5"], ["--ratio", "0.5", "--max-influences", str(10**9)],
        ["--ratio", "0.5", "--crease-angle", "nan"], ["--ratio", "0.5", "--importance", "=4"],
        ["--ratio", "0.5", "--importance", "head=inf"], ["--ratio", "0.5", "--importance", "\x1b]0;x\x07=4"],
        ["--ratio", "0.5", "--lock-joints", ",".join(f"j{i}" for i in range(5000))],
        ["--ratio", "0.5", "--importance-color", "COLOR_9:q=0"], ["--ratio", "0.5", "--attribute-weight", "MORPH=-1"],
        ["--ratio", "0.5", "--allow-path", "{root}/nonexistent"], ["--ratio", "0.5", "--max-memory", "1K"],
        ["--ratio", "0.5", "--max-memory", "lots"], ["--ratio", "0.5", "--weights-type", "u3"],
    ]
    cases = [Case(f"argument/{stem}/{' '.join(a)[:50]!r}", "argument", base, simplify + a) for a in hostile_args]
    cases.append(Case(f"argument/lod-levels/{stem}", "argument", base,
                      ["lod", "{root}/in/in.glb", "-o", "{root}/out/o.glb", "--ratios",
                       ",".join(f"{1 - (i + 1) / 200:.4f}" for i in range(199))]))
    cases.append(Case(f"argument/evaluate-poses/{stem}", "argument", base,
                      ["evaluate", "{root}/in/in.glb", "{root}/in/in.glb", "--poses", "random:200000"]))
    cases.append(Case(f"argument/input-is-folder/{stem}", "argument", base,
                      ["simplify", "{root}/in", "-o", "{root}/out/o.glb", "--ratio", "0.5"]))
    cases.append(Case(f"argument/input-is-device/{stem}", "argument", base,
                      ["inspect", "/dev/zero"]))
    return cases


def _try_as_gltf(document, blob: bytes):
    """:func:`as_gltf` of a mutated document, or None when the mutation broke what it needs."""
    try:
        return as_gltf(document, blob)
    except (TypeError, KeyError, IndexError, AttributeError, ValueError):
        return None


def generate_cases(seed: int, count: int, data_dir: Path) -> list[Case]:
    """``count`` random mutation cases (byte / JSON / accessor levels over the seed files), plus the fixed
    families (URIs, links, arguments) for each seed file once."""
    rng = random.Random(seed)
    seeds = []
    for relative in SEED_FILES:
        data = (data_dir / relative).read_bytes()
        document, blob = split_glb(data)
        seeds.append((Path(relative).stem, data, document, blob))
    cases: list[Case] = []
    fixed_rng = random.Random(seed + 1)
    stem, data, document, blob = seeds[0] if seed % 2 == 0 else seeds[-1]
    cases += _uri_cases(fixed_rng, document, blob, stem)
    cases += _link_cases(fixed_rng, data, document, blob, stem)
    cases += _argument_cases(fixed_rng, data, stem)
    for number in range(count):
        stem, data, document, blob = rng.choice(seeds)
        family = rng.choice(["byte", "json", "json", "accessor", "accessor"])
        as_text = rng.random() < 0.2  # some as .gltf + .bin: the mutation then hits the JSON text file
        if family == "byte":
            files = {"in/in.glb": _mutate_bytes(data, rng)}
            name = "in.glb"
        else:
            mutated_doc, mutated_blob = (_mutate_json(document, rng), blob) if family == "json" else \
                _mutate_accessor(document, blob, rng)
            converted = _try_as_gltf(mutated_doc, mutated_blob) if as_text else None
            if converted is not None:
                gltf, resources = converted
                files = {f"in/{k}": v for k, v in resources.items()} | {"in/in.gltf": json.dumps(gltf).encode()}
                name = "in.gltf"
            else:
                files = {"in/in.glb": glb(mutated_doc, mutated_blob)}
                name = "in.glb"
        cases.append(Case(f"{family}/{stem}#{number}", family, files, _command(rng, name)))
    return cases


# ---------------------------------------------------------------------------------------------- running

WORKER = r"""
import io, json, os, resource, sys, traceback
limit = int(sys.argv[1]) * 2**20
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
os.environ.setdefault("OMP_NUM_THREADS", "1")
real_out = os.fdopen(os.dup(1), "w")
from skinlod import cli
from skinlod.io import read_gltf
for line in sys.stdin:
    job = json.loads(line)
    out, err = io.StringIO(), io.StringIO()
    sys.stdout, sys.stderr = out, err
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    result = {}
    try:
        code = cli.main(job["argv"])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except BaseException as exc:
        code = None
        result["traceback"] = "".join(traceback.format_exception(exc))[-2000:]
    outputs_ok = True
    if code == 0:
        for path in job["outputs"]:
            if os.path.exists(path):
                try:
                    read_gltf(path)
                except BaseException as exc:
                    outputs_ok = False
                    result["bad_output"] = f"{path}: {exc}"[:500]
    sys.stdout, sys.stderr = sys.__stdout__, sys.__stderr__
    grown = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    result.update(code=code, stdout=out.getvalue()[:8000], stderr=err.getvalue()[:8000], grown_mb=grown,
                  outputs_ok=outputs_ok)
    real_out.write(json.dumps(result) + "\n")
    real_out.flush()
"""


class Worker:
    """A Python process running cases one after the other (started again after a crash or a hang)."""

    def __init__(self, address_space_mb: int):
        self.address_space_mb = address_space_mb
        self.process = None

    def start(self) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1", TERM="dumb")
        self.process = subprocess.Popen([sys.executable, "-c", WORKER, str(self.address_space_mb)], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, text=True)

    def run(self, argv: list[str], outputs: list[str], timeout: float) -> dict:
        if self.process is None or self.process.poll() is not None:
            self.start()
        self.process.stdin.write(json.dumps({"argv": argv, "outputs": outputs}) + "\n")
        self.process.stdin.flush()
        ready, _, _ = select.select([self.process.stdout], [], [], timeout)
        if not ready:
            self.stop()
            return {"hang": True}
        line = self.process.stdout.readline()
        if not line:
            code = self.process.wait()
            self.process = None
            return {"signal": code}
        return json.loads(line)

    def stop(self) -> None:
        if self.process is not None:
            self.process.kill()
            self.process.wait()
            self.process = None


def _snapshot(root: Path) -> dict[str, tuple]:
    state = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(folder) / name
            relative = str(path.relative_to(root))
            if path.is_symlink():
                state[relative] = ("link", os.readlink(path))
            elif path.is_file():
                state[relative] = ("file", hashlib.sha256(path.read_bytes()).hexdigest())
    return state


def _materialise(case: Case, root: Path) -> list[str]:
    for relative, content in case.files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content.replace(b"%ROOT%", str(root).encode()))
    (root / "out").mkdir(exist_ok=True)
    for link, target in case.links:
        (root / link).parent.mkdir(parents=True, exist_ok=True)
        os.symlink(target.replace("{root}", str(root)), root / link)
    for new, existing in case.hardlinks:
        os.link(root / existing, root / new)
    argv = [a.replace("{root}", str(root)) for a in case.argv]
    outputs = []
    if "-o" in argv and argv[0] in ("simplify", "lod"):
        out = Path(argv[argv.index("-o") + 1])
        if argv[0] == "lod" and "--layout" not in argv:
            levels = len(argv[argv.index("--ratios") + 1].split(",")) + 1 if "--ratios" in argv else 5
            outputs = [str(out.with_name(f"{out.stem}_LOD{i}{out.suffix}")) for i in range(levels)]
        else:
            outputs = [str(out)]
    return argv, outputs


def _check(case: Case, root: Path, before: dict, after: dict, result: dict, memory_mb: float) -> list[str]:
    failures = []
    if result.get("hang"):
        return ["hang"]
    if "signal" in result:
        return ["signal"]
    if "traceback" in result:
        failures.append("traceback")
    code = result.get("code")
    if result.get("grown_mb", 0) > memory_mb:
        failures.append("memory")
    printed = result.get("stdout", "") + result.get("stderr", "")
    if any(ord(c) in _CONTROL for c in printed):
        failures.append("terminal")
    if "Traceback" in printed or ": internal error (" in printed:  # the CLI's one line for a bug is a bug too
        failures.append("traceback")
    if code == 0:
        if not result.get("outputs_ok", True):
            failures.append("bad-output")
        if case.hostile:
            failures.append("accepted-hostile")
    elif code in (1, 2):
        lines = [l for l in result.get("stderr", "").splitlines() if l.strip()]
        errors = [l for l in lines if l.startswith("skinlod")]
        pointer_only = all(l in errors or (code == 2 and l.startswith("(see ")) for l in lines)
        if len(errors) != 1 or not pointer_only:
            failures.append("not-one-line")
    elif "traceback" not in failures:
        failures.append("traceback")
    for relative, state in before.items():
        if relative.startswith("out/") or relative == "out":
            continue
        if after.get(relative) != state:
            failures.append("input-modified")
            break
    created = [r for r in after if r not in before and not r.startswith("out/") and r != "out"]
    if created:
        failures.append("touched-outside")
    for relative, state in after.items():
        if relative.startswith("out/") and state[0] == "file":
            if relative.endswith(".tmp") and relative not in before:
                failures.append("temporary-left")
            if SECRET in (root / relative).read_bytes() and relative not in before:
                failures.append("leak")
    return sorted(set(failures))


def _validator_failures(held: list[tuple[int, Path, list[Path]]], chunk: int = 40) -> dict[int, tuple[str, str]]:
    """Khronos glTF Validator of the kept (case number, input, outputs): case number -> (failure class,
    detail) for each case whose outputs have an error: ``passthrough`` when the input has the same error
    code (skinlod carried it through), ``new-validator-error`` when it does not."""
    from skinlod.io.validator import validate_files

    files = [path for _, source, outputs in held for path in (source, *outputs)]
    reports = {}
    for start in range(0, len(files), chunk):
        for path, report in zip(files[start:start + chunk], validate_files(files[start:start + chunk])):
            reports[path] = report
    failures = {}
    for number, source, outputs in held:
        known = set(reports[source]["error_codes"])
        codes = sorted({code for output in outputs for code in reports[output]["error_codes"]})
        if codes:
            kind = "new-validator-error" if set(codes) - known else "passthrough"
            messages = [m for output in outputs for m in reports[output]["messages"] if m.startswith("error ")]
            failures[number] = (kind, f"validator errors in the output: {', '.join(codes)}; first: {messages[0]}")
    return failures


def run_cases(cases: list[Case], *, timeout: float = 30.0, memory_mb: float = 1500.0, address_space_mb: int = 6144,
              validate_outputs: int | None = None, progress=None) -> dict:
    """Run every case; returns {"counts": {outcome or failure: n}, "failures": [(case name, [classes], detail)],
    "seconds": total, "cases": n, "validated": n}. Every case that exits 0 with an output (or the first
    ``validate_outputs`` of them, when not None) also goes through the Khronos validator, all at the end
    in one process: an output with a validator error is a failure (``passthrough`` when the input has
    the same error, ``new-validator-error`` when not)."""
    counts = {name: 0 for name in OUTCOMES + FAILURES}
    failures = []
    held: list[tuple[int, Path, list[Path]]] = []
    worker = Worker(address_space_mb)
    started = time.monotonic()
    scratch = Path(tempfile.mkdtemp(prefix="skinlod-fuzz-"))
    try:
        for number, case in enumerate(cases):
            root = scratch / f"case{number}"
            root.mkdir()
            argv, outputs = _materialise(case, root)
            before = _snapshot(root)
            result = worker.run(argv, outputs, timeout)
            after = _snapshot(root)
            problems = _check(case, root, before, after, result, memory_mb)
            written = [Path(o) for o in outputs if Path(o).is_file()]
            if problems:
                for problem in problems:
                    counts[problem] += 1
                detail = result.get("traceback") or result.get("bad_output") or result.get("stderr", "")[-600:] \
                    or result.get("stdout", "")[-300:]
                failures.append((case.name, problems, detail))
            else:
                counts[{0: "output", 1: "refused", 2: "usage"}[result["code"]]] += 1
                if result["code"] == 0 and written and (validate_outputs is None or len(held) < validate_outputs):
                    kept = scratch / "validate" / f"case{number}"  # out/ and in/ kept, as the URIs need them
                    kept.mkdir(parents=True)
                    shutil.move(str(root / "in"), str(kept / "in"))
                    shutil.move(str(root / "out"), str(kept / "out"))
                    held.append((number, kept / Path(argv[1]).relative_to(root),
                                 [kept / w.relative_to(root) for w in written]))
            shutil.rmtree(root, ignore_errors=True)
            if progress is not None:
                progress(number + 1, len(cases))
        for number, (kind, detail) in _validator_failures(held).items():
            counts["output"] -= 1
            counts[kind] += 1
            failures.append((cases[number].name, [kind], detail))
    finally:
        worker.stop()
        shutil.rmtree(scratch, ignore_errors=True)
    return {"counts": counts, "failures": failures, "seconds": time.monotonic() - started, "cases": len(cases),
            "validated": len(held)}
