"""The exit-code table of the README, on every path through the command line: 0 done (valid files),
1 refused or failed (one line: bad input, an interrupt or stop signal, an internal error, a death by a
signal reported by the ``skinlod`` entry), 2 bad usage (one line and where --help is)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from skinlod import _entry
from skinlod.cli import main

from synthetic_gltf import skinned_strip

COMMANDS = ("simplify", "lod", "batch", "inspect", "evaluate", "view", "demo")


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) in (1, 2) and lines[0].startswith("skinlod") and ": error: " in lines[0], err
    assert len(lines) == 1 or lines[1].startswith("(see "), err  # usage errors point to --help
    return lines[0]


@pytest.fixture(scope="module")
def strip(tmp_path_factory):
    return skinned_strip(tmp_path_factory.mktemp("exit") / "strip.glb")


def test_done_is_0(strip, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simplify", str(strip), "-o", str(out / "a.glb"), "--ratio", "0.5", "-q"]) == 0
    assert main(["lod", str(strip), "-o", str(out / "b.glb"), "--ratios", "0.5", "-q"]) == 0
    assert main(["inspect", str(strip)]) == 0
    assert main(["evaluate", str(strip), str(out / "a.glb"), "--poses", "rest"]) == 0
    assert main(["batch", str(strip), "-o", str(out / "lib"), "--ratios", "0.5", "-q"]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["simplify", "--help"], ["lod", "--help"]])
def test_help_and_version_are_0(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0


@pytest.mark.parametrize("command", COMMANDS)
def test_bad_usage_is_2_in_one_line(command, capsys):
    with pytest.raises(SystemExit) as info:
        main([command, "--no-such-option"])
    assert info.value.code == 2
    _one_error_line(capsys.readouterr().err)


def test_no_command_is_2(capsys):
    assert main([]) == 2


@pytest.mark.parametrize("command", ["simplify", "lod", "inspect", "evaluate", "batch", "view"])
def test_a_missing_input_is_1_in_one_line(command, tmp_path, capsys):
    missing = str(tmp_path / "absent.glb")
    argv = {"simplify": ["simplify", missing, "-o", str(tmp_path / "o.glb"), "--ratio", "0.5"],
            "lod": ["lod", missing, "-o", str(tmp_path / "o.glb")], "inspect": ["inspect", missing],
            "evaluate": ["evaluate", missing, missing], "batch": ["batch", missing, "-o", str(tmp_path / "lib")],
            "view": ["view", missing, "-o", str(tmp_path / "v.html")]}[command]
    assert main(argv) == 1
    _one_error_line(capsys.readouterr().err)


def _raising(exc):
    def run(*_args, **_kwargs):
        if exc == "SIGTERM":
            os.kill(os.getpid(), signal.SIGTERM)  # the CLI's handler turns it into an exception
        raise exc
    return run


@pytest.mark.parametrize("cause, words", [(TypeError("a bug"), "internal error (TypeError: a bug)"),
                                          (KeyboardInterrupt(), "interrupted (SIGINT)"),
                                          ("SIGTERM", "stopped by SIGTERM")])
def test_an_interrupt_a_stop_signal_or_a_bug_is_1_in_one_line(strip, tmp_path, monkeypatch, capsys, cause, words):
    import skinlod.cli.simplify as simplify_command
    monkeypatch.setattr(simplify_command, "simplify_asset", _raising(cause))
    before = signal.getsignal(signal.SIGTERM)
    assert main(["simplify", str(strip), "-o", str(tmp_path / "o.glb"), "--ratio", "0.5"]) == 1
    assert words in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "o.glb").exists()
    assert signal.getsignal(signal.SIGTERM) == before  # the CLI's handler does not outlive the command


# A real bus error: a mapped file truncated under the mapping (what a library rewritten in place does).
BUS_ERROR = """import mmap, sys, tempfile
with tempfile.TemporaryFile() as f:
    f.write(b"x" * 8192); f.flush()
    mapped = mmap.mmap(f.fileno(), 8192)
    f.truncate(0)
    mapped[4096]
"""


def test_a_death_by_a_signal_is_reported_by_the_entry_in_one_line(tmp_path, monkeypatch, capsys):
    child = tmp_path / "python"
    child.write_text(f"#!/bin/sh\nexec {sys.executable} -c '{BUS_ERROR}'\n")
    child.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(child))
    assert _entry.main(["simplify", "Fox.fbx", "-o", "Fox_25.fbx", "--ratio", "0.25"]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert "'simplify' died of SIGBUS" in line and "mapped file" in line


def test_the_entry_passes_the_exit_codes_through(strip, tmp_path):
    def run(*argv):
        return subprocess.run([sys.executable, "-m", "skinlod", *argv], capture_output=True, text=True, timeout=300)
    assert run("inspect", str(strip)).returncode == 0
    refused = run("inspect", str(tmp_path / "absent.glb"))
    assert refused.returncode == 1 and len(refused.stderr.splitlines()) == 1
    assert run("simplify").returncode == 2
